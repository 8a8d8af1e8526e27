"""REMUS 100 (Fossen): against an independent reference model and the facts file's numbers.

The reference below is a plain-numpy right-hand side on Euler angles
(eta, nu, actuator states), written straight from
``shared/reference/remus100-fossen.md`` with nothing imported from
``vehicles``. Integrated by scipy's DOP853 (rtol 1e-10, atol 1e-12) it is the
continuous-time solution; ``reference_step`` is Fossen's own step loop
(semi-implicit Euler, Euler-angle attitude), which the benchmark also runs.

Fossen's model has no free surface: his runs start from rest at z = 0 with
the vehicle fully buoyant. Ours has one (tests/test_free_surface.py), so
every comparison here starts both models at ``Z0``, fully submerged, where
they are the same equations (every case here only sinks from there).
"""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from eaauvs import ActuatorCommand, Agent, Registry, Runtime
from eaauvs._mission import Mission
from vehicles.forces.remus_hydro import MUNK_ENTRIES
from eaauvs.kinematics import coriolis_added_times, coriolis_rb_times, coriolis_times
from vehicles.remus100 import Remus100, Remus100Params, build_remus100, fossen_environment
from vehicles.remus100_fossen import SEMI_IMPLICIT_VS_FOSSEN_M, simulate

from conftest import endpoint

# -- the reference model (facts file), plain numpy on Euler angles ---------------------------------------------

RHO, G = 1026.0, 9.81
L, DIAM = 1.6, 0.19
A, B = L / 2, DIAM / 2
MASS = 4 / 3 * math.pi * RHO * A * B * B
R_BG, R_BB = np.array([0.0, 0.0, 0.02]), np.zeros(3)
W = BUOY = MASS * G
DELTA_MAX, N_MAX = math.radians(15), 1525.0
T_LAG = np.array([0.1, 0.1, 1.0])
LIMITS = np.array([DELTA_MAX, DELTA_MAX, N_MAX])
Z0 = 10.0  # m, the start depth of every comparison (module docstring): deeper than the radius, 0.095 m


def S(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _mass_model():
    ix, iy = 2 / 5 * MASS * B * B, 1 / 5 * MASS * (A * A + B * B)
    h = np.eye(6)
    h[0:3, 3:6] = S(R_BG).T
    mrb = h.T @ np.diag([MASS, MASS, MASS, ix, iy, iy]) @ h
    e = math.sqrt(1 - (B / A) ** 2)
    ln = math.log((1 + e) / (1 - e))
    alpha0 = 2 * (1 - e * e) / e ** 3 * (0.5 * ln - e)
    beta0 = 1 / e ** 2 - (1 - e * e) / (2 * e ** 3) * ln
    k1, k2 = alpha0 / (2 - alpha0), beta0 / (2 - beta0)
    kp = e ** 4 * (beta0 - alpha0) / ((2 - e * e) * (2 * e * e - (2 - e * e) * (beta0 - alpha0)))
    ma = np.diag([MASS * k1, MASS * k2, MASS * k2, 0.3 * ix, kp * iy, kp * iy])
    m = mrb + ma
    w_roll = math.sqrt(W * (R_BG[2] - R_BB[2]) / m[3, 3])
    w_pitch = math.sqrt(W * (R_BG[2] - R_BB[2]) / m[4, 4])
    d = np.diag([m[0, 0] / 20, m[1, 1] / 20, m[2, 2] / 20, m[3, 3] * 2 * 0.3 * w_roll, m[4, 4] * 2 * 0.8 * w_pitch,
                 m[5, 5] / 1])
    return mrb, ma, m, np.linalg.inv(m), d


MRB, MA, M, MINV, D_LIN = _mass_model()
S_HULL = 0.7 * L * DIAM
CD_0 = 0.42 * math.pi * B * B / S_HULL
AR = DIAM ** 2 / S_HULL
CL_ALPHA = math.pi * AR / (1 + math.sqrt(1 + (AR / 2) ** 2))
A_FIN = 2 * 0.00665


def m2c(mm, nu):
    a1 = mm[0:3, 0:3] @ nu[0:3] + mm[0:3, 3:6] @ nu[3:6]
    a2 = mm[3:6, 0:3] @ nu[0:3] + mm[3:6, 3:6] @ nu[3:6]
    c = np.zeros((6, 6))
    c[0:3, 3:6] = -S(a1)
    c[3:6, 0:3] = -S(a1)
    c[3:6, 3:6] = -S(a2)
    return c


def rzyx(phi, theta, psi):
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), \
        math.sin(psi)
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                     [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                     [-st, ct * sf, ct * cf]])


def tzyx(phi, theta):
    cf, sf, ct, tt = math.cos(phi), math.sin(phi), math.cos(theta), math.tan(theta)
    return np.array([[1, sf * tt, cf * tt], [0, cf, -sf], [0, sf / ct, cf / ct]])


def reference_nu_dot(eta, nu, act, cmd, v_c=0.0, beta_c=0.0, roll_scale=0.1):
    """(nu_dot, act_dot) of the facts file; act = (delta_r, delta_s, n_rpm), saturated before use."""
    psi = eta[5]
    u_c, v_c_b = v_c * math.cos(beta_c - psi), v_c * math.sin(beta_c - psi)
    nu_r = nu - np.array([u_c, v_c_b, 0, 0, 0, 0])
    dnu_c = np.array([nu[5] * v_c_b, -nu[5] * u_c, 0, 0, 0, 0])
    alpha = math.atan2(nu_r[2], nu_r[0])
    U = math.sqrt(nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2)
    U_r = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2)
    delta_r, delta_s, n = np.clip(act, -LIMITS, LIMITS)
    # propeller
    n_rps, d_prop, va = n / 60, 0.14, 0.944 * U
    if n_rps > 0:
        J = va / (n_rps * d_prop)
        kt = 0.4566 + (0.1798 - 0.4566) / 0.6632 * J
        kq = 0.0700 + (0.0312 - 0.0700) / 0.6632 * J
    else:
        kt, kq = 0.4566, 0.0700
    x_prop = RHO * d_prop ** 4 * kt * abs(n_rps) * n_rps
    k_prop = RHO * d_prop ** 5 * kq * abs(n_rps) * n_rps
    # fins
    u_rh2, u_rv2 = nu_r[0] ** 2 + nu_r[1] ** 2, nu_r[0] ** 2 + nu_r[2] ** 2
    x_r = -0.5 * RHO * u_rh2 * A_FIN * 0.5 * delta_r ** 2
    x_s = -0.5 * RHO * u_rv2 * A_FIN * 0.7 * delta_s ** 2
    y_r = -0.5 * RHO * u_rh2 * A_FIN * 0.5 * delta_r
    z_s = -0.5 * RHO * u_rv2 * A_FIN * 0.7 * delta_s
    xf = -A
    tau = np.array([(1 - 0.1) * x_prop + x_r + x_s, y_r, z_s, roll_scale * k_prop, -xf * z_s, xf * y_r])
    # hull lift and drag
    cl = CL_ALPHA * alpha
    cd = CD_0 + cl ** 2 / (math.pi * 0.7 * AR)
    f_drag, f_lift = 0.5 * RHO * U_r ** 2 * S_HULL * cd, 0.5 * RHO * U_r ** 2 * S_HULL * cl
    tau_ld = np.array([math.cos(alpha) * (-f_drag) - math.sin(alpha) * (-f_lift), 0,
                       math.sin(alpha) * (-f_drag) + math.cos(alpha) * (-f_lift), 0, 0, 0])
    # cross-flow drag
    y_h = n_h = 0.0
    dx = L / 20
    for i in range(21):
        x = -L / 2 + i * dx
        ucf = abs(nu_r[1] + x * nu_r[5]) * (nu_r[1] + x * nu_r[5])
        y_h -= 0.5 * RHO * DIAM * 1.197729 * ucf * dx
        n_h -= 0.5 * RHO * DIAM * 1.197729 * x * ucf * dx
    tau_cf = np.array([0, y_h, 0, 0, 0, n_h])
    # Coriolis, damping, restoring
    c_a = m2c(MA, nu_r)
    for i, j in MUNK_ENTRIES:
        c_a[i, j] = 0.0
    c = m2c(MRB, nu_r) + c_a
    d = D_LIN.copy()
    d[0, 0] *= math.exp(-3 * U_r)
    d[1, 1] *= math.exp(-3 * U_r)
    phi, theta = eta[3], eta[4]
    cth, sth, cph, sph = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    g = np.array([(W - BUOY) * sth, -(W - BUOY) * cth * sph, -(W - BUOY) * cth * cph,
                  -(R_BG[1] * W - R_BB[1] * BUOY) * cth * cph + (R_BG[2] * W - R_BB[2] * BUOY) * cth * sph,
                  (R_BG[2] * W - R_BB[2] * BUOY) * sth + (R_BG[0] * W - R_BB[0] * BUOY) * cth * cph,
                  -(R_BG[0] * W - R_BB[0] * BUOY) * cth * sph - (R_BG[1] * W - R_BB[1] * BUOY) * sth])
    nu_dot = dnu_c + MINV @ (tau + tau_ld + tau_cf - (c + d) @ nu_r - g)
    act_dot = (np.asarray(cmd, dtype=float) - np.array([delta_r, delta_s, n])) / T_LAG
    return nu_dot, act_dot


def reference_eta_dot(eta, nu):
    return np.concatenate((rzyx(*eta[3:6]) @ nu[0:3], tzyx(eta[3], eta[4]) @ nu[3:6]))


def reference_rhs(t, y, cmd, v_c=0.0, beta_c=0.0, roll_scale=0.1):
    nu_dot, act_dot = reference_nu_dot(y[0:6], y[6:12], y[12:15], cmd, v_c, beta_c, roll_scale)
    return np.concatenate((reference_eta_dot(y[0:6], y[6:12]), nu_dot, act_dot))


def continuous_solution(cmd, duration, t_eval, v_c=0.0, beta_c=0.0):
    y0 = np.zeros(15)
    y0[2] = Z0
    sol = solve_ivp(reference_rhs, (0.0, duration), y0, method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=t_eval, args=(cmd, v_c, beta_c))
    assert sol.success, sol.message
    return sol.y.T  # rows: eta (6), nu (6), act (3)


def reference_step(eta, nu, act, cmd, h, v_c=0.0, beta_c=0.0):
    """Fossen's step: nu and the saturated lags forward with the old state, then eta with the new nu."""
    nu_dot, act_dot = reference_nu_dot(eta, nu, act, cmd, v_c, beta_c)
    nu = nu + h * nu_dot
    act = np.clip(act, -LIMITS, LIMITS) + h * act_dot
    eta = eta + h * reference_eta_dot(eta, nu)
    return eta, nu, act


def reference_run(cmd, duration, h, v_c=0.0, beta_c=0.0):
    eta, nu, act = np.zeros(6), np.zeros(6), np.zeros(3)
    eta[2] = Z0
    out = [np.concatenate((eta, nu, act))]
    for _ in range(round(duration / h)):
        eta, nu, act = reference_step(eta, nu, act, cmd, h, v_c, beta_c)
        out.append(np.concatenate((eta, nu, act)))
    return np.array(out)


# -- helpers -----------------------------------------------------------------------------------------------------

CURRENT = (0.5, math.radians(170.0))  # Fossen's example: V_c = 0.5 m/s, beta_c = 170 deg (flowing towards it)
CASES = {
    "turn-and-dive": ((math.radians(5), math.radians(2), 1525.0), (0.0, 0.0)),
    "turn-and-dive-in-current": ((math.radians(5), math.radians(2), 1525.0), CURRENT),
    "10-deg-turn-in-current": ((math.radians(10), 0.0, 1200.0), CURRENT),
}


def commands(cmd):
    return {"rudder_rad": cmd[0], "stern_plane_rad": cmd[1], "n_rpm": cmd[2]}


START = np.zeros(16)  # at rest at Z0, level, the lags at 0
START[2], START[3] = Z0, 1.0


def run(cmds, duration_s, dt, **options):
    """``simulate`` from rest at Z0 (fully submerged, where Fossen's model applies)."""
    return simulate(cmds, duration_s, dt, initial=START, **options)


def quat_from_euler(phi, theta, psi):
    cp, sp = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([cy * ct * cp + sy * st * sp, cy * ct * sp - sy * st * cp, cy * st * cp + sy * ct * sp,
                     sy * ct * cp - cy * st * sp])


def quat_rate(q, w):
    q0, q1, q2, q3 = q
    tq = 0.5 * np.array([[-q1, -q2, -q3], [q0, -q3, q2], [q3, q0, -q1], [-q2, q1, q0]])
    return tq @ w


def random_states(n, seed=7):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        eta = rng.normal(size=6) * [20, 20, 10, 0.2, 0.3, 2.0]
        eta[2] = Z0 + abs(eta[2])  # fully submerged
        nu = rng.normal(size=6) * [0.5, 0.2, 0.2, 0.1, 0.1, 0.2] + [1.5, 0, 0, 0, 0, 0]
        act = rng.uniform(-1.2, 1.2, size=3) * LIMITS  # some outside the limits: saturated before use
        cmd = rng.uniform(-1, 1, size=3) * LIMITS
        yield eta, nu, act, cmd


# -- the continuous-time solution --------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_rk4_agrees_with_the_continuous_time_solution(case):
    cmd, (v_c, beta_c) = CASES[case]
    duration, dt = 200.0, 0.02
    tr = run(commands(cmd), duration, dt, current_speed=v_c, current_direction_rad=beta_c, every=50)
    ref = continuous_solution(cmd, duration, tr.t, v_c, beta_c)
    assert np.max(np.abs(tr.eta[:, 0:3] - ref[:, 0:3])) < 1e-4  # m, over 200 s
    assert np.max(np.abs(tr.eta[:, 3:6] - ref[:, 3:6])) < 1e-6  # rad
    assert np.max(np.abs(tr.nu - ref[:, 6:12])) < 1e-5
    assert np.max(np.abs(tr.actuators - ref[:, 12:15]) / LIMITS) < 1e-8
    assert np.ptp(ref[:, 0]) > 50.0 and np.ptp(ref[:, 2]) > 0.5  # it did travel, turn and change depth


@pytest.mark.slow
def test_the_contributor_composition_also_agrees_with_the_continuous_time_solution():
    cmd, (v_c, beta_c) = CASES["turn-and-dive-in-current"]
    tr = run(commands(cmd), 60.0, 0.01, params=Remus100Params(fused=False), current_speed=v_c,
                  current_direction_rad=beta_c, every=100)
    ref = continuous_solution(cmd, 60.0, tr.t, v_c, beta_c)
    assert np.max(np.abs(tr.eta[:, 0:3] - ref[:, 0:3])) < 1e-4


# -- the steppers, step for step ---------------------------------------------------------------------------------


@pytest.mark.parametrize("fused", [True, False])
def test_semi_implicit_euler_step_equals_the_same_scheme_on_the_reference(fused):
    """nu and the saturated lags forward with the reference's rates, then the pose with the new nu."""
    env = fossen_environment(*CURRENT)
    body, contributors = build_remus100(Remus100Params(fused=fused), env)
    h = 0.02
    for eta, nu, act, cmd in random_states(25):
        x = body.initial_state(eta[0:3], eta[3:6], nu, act)
        ours = body.semi_implicit_euler(3.0, x, h, commands(cmd), env, contributors, {})
        a0 = np.clip(act, -LIMITS, LIMITS)
        nu_dot, act_dot = reference_nu_dot(eta, nu, a0, cmd, *CURRENT)
        nu1 = nu + h * nu_dot
        q0 = quat_from_euler(*eta[3:6])
        q1 = q0 + h * quat_rate(q0, nu1[3:6])
        expected = np.concatenate((eta[0:3] + h * rzyx(*eta[3:6]) @ nu1[0:3], q1 / np.linalg.norm(q1), nu1,
                                   a0 + h * act_dot))
        assert np.max(np.abs(ours - expected)) < 1e-12


def test_semi_implicit_euler_tracks_fossens_own_loop():
    """Fossen's loop integrates Euler angles, ours the quaternion: an O(dt) difference, bounded here."""
    cmd = (math.radians(10), 0.0, 1525.0)
    fossen = reference_run(cmd, 200.0, 0.02, *CURRENT)
    ours = run(commands(cmd), 200.0, 0.02, integrator="semi_implicit_euler", current_speed=CURRENT[0],
                    current_direction_rad=CURRENT[1])
    assert np.max(np.abs(ours.eta[:, 0:3] - fossen[:, 0:3])) < SEMI_IMPLICIT_VS_FOSSEN_M
    assert np.max(np.abs(ours.nu - fossen[:, 6:12])) < 1e-4
    assert np.max(np.abs(ours.actuators - fossen[:, 12:15])) < 1e-9


@pytest.mark.parametrize("current_model", ["fossen", "hub"])
@pytest.mark.parametrize("keep_munk_terms", [False, True])
def test_fused_path_equals_the_contributor_composition(current_model, keep_munk_terms):
    env = fossen_environment(0.4, 1.0)
    env.current_variation_amplitude = 0.2  # a time-varying current: the RK4 stages see three values
    fused, composed = (build_remus100(Remus100Params(current_model=current_model, keep_munk_terms=keep_munk_terms,
                                                     fused=f), env) for f in (True, False))
    (bf, cf), (bc, cc) = fused, composed
    assert bf._fusable(cf) and not bc._fusable(cc) and not bf._fusable(cf + [cf[0]])
    for eta, nu, act, cmd in random_states(20, seed=3):
        x = bf.initial_state(eta[0:3], eta[3:6], nu, act)
        u = commands(cmd)
        d_f, d_c = bf.fused_derivative(5.0, x, u, env), bf.composed_derivative(5.0, x, u, env, cf, {})
        np.testing.assert_allclose(d_f, d_c, rtol=1e-12, atol=1e-12 * (1.0 + np.max(np.abs(d_c))))
        for step in ("rk4", "semi_implicit_euler"):
            y_f = getattr(bf, step)(5.0, x, 0.02, u, env, cf, {})
            y_c = getattr(bc, step)(5.0, x, 0.02, u, env, cc, {})
            np.testing.assert_allclose(y_f, y_c, rtol=1e-12, atol=1e-12)
    p = dict(current_speed=0.3, current_direction_rad=1.0)
    a = run(commands((0.1, 0.03, 1525.0)), 20.0, 0.02, **p)
    b = run(commands((0.1, 0.03, 1525.0)), 20.0, 0.02, params=Remus100Params(fused=False), **p)
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-12)


def test_hub_coriolis_and_zeroed_munk_terms_give_the_reference_coriolis():
    body, contributors = build_remus100()
    munk = next(c for c in contributors if c.name == "zeroed_munk_terms")
    env = fossen_environment()
    for eta, nu, act, _ in random_states(10, seed=11):
        x = body.initial_state(eta[0:3], eta[3:6], nu, act)
        s = body.state(0.0, x, env, {})
        hub = coriolis_rb_times(body.m, body.r_g, body.i_o, s.nu_r) + coriolis_added_times(body.m_a, s.nu_r)
        c_a = m2c(MA, s.nu_r)
        for i, j in MUNK_ENTRIES:
            c_a[i, j] = 0.0
        reference = (m2c(MRB, s.nu_r) + c_a) @ s.nu_r
        assert hub - munk.force(s, {}, env) == pytest.approx(reference, abs=1e-12)
        assert coriolis_times(body.M, s.nu_r) == pytest.approx(hub, abs=1e-12)  # C of M = M_RB + M_A: the sum
    assert body.M == pytest.approx(M, rel=1e-14) and body.m == pytest.approx(31.0294, abs=1e-4)


# -- the facts file's reference numbers --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def full_ahead():
    return run({"n_rpm": 1525.0}, 120.0, 0.02)


@pytest.fixture(scope="module")
def turning():
    return run({"n_rpm": 1525.0, "rudder_rad": math.radians(10)}, 200.0, 0.02)


@pytest.mark.parametrize("n_rpm, u_ss", [(250, 0.3976), (500, 0.8314), (750, 1.2542), (1000, 1.6741),
                                         (1250, 2.0930), (1525, 2.5536)])
def test_steady_surge_against_rpm(n_rpm, u_ss):
    tr = run({"n_rpm": float(n_rpm)}, 100.0, 0.02, every=250)
    assert tr.nu[-1, 0] == pytest.approx(u_ss, abs=1e-3)
    assert abs(tr.nu[-1, 0] - tr.nu[-2, 0]) < 1e-7  # steady


def test_full_ahead_rise_time_and_steady_roll(full_ahead):
    u = full_ahead.nu[:, 0]
    i = int(np.argmax(u >= 0.9 * u[-1]))
    t90 = float(np.interp(0.9 * u[-1], u[i - 1:i + 1], full_ahead.t[i - 1:i + 1]))
    assert t90 == pytest.approx(3.3, abs=0.05)
    assert math.degrees(full_ahead.eta[-1, 3]) == pytest.approx(1.02, abs=0.05)


def test_ten_degree_rudder_turning_circle(turning):
    late = turning.t >= 100.0
    r = turning.nu[late, 5]
    speed = np.linalg.norm(turning.nu[late, 0:3], axis=1)
    assert np.ptp(r) < 1e-6 and r[-1] == pytest.approx(0.10286, abs=1e-5)
    assert speed[-1] == pytest.approx(2.528, abs=5e-4)
    assert 2 * speed[-1] / r[-1] == pytest.approx(49.1, rel=5e-3)
    x, y = turning.eta[late, 0], turning.eta[late, 1]  # circle fit (Kasa): x^2 + y^2 = 2 a x + 2 b y + c
    a, b, c = np.linalg.lstsq(np.column_stack((2 * x, 2 * y, np.ones_like(x))), x * x + y * y, rcond=None)[0]
    radius = math.sqrt(c + a * a + b * b)
    assert np.max(np.abs(np.hypot(x - a, y - b) - radius)) < 1e-3  # a circle indeed
    assert 2 * radius == pytest.approx(49.1, rel=5e-3)
    sink = np.polyfit(turning.t[late], turning.eta[late, 2], 1)[0]
    assert sink == pytest.approx(0.02, abs=2e-3)


# -- derived from the equations -----------------------------------------------------------------------------------


def test_force_balance_at_the_steady_surge(full_ahead):
    """At the steady state the contributors' forces balance C(nu_r) nu_r, component by component."""
    body, contributors = build_remus100()
    env = fossen_environment()
    s = body.state(120.0, full_ahead.x[-1], env, {})
    forces = {c.name: c.force(s, {}, env) for c in contributors}
    coriolis = coriolis_rb_times(body.m, body.r_g, body.i_o, s.nu_r) + coriolis_added_times(body.m_a, s.nu_r)
    residual = sum(forces.values()) - coriolis
    thrust = forces["propeller"][0]
    assert thrust > 10.0 and np.max(np.abs(residual)) < 1e-6 * thrust
    # surge: thrust = hull drag + linear damping; roll: propeller torque = restoring moment
    x_sum = forces["propeller"][0] + forces["hull_lift_drag"][0] + forces["linear_damping"][0]
    assert abs(x_sum) < 1e-6 * thrust
    # The sway left from the start decays slowly (D22 exp(-3 U_r) is tiny at speed); its acceleration, ~2e-7 m/s^2,
    # is what remains in Y and, through M[3, 1] = -m z_g, in K: 1e-7 N m of the 0.108 N m below.
    phi, theta = full_ahead.eta[-1, 3], full_ahead.eta[-1, 4]
    assert abs(forces["propeller"][3] + forces["restoring"][3]) < 1e-6
    assert forces["propeller"][3] == pytest.approx(W * R_BG[2] * math.cos(theta) * math.sin(phi), rel=1e-5)


@pytest.mark.parametrize("n_rpm", [250.0, 1000.0, 1525.0])
def test_steady_surge_is_the_root_of_the_surge_balance(n_rpm):
    """(1 - t) X_prop(u) = 1/2 rho u^2 S CD_0 + D11 exp(-3u) u, solved alone (sway, heave, roll couple < 1e-5)."""
    n = n_rpm / 60

    def surplus(u):
        thrust = RHO * 0.14 ** 4 * (0.4566 * n * n + (0.1798 - 0.4566) / 0.6632 * (0.944 * u / 0.14) * n)
        return 0.9 * thrust - 0.5 * RHO * u * u * S_HULL * CD_0 - D_LIN[0, 0] * math.exp(-3 * u) * u

    u_ss = brentq(surplus, 0.01, 5.0, xtol=1e-14)
    tr = run({"n_rpm": n_rpm}, 100.0, 0.02, every=500)
    assert tr.nu[-1, 0] == pytest.approx(u_ss, abs=1e-5)


def test_plus_and_minus_rudder_mirror_the_path():
    """Without the propeller's roll torque (the model's one handedness) the mirror is exact."""
    mirror = Remus100Params(propeller_roll_torque_scale=0.0)
    a, b = (run({"n_rpm": 1525.0, "rudder_rad": d}, 100.0, 0.02, params=mirror, current_speed=0.3)
            for d in (math.radians(5), -math.radians(5)))
    assert np.ptp(a.eta[:, 1]) > 20.0
    assert np.max(np.abs(a.eta[:, 0] - b.eta[:, 0])) < 1e-9  # x, z, theta the same
    assert np.max(np.abs(a.eta[:, 2] - b.eta[:, 2])) < 1e-9
    assert np.max(np.abs(a.eta[:, 4] - b.eta[:, 4])) < 1e-12
    for k in (1, 3, 5):  # y, phi, psi change sign
        assert np.max(np.abs(a.eta[:, k] + b.eta[:, k])) < 1e-9
    c, d = (run({"n_rpm": 1525.0, "rudder_rad": d}, 100.0, 0.02) for d in (math.radians(5), -math.radians(5)))
    assert 1e-3 < np.max(np.abs(c.eta[:, 1] + d.eta[:, 1])) < 1.0  # the roll torque breaks it, a little


def test_zero_commands_from_rest_stay_at_rest():
    tr = run({}, 30.0, 0.02, current_speed=0.0)
    assert np.max(np.abs((tr.x - START)[:, [0, 1, 2, 4, 5, 6] + list(range(7, 16))])) < 1e-12


def test_lag_states_are_saturated_before_use_and_before_integration():
    body, contributors = build_remus100()
    env = fossen_environment()
    x = body.initial_state(nu=(1.5, 0, 0, 0, 0, 0), lags=(0.5, -0.5, 3000.0))  # all beyond the limits
    inputs = commands((0.5, -0.5, 3000.0))
    x1 = body.semi_implicit_euler(0.0, x, 0.02, inputs, env, contributors, {})
    assert x1[13:16] == pytest.approx([DELTA_MAX + 0.02 * (0.5 - DELTA_MAX) / 0.1,
                                       -DELTA_MAX + 0.02 * (-0.5 + DELTA_MAX) / 0.1, N_MAX + 0.02 * (3000 - N_MAX)])
    assert body.actuator_states(x1) == {"rudder_rad": DELTA_MAX, "stern_plane_rad": -DELTA_MAX, "n_rpm": N_MAX}
    s = body.state(0.0, x, env, {})
    clipped = body.state(0.0, body.initial_state(nu=(1.5, 0, 0, 0, 0, 0), lags=(DELTA_MAX, -DELTA_MAX, N_MAX)),
                         env, {})
    for c in contributors[-2:]:
        assert np.array_equal(c.force(s, {}, env), c.force(clipped, {}, env))
    tr = run({"rudder_rad": 1.0, "n_rpm": 5000.0}, 30.0, 0.02)  # commands clipped as the plant does
    assert tr.actuators[-1] == pytest.approx([DELTA_MAX, 0.0, N_MAX], rel=1e-6)


# -- the plant ------------------------------------------------------------------------------------------------------


def test_params_and_helper_refuse_what_they_do_not_know():
    with pytest.raises(ValidationError):
        Remus100Params(n_max=1000)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="unknown REMUS 100 command"):
        simulate({"rudder": 0.1}, 1.0)
    p = Remus100Params()
    assert (p.integration_step, p.rho_kg_m3, p.n_max_rpm, p.fin_max_deg) == (0.02, 1026.0, 1525.0, 15.0)


class FullAheadTurn(Agent):
    loop = 10.0

    def step(self) -> None:
        now = self.ctx.now()
        self.ctx.publish("actuator/n_rpm", ActuatorCommand(t=now, value=1525.0, unit="rpm"))
        self.ctx.publish("actuator/rudder_rad", ActuatorCommand(t=now, value=math.radians(10), unit="rad"))


@pytest.mark.mission
def test_remus100_runs_as_a_plant_in_the_runtime():
    reg = Registry.from_entry_points()
    if reg.get("vehicles", "remus100") is None:
        reg.register("vehicles", "remus100", Remus100)
    reg.register("agents", "full-ahead-turn", FullAheadTurn)
    m = Mission.model_validate({
        "name": "remus100", "vehicle": {"type": "remus100"}, "clock": {"until": 40.0},
        "network": {"listen": [endpoint()]}, "agents": [{"type": "full-ahead-turn"}],
        "success": [{"name": "speed", "truth": "u", "min": 2.4, "max": 2.6, "from": 30.0},
                    {"name": "yaw rate", "truth": "r", "min": 0.100, "max": 0.106, "from": 30.0},
                    {"name": "shaft", "truth": "state.n_rpm", "min": 1524.0, "max": 1525.0, "from": 30.0},
                    {"name": "rudder", "truth": "state.rudder_rad", "min": 0.1745, "max": 0.1746, "from": 30.0}],
    })
    result = asyncio.run(Runtime(m, reg).run())
    assert result.status == "succeeded", (result.reasons, result.criteria)
