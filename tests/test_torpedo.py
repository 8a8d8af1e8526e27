"""The torpedo plant (REMUS, Prestero 2001): physics figures, signs, symmetry, the fast path, the runtime."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.optimize import brentq

from eaauvs import ActuatorCommand, Agent, Registry, Runtime
from eaauvs._mission import Mission
from eaauvs._environment import Environment
from vehicles.forces.fins import CX0, Fin
from vehicles.forces.propeller import CQ, CT, J_MAX, Propeller
from eaauvs.kinematics import quat_to_euler
from eaauvs._rigid_body import RigidBody, initial_state
from vehicles.torpedo import Torpedo, TorpedoParams, build_torpedo, simulate

from conftest import endpoint

NEUTRAL = TorpedoParams(buoyancy=None)
# The deep-water figures are taken fully submerged: at z = 0 half the hull is out of the water (its free
# surface is tests/test_free_surface.py's).
DEEP = (0.0, 0.0, 10.0)


def euler(X: np.ndarray) -> np.ndarray:
    return np.array([quat_to_euler(q) for q in X[:, 3:7]])


def fit_circle(xy: np.ndarray) -> tuple[float, float, float, float]:
    """Algebraic least-squares circle (Kasa): centre, radius, largest radial residual."""
    x, y = xy[:, 0], xy[:, 1]
    a = np.c_[2 * x, 2 * y, np.ones_like(x)]
    cx, cy, c = np.linalg.lstsq(a, x * x + y * y, rcond=None)[0]
    r = math.sqrt(c + cx * cx + cy * cy)
    return cx, cy, r, float(np.max(np.abs(np.hypot(x - cx, y - cy) - r)))


def turns(t: np.ndarray, X: np.ndarray, after: float, n: int) -> list[tuple[float, float, float, float]]:
    """Circle fits over ``n`` successive full turns of heading from t = ``after``."""
    psi = np.unwrap(euler(X)[:, 2])
    k0 = int(np.searchsorted(t, after))
    turned = np.abs(psi[k0:] - psi[k0])
    edges = [k0 + int(np.argmax(turned >= 2 * math.pi * k)) for k in range(n + 1)]
    assert turned[-1] >= 2 * math.pi * n, "fewer turns than asked for"
    return [fit_circle(X[a:b + 1, :2]) for a, b in zip(edges, edges[1:])]


def surplus(p: TorpedoParams, env: Environment, u: float, n_rpm: float) -> float:
    """Thrust minus drag in straight motion at u: the propeller's law, the damping, the fins' Cx0 (four fins)."""
    prop = Propeller(p.propeller_diameter, p.wake_fraction)
    fin_drag = 4 * 0.5 * env.rho * p.fin_area * CX0
    return prop.thrust_torque(u, n_rpm, env.rho)[0] + p.X_u * u + (p.X_uu - fin_drag) * u * abs(u)


# -- the model's pieces ------------------------------------------------------------


def test_mass_matrix_symmetric_positive_definite_with_prestero_entries():
    body, _, _ = build_torpedo()
    M = body.M
    assert np.array_equal(M, M.T)
    assert np.min(np.linalg.eigvalsh(M)) > 0.0
    p = TorpedoParams()
    # M = M_RB + M_A about the CB (Prestero's eq. for Amat, App. C): diagonal m - X_udot, ..., I_yy - M_qdot
    assert np.diag(M) == pytest.approx([p.mass - p.X_udot, p.mass - p.Y_vdot, p.mass - p.Z_wdot,
                                        p.I_xx - p.K_pdot, p.I_yy - p.M_qdot, p.I_zz - p.N_rdot], rel=1e-12)
    mz = p.mass * p.r_g[2]
    assert (M[0, 4], M[1, 3], M[1, 5], M[2, 4]) == pytest.approx((mz, -mz, -p.Y_rdot, -p.Z_qdot), rel=1e-12)


def test_params_refuse_unknown_keys_and_plugin_registers():
    with pytest.raises(ValidationError):
        TorpedoParams(propeller_rmp=1000)  # type: ignore[call-arg]
    reg = Registry()
    reg.register("vehicles", "torpedo", Torpedo)
    assert reg.get("vehicles", "torpedo").obj is Torpedo


def test_propeller_law_limits_and_roll_reaction():
    prop = Propeller(0.067, wake_fraction=0.2)
    rho = 1025.0
    n = 1500.0 / 60.0
    t0, q0 = prop.thrust_torque(0.0, 1500.0, rho)  # bollard: J = 0
    assert (t0, q0) == pytest.approx((rho * 0.067**4 * CT[0] * n * n, rho * 0.067**5 * CQ[0] * n * n), rel=1e-14)
    assert prop.thrust_torque(1.5, 0.0, rho) == (0.0, 0.0)
    v_zero = J_MAX * n * 0.067 / 0.8  # J0 = J_MAX: K_T = 0, and it stays 0 beyond
    assert prop.thrust_torque(v_zero, 1500.0, rho)[0] == pytest.approx(0.0, abs=1e-12)
    assert prop.thrust_torque(3 * v_zero, 1500.0, rho)[0] == pytest.approx(0.0, abs=1e-12)
    assert prop.thrust_torque(-1.0, 1500.0, rho) == (t0, q0)  # negative J0 clipped to the bollard
    assert prop.thrust_torque(0.0, -1500.0, rho) == (-t0, -q0)
    env = Environment()
    body, _, _ = build_torpedo(TorpedoParams(buoyancy=None), env)
    s = body.state(0.0, initial_state(nu=(1.0, 0, 0, 0, 0, 0)), env, {})
    prop.n_rpm = 1500.0
    tau = prop.force(s, {}, env)
    t, q = prop.thrust_torque(1.0, 1500.0, env.rho)
    assert tau == pytest.approx([t, 0.0, 0.0, -q, 0.0, 0.0], rel=1e-14)  # K = -Q on the hull
    prop.n_rpm = 0.0
    for _ in range(100):  # 1 s of lag at tau = 1 s: 1 - 1/e of the step
        prop.advance(0.01, s, {"n_rpm": 1000.0}, env)
    assert prop.internal()["propeller_rpm"] == pytest.approx(1000.0 * (1 - math.exp(-1.0)), rel=1e-12)


def test_fins_follow_the_seed_formulas_and_sname_signs():
    env = Environment()
    p = NEUTRAL
    body, contributors, _ = build_torpedo(p, env)
    rudder, stern = (c for c in contributors if isinstance(c, Fin))
    u = 1.5
    s = body.state(0.0, initial_state(nu=(u, 0, 0, 0, 0, 0)), env, {})
    d = math.radians(10.0)
    stern.set_deflection(d)
    rudder.set_deflection(d)
    fs, fr = stern.force(s, {}, env), rudder.force(s, {}, env)
    # seed 001: X_uGouv = -q S (Cz sin d + Cx cos d), Z_uGouv = -q S (Cz cos d - Cx sin d), per surface, eps = 0
    qs = 0.5 * env.rho * p.fin_area * u * u
    cz = stern.cz_alpha * d
    cx = CX0 + 0.7 * stern.aspect_ratio_effective * d * d
    assert fs[0] == pytest.approx(-2 * qs * (cz * math.sin(d) + cx * math.cos(d)), rel=1e-12)
    assert fs[2] == pytest.approx(-2 * qs * (cz * math.cos(d) - cx * math.sin(d)), rel=1e-12)
    assert fs[2] < 0 and fs[4] < 0 and fs[1] == fs[3] == fs[5] == 0.0  # tail up, nose down
    assert fr[1] > 0 and fr[5] < 0 and abs(fr[3]) < 1e-15  # tail to starboard, bow to port
    assert 2.0 < stern.cz_alpha < 3.5  # per rad, for lambda_e = 2.2 (Prestero's 3.12 is of the same order)
    # incidence: heave w > 0 at the stern planes pushes them up, like a positive deflection
    stern.set_deflection(0.0)
    s = body.state(0.0, initial_state(nu=(u, 0, 0.05, 0, 0, 0)), env, {})
    assert stern.force(s, {}, env)[2] < 0
    for _ in range(1000):
        stern.advance(0.01, s, {"stern_plane_rad": 1.0}, env)  # clipped to 15 deg
    assert stern.internal()["stern_plane_rad"] == pytest.approx(math.radians(p.fin_max_deg), rel=1e-12)


# -- physics figures --------------------------------------------------------------


def test_neutral_torpedo_with_cb_above_cg_stays_at_rest():
    t, X = simulate(NEUTRAL, {}, 100.0, every=1000, x0=initial_state(position=DEEP))
    assert np.max(np.abs(X[:, 0:3] - DEEP)) < 1e-9
    assert np.max(np.abs(euler(X))) < 1e-9
    assert np.max(np.abs(X[:, 7:13])) < 1e-9


def test_pitch_natural_frequency_from_the_restoring_moment():
    p = TorpedoParams(buoyancy=None, X_uu=0, Y_vv=0, Z_ww=0, K_pp=0, M_qq=0, N_rr=0,
                      X_u=0, Y_v=0, Z_w=0, K_p=0, M_q=0, N_r=0)
    theta0 = 0.01
    t, X = simulate(p, {}, 80.0, 0.005, x0=initial_state(DEEP, euler=(0.0, theta0, 0.0)),
                    only=("restoring",))
    theta = euler(X)[:, 1]
    assert np.max(np.abs(theta)) == pytest.approx(theta0, rel=1e-3)  # undamped
    down = np.nonzero((theta[:-1] > 0) & (theta[1:] <= 0))[0]
    crossings = t[down] + (t[down + 1] - t[down]) * theta[down] / (theta[down] - theta[down + 1])
    period = float(np.mean(np.diff(crossings)))
    # Small pitch with W = B: the only generalised force is M = -W BG theta (the restoring forces cancel,
    # Coriolis terms are second order), so M nu_dot = (0, 0, 0, 0, -W BG theta, 0) and q_dot =
    # -(M^-1)_qq W BG theta. Pitch is coupled to surge by m z_g (M_RB) and to heave by Z_qdot = M_wdot
    # (M_A), and surge/heave are free, so the inertia that matters is the Schur complement
    #   I_eff = 1 / (M^-1)_qq = (I_yy - M_qdot) - (m z_g)^2 / (m - X_udot) - Z_qdot^2 / (m - Z_wdot),
    # with I_yy about the CB (Prestero's). The couplings lower I_yy - M_qdot = 8.33 kg m^2 by 0.8 %.
    m, zg = p.mass, p.r_g[2]
    i_eff = (p.I_yy - p.M_qdot) - (m * zg) ** 2 / (m - p.X_udot) - p.Z_qdot**2 / (m - p.Z_wdot)
    omega = math.sqrt(m * 9.81 * zg / i_eff)
    assert 2 * math.pi / period == pytest.approx(omega, rel=0.02)
    assert 2 * math.pi / period == pytest.approx(omega, rel=1e-4)  # what it actually achieves


@pytest.mark.parametrize("n_rpm", [600.0, 1500.0])
def test_steady_surge_speed_where_thrust_equals_drag(n_rpm):
    p = NEUTRAL
    env = Environment()
    u_ss = brentq(lambda u: surplus(p, env, u, n_rpm), 0.01, 5.0, xtol=1e-14)
    t, X = simulate(p, {"n_rpm": n_rpm}, 200.0, 0.01, every=100, settled=True)
    assert X[-1, 7] == pytest.approx(u_ss, rel=0.01)
    assert X[-1, 7] == pytest.approx(u_ss, rel=1e-6)
    assert abs(X[-1, 7] - X[-11, 7]) < 1e-7  # steady (over the last 10 s)
    if n_rpm == 1500.0:  # Prestero's cruise: 1.5 m/s at 1500 rpm (Table C.9)
        assert u_ss == pytest.approx(1.5, rel=0.01)


def test_fixed_rudder_path_is_a_circle():
    d = math.radians(10.0)
    t, X = simulate(NEUTRAL, {"n_rpm": 1500.0, "rudder_rad": d}, 320.0, 0.01, every=5)
    fits = turns(t, X, after=120.0, n=3)
    radii = [f[2] for f in fits]
    assert max(radii) / min(radii) - 1.0 < 0.01
    assert max(radii) / min(radii) - 1.0 < 1e-9  # what it achieves: the steady turn is reached
    assert all(f[3] < 1e-6 * f[2] for f in fits)  # each turn lies on its circle
    assert 5.0 < radii[0] < 20.0
    assert X[-1, 12] < 0  # positive rudder turns to port (SNAME, Prestero)


def test_plus_and_minus_rudder_give_mirror_paths():
    d = math.radians(8.0)
    mirror = np.diag([1, -1, 1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1])  # y, phi, psi and v, p, r change sign
    # The propeller's torque reaction rolls the hull one way whatever the rudder: without it the
    # vehicle is mirror-symmetric and so are the paths, to rounding.
    p = TorpedoParams(buoyancy=None, propeller_roll_reaction=False)
    _, xp = simulate(p, {"n_rpm": 1500.0, "rudder_rad": d}, 120.0, 0.01, every=50)
    _, xm = simulate(p, {"n_rpm": 1500.0, "rudder_rad": -d}, 120.0, 0.01, every=50)
    assert np.max(np.abs(xp[:, 1])) > 10.0
    assert np.max(np.abs(xm @ mirror - xp)) < 1e-9
    # With it, the turns differ by little: radii to 0.1 %
    t, xp = simulate(NEUTRAL, {"n_rpm": 1500.0, "rudder_rad": d}, 250.0, 0.01, every=5)
    _, xm = simulate(NEUTRAL, {"n_rpm": 1500.0, "rudder_rad": -d}, 250.0, 0.01, every=5)
    rp, rm = turns(t, xp, 120.0, 1)[0][2], turns(t, xm, 120.0, 1)[0][2]
    assert rp == pytest.approx(rm, rel=1e-3)


def test_straight_course_is_stable_up_to_2_m_per_s():
    """The linear damping terms are chosen for this (module docstring): eigenvalues of the linearisation.

    Trim: straight and level at u with thrust = drag (without the torque reaction, so phi = theta = 0);
    states (u, v, w, p, q, r, phi, theta), heading and position being neutral.
    """
    p = TorpedoParams(buoyancy=None, propeller_roll_reaction=False)
    body, contributors, env = build_torpedo(p)
    for u in (0.3, 1.0, 1.5, 2.0):
        body.propeller.n_rpm = brentq(lambda n: surplus(p, env, u, n), 1.0, 5000.0, xtol=1e-12)

        def f(z: np.ndarray) -> np.ndarray:
            ph, th = z[6], z[7]
            x = initial_state(DEEP, euler=(ph, th, 0.0), nu=z[:6])
            dx = body.derivative(0.0, x, {}, env, contributors, {})
            rates = (z[3] + math.tan(th) * (math.sin(ph) * z[4] + math.cos(ph) * z[5]),
                     math.cos(ph) * z[4] - math.sin(ph) * z[5])
            return np.concatenate((dx[7:13], rates))

        z0 = np.array((u, 0, 0, 0, 0, 0, 0, 0.0))
        assert np.max(np.abs(f(z0))) < 1e-9  # it is a trim
        jac = np.empty((8, 8))
        for i in range(8):
            e = np.zeros(8)
            e[i] = 1e-6
            jac[:, i] = (f(z0 + e) - f(z0 - e)) / 2e-6
        assert np.max(np.linalg.eigvals(jac).real) < -0.05, f"not stable at u = {u} m/s"


# -- the fast path and the runtime ---------------------------------------------------


def test_fused_rk4_equals_the_composed_contributors():
    env = Environment(current_speed=0.3, current_direction=0.7, current_variation_amplitude=0.1,
                      current_variation_period=20.0)
    body, contributors, _ = build_torpedo(TorpedoParams(), env)
    rng = np.random.default_rng(3)
    body.propeller.n_rpm = 1234.0
    rudder, stern = contributors[3], contributors[4]
    rudder.set_deflection(0.11)
    stern.set_deflection(-0.07)
    for k in range(50):
        x = initial_state(position=rng.normal(0, 10, 3), euler=rng.uniform(-1.0, 1.0, 3),
                          nu=np.r_[rng.uniform(-0.5, 2.0), rng.normal(0, 0.3, 5)])
        t = float(rng.uniform(0, 100))
        fast = body.rk4(t, x, 0.01, {}, env, contributors, {})
        slow = RigidBody.rk4(body, t, x, 0.01, {}, env, contributors, {})
        np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)
    assert body.fused(contributors) and not body.fused(contributors[:-1])


class Throttle(Agent):
    """Commands 1500 rpm on every step."""

    loop = 10.0

    def step(self) -> None:
        self.ctx.publish("actuator/n_rpm", ActuatorCommand(t=self.ctx.now(), value=1500.0, unit="rpm"))


@pytest.mark.mission
def test_torpedo_runs_as_a_plant_in_the_runtime():
    reg = Registry()  # only what this mission needs: independent of the installed entry points
    reg.register("vehicles", "torpedo", Torpedo)
    reg.register("agents", "throttle-1500", Throttle)
    m = Mission.model_validate({
        "name": "torpedo", "vehicle": {"type": "torpedo", "params": {"buoyancy": None, "initial": {"position": DEEP}}},
        "clock": {"until": 40.0}, "network": {"listen": [endpoint()]},
        "agents": [{"type": "throttle-1500"}],
        "success": [{"name": "cruise", "truth": "u", "min": 1.4, "max": 1.6, "from": 30.0},
                    {"name": "shaft", "truth": "state.propeller_rpm", "min": 1490.0, "max": 1500.0, "from": 30.0},
                    {"name": "level", "truth": "z", "min": DEEP[2] - 0.5, "max": DEEP[2] + 0.5}],
    })
    result = asyncio.run(Runtime(m, reg).run())
    assert result.status == "succeeded", (result.reasons, result.criteria)
