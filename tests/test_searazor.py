"""The Searazor plant (seed 000): adhesion, Coulomb stick, holding on the wall, steering, thruster.

The body and contributors are built directly (no agent context) and integrated
with ``vehicles.searazor.simulate``, which steps exactly as the plant does (RK4
at the vehicle's ``integration_step``, then every contributor's ``advance``).
The hull is a vertical plate through the origin facing south (normal -x NED);
on it the body x axis points up (-z NED), y east, z into the plate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from eaauvs._mission import EnvironmentSpec
from eaauvs._environment import Environment, PlateHull
from vehicles.forces.vectored_thruster import VectoredThruster
from eaauvs.kinematics import quat_to_rotation
from eaauvs._rigid_body import Contributor, PlantState
from vehicles.searazor import (Searazor, SearazorParams, SimRun, build_searazor, prime, searazor_initial_state,
                               simulate)

ADHESION = 180.0  # N per wheel, the paper's figure
MU = SearazorParams().friction
N_REST = 2 * ADHESION  # tyre force at rest: each tyre carries its wheel's full pull


class PlateForce(Contributor):
    """A constant external force at the origin, fixed in NED (the test's pull or push).

    Fixed in NED, not in the body: a body-fixed pull through the axle is a follower
    force that tips a braked two-wheeler about its contact line (moment F r sin theta).
    """

    name = "test_force"

    def __init__(self, force_ned: tuple[float, float, float]) -> None:
        self.f = np.asarray(force_ned, dtype=float)

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return np.concatenate((state.R.T @ self.f, np.zeros(3)))


def run(t_end: float, *, force=(0.0, 0.0, 0.0), inputs=None, sample=0.01, **params) -> SimRun:
    p = SearazorParams(**params)
    env = Environment(hull=PlateHull(math.pi / 2))
    body, contributors = build_searazor(p, env)
    contributors.append(PlateForce(force))
    x0 = searazor_initial_state(p, env)
    return simulate(body, contributors, env, x0, t_end, h=p.integration_step, inputs=inputs, sample=sample)


def heading_on_wall(x: np.ndarray) -> float:
    """Yaw about the plate normal: 0 with the chassis pointing up, positive turning right (east)."""
    bx = quat_to_rotation(x[3:7])[:, 0]
    return math.atan2(bx[1], -bx[2])


# -- the initial state and the plant class --------------------------------------------------


def test_initial_state_on_the_wall_is_an_equilibrium_with_the_reported_names():
    p = SearazorParams()
    env = Environment(hull=PlateHull(math.pi / 2))
    body, contributors = build_searazor(p, env)
    x0 = searazor_initial_state(p, env)
    r = quat_to_rotation(x0[3:7])
    assert np.allclose(r, [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)  # R_y(+90 deg): z_b into the plate
    assert x0[0] == pytest.approx(-(p.wheel_radius - ADHESION / p.tyre_stiffness))  # axle at the static deflection
    prime(body, contributors, x0, {}, env)
    d: dict[str, float] = {}
    for c in contributors:
        d.update(c.internal())
    for key in ("wheel_left_angle_rad", "wheel_left_speed_rad_s", "wheel_right_angle_rad", "wheel_right_speed_rad_s",
                "contact_normal_force_n", "attached", "adhesion_margin_n", "wheel_left_traction_n",
                "wheel_right_traction_n", "thruster_angle_rad", "thruster_angle_cmd_rad", "thruster_moment_nm",
                "theta_surface_rad"):
        assert key in d, key
    assert d["attached"] == 1.0
    assert d["contact_normal_force_n"] == pytest.approx(N_REST, rel=1e-9)
    assert d["adhesion_margin_n"] == pytest.approx(ADHESION, rel=1e-9)
    assert d["theta_surface_rad"] == pytest.approx(0.0, abs=1e-12)
    # with the thruster off, nothing moves: the generalised force on the hub is zero
    no_thrust = SearazorParams(thrust=0.0)
    body, contributors = build_searazor(no_thrust, env)
    prime(body, contributors, x0, {}, env)
    assert np.abs(body.derivative(0.0, x0, {}, env, contributors, {})[7:13]).max() < 1e-9


def test_the_plant_builds_without_a_hull_on_a_vertical_plate_and_declares_its_actuators():
    plant = Searazor(None, SearazorParams(), environment=EnvironmentSpec())  # type: ignore[arg-type]
    plant.env = Environment.from_spec(plant.environment)
    assert plant.env.hull is None
    plant.body, plant.contributors = plant.build(plant.env)
    assert isinstance(plant.env.hull, PlateHull) and plant.env.hull.inclination == pytest.approx(math.pi / 2)
    assert [a.name for a in plant.actuators()] == ["wheel_left_torque_nm", "wheel_right_torque_nm",
                                                   "thruster_angle_rad"]
    assert plant.sensor_models()[0].name == "imu"
    assert SearazorParams().integration_step == 0.002
    x0 = plant.initial_state()
    assert plant.contributors[0].internal()["attached"] == 1.0
    assert np.allclose(quat_to_rotation(x0[3:7])[:, 2], (1.0, 0.0, 0.0))


@pytest.mark.parametrize("inclination_deg", [0.0, 45.0, 135.0])
def test_on_an_inclined_plate_the_start_is_the_pitch_of_the_plate(inclination_deg):
    env = Environment(hull=PlateHull(math.radians(inclination_deg), (1.0, 2.0, 3.0)))
    x0 = searazor_initial_state(SearazorParams(), env)
    r = quat_to_rotation(x0[3:7])
    b = math.radians(inclination_deg)
    assert np.allclose(r, [[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]], atol=1e-12)


# -- adhesion: two wheels of 180 N each -------------------------------------------------------


@pytest.mark.parametrize("fraction, attached", [(0.9, True), (1.1, False)])
def test_a_pull_off_the_plate_detaches_above_twice_180_n(fraction, attached):
    """Wheels braked, thruster off; a pull normal to the plate (-x NED, off it) at the origin.

    Threshold: 2 x 180 N = 360 N (each wheel's magnet holds up to 180 N). At 90 %
    (324 N) the tyres still carry 36 N and the gap stays shut; at 110 % (396 N)
    the vehicle lifts off, the pull falls with the gap and it flies free.
    """
    pull = fraction * 2 * ADHESION
    r = run(2.0, force=(-pull, 0.0, 0.0), thrust=0.0, wheel_brake=True)
    gap = np.maximum(r.series("wheel_left_gap_m"), r.series("wheel_right_gap_m"))
    stand_off = -(r.x[:, 0] - r.x[0, 0])  # motion off the plate (normal -x NED)
    if attached:
        assert gap.max() < 1e-3 and stand_off.max() < 1e-3
        assert r.series("attached").min() == 1.0
        assert r.internal[-1]["contact_normal_force_n"] == pytest.approx(N_REST - pull, rel=1e-3)  # 36 N
        assert r.internal[-1]["adhesion_margin_n"] == pytest.approx((N_REST - pull) / 2, rel=1e-3)  # 18 N a wheel
    else:
        assert gap[-1] > 5e-3 and stand_off[-1] > 5e-3
        assert r.internal[-1]["attached"] == 0.0 and r.internal[-1]["contact_normal_force_n"] == 0.0
        assert r.internal[-1]["adhesion_margin_n"] < -0.99 * ADHESION  # the pull is gone with the gap
        t_off = r.t[np.argmax(gap > 5e-3)]
        assert t_off < 0.5


# -- lateral Coulomb stick ------------------------------------------------------------------------


@pytest.mark.parametrize("brake", [False, True])
def test_no_lateral_slip_below_the_coulomb_threshold(brake):
    """A lateral push (east, along the wheel axis) of 80 % of mu N = 0.8 x 0.5 x 360 N = 144 N for 5 s.

    The tyres shear by 72 N / 2e5 N/m = 0.36 mm each and stick: the vehicle moves
    0.38 mm and stops.
    """
    push = 0.8 * MU * N_REST
    r = run(5.0, force=(0.0, push, 0.0), thrust=0.0, wheel_brake=brake, sample=0.05)
    lateral = r.x[:, 1] - r.x[0, 1]
    assert np.abs(lateral).max() < 1e-3
    assert lateral[-1] == pytest.approx(push / (2 * SearazorParams().shear_stiffness), rel=0.1)
    assert abs(lateral[-1] - lateral[len(lateral) // 2]) < 1e-6  # stuck: no creep in the second half
    assert r.series("wheel_left_lateral_force_n")[-1] + r.series("wheel_right_lateral_force_n")[-1] == \
        pytest.approx(-push, rel=1e-3)


def test_above_the_coulomb_threshold_it_slides():
    """At 120 % of mu N (216 N) the wheels slide at the Coulomb force mu N (180 N in all)."""
    push = 1.2 * MU * N_REST
    r = run(2.0, force=(0.0, push, 0.0), thrust=0.0, wheel_brake=True, sample=0.05)
    lateral = r.x[:, 1] - r.x[0, 1]
    assert lateral[-1] > 10e-3
    d = r.internal[-1]
    for side in ("left", "right"):  # each tyre's friction vector sits on its Coulomb circle, mu N
        friction = math.hypot(d[f"wheel_{side}_lateral_force_n"], d[f"wheel_{side}_traction_n"])
        assert friction == pytest.approx(MU * d[f"wheel_{side}_normal_force_n"], rel=1e-6)
    assert d["wheel_left_lateral_force_n"] + d["wheel_right_lateral_force_n"] < -0.9 * MU * N_REST
    assert d["attached"] == 1.0


# -- holding on the wall -------------------------------------------------------------------------


def test_locked_wheels_hold_the_vehicle_on_the_wall_against_gravity():
    """Wheels braked, thruster off, 10 s.

    Trimmed neutral (the paper) and upright, it is at rest. Trimmed 20 N heavy with
    the chassis horizontal (heading 90 deg, so the weight acts along the wheel
    axis), the lateral stick carries the 20 N and the braked wheels the gravity
    moment about the plate normal: it sags 0.05 mm. With the wheels free the same
    vehicle swings down and rolls off down the wall.

    (Upright and heavy, a two-wheeled body tips about its contact line even with
    the wheels braked: that attitude is the thruster's job, as in the paper.)
    """
    upright = run(10.0, thrust=0.0, wheel_brake=True, sample=0.1)
    assert np.abs(upright.x[:, 2] - upright.x[0, 2]).max() < 1e-3
    heavy = dict(thrust=0.0, ballast_n=20.0, initial_heading_deg=90.0, sample=0.1)
    held = run(10.0, wheel_brake=True, **heavy)
    sag = held.x[:, 2] - held.x[0, 2]
    assert np.abs(sag).max() < 1e-3
    assert abs(sag[-1] - sag[len(sag) // 2]) < 1e-5  # no creep
    assert held.series("attached").min() == 1.0
    weight = held.series("wheel_left_lateral_force_n")[-1] + held.series("wheel_right_lateral_force_n")[-1]
    assert abs(weight) == pytest.approx(20.0, rel=1e-3)
    free = run(10.0, wheel_brake=False, **heavy)
    assert free.x[-1, 2] - free.x[0, 2] > 10e-3


# -- steering ------------------------------------------------------------------------------------------


def test_equal_wheel_torques_drive_it_straight_up_the_wall():
    tau = 0.2
    r = run(5.0, inputs={"wheel_left_torque_nm": tau, "wheel_right_torque_nm": tau}, thrust=0.0, sample=0.05)
    climb = -(r.x[-1, 2] - r.x[0, 2])
    assert climb > 0.5  # 1.2 m in 5 s
    assert abs(r.x[-1, 1] - r.x[0, 1]) < 1e-6 and abs(heading_on_wall(r.x[-1])) < 1e-6
    d = r.internal[-1]
    assert d["wheel_left_speed_rad_s"] == pytest.approx(d["wheel_right_speed_rad_s"], rel=1e-9)
    u = -(r.x[-1, 2] - r.x[-2, 2]) / (r.t[-1] - r.t[-2])
    assert d["wheel_left_speed_rad_s"] * SearazorParams().wheel_radius == pytest.approx(u, rel=0.02)  # rolls
    # the traction's reaction torque lifts the nose off the wall (the paper's wheel moment)
    assert d["theta_surface_rad"] > 0.02
    assert d["attached"] == 1.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_differential_torque_turns_it_about_the_plate_normal(sign):
    """Left wheel forward, right wheel back: the vehicle turns right (towards +y) on the spot."""
    tau = 0.2 * sign
    r = run(5.0, inputs={"wheel_left_torque_nm": tau, "wheel_right_torque_nm": -tau}, thrust=0.0, sample=0.05)
    yaw = heading_on_wall(r.x[-1])
    assert sign * yaw > 0.3  # 0.56 rad, about the paper's 0.6 rad turn
    assert np.linalg.norm(r.x[-1, 0:3] - r.x[0, 0:3]) < 0.02
    assert r.series("attached").min() == 1.0
    n_b = quat_to_rotation(r.x[-1, 3:7])[:, 2]
    assert n_b @ np.array((1.0, 0.0, 0.0)) > 0.999  # the turn is about the plate normal


# -- the vectored thruster (equations 8-9) -------------------------------------------------------------


def test_vectored_thruster_rate_limit_cut_off_and_equations_8_9():
    th = VectoredThruster(20.0, (0.4, 0.0, 0.0), max_rate=5.0, time_constant=0.05)
    env = Environment(hull=PlateHull(math.pi / 2))
    p = SearazorParams()
    x0 = searazor_initial_state(p.model_copy(update={"initial_theta_surface_deg": 23.0}), env)
    body, _ = build_searazor(p, env)
    state = body.state(0.0, x0, env, {})
    inputs = {"thruster_angle_rad": 0.5}
    dt = 0.002
    for _ in range(25):  # 50 ms: the rate limiter allows 0.25 rad, the lag follows behind
        th.advance(dt, state, inputs, env)
    assert 0.0 < th.alpha < 0.25 and th.limited == pytest.approx(0.25)
    for _ in range(475):
        th.advance(dt, state, inputs, env)
    a = th.alpha
    assert a == pytest.approx(0.5, abs=1e-3)
    tau = th.force(state, inputs, env)
    assert tau[4] == pytest.approx(20.0 * 0.4 * math.sin(a))  # eq. 8
    d = th.internal()
    theta = math.radians(23.0)
    assert d["theta_surface_rad"] == pytest.approx(theta)
    # eq. 9 in the surface frame: the body force resolved along and off the plate
    f_ned = state.R @ tau[0:3]
    n_out = np.array((-1.0, 0.0, 0.0))
    up_the_plate = state.R[:, 0] - (state.R[:, 0] @ n_out) * n_out  # the chassis axis projected on the plate
    up_the_plate /= np.linalg.norm(up_the_plate)
    assert f_ned @ up_the_plate == pytest.approx(20.0 * math.cos(theta + a))  # F_x
    assert f_ned @ n_out == pytest.approx(20.0 * math.sin(theta + a))  # F_z, off the plate
    assert d["thruster_force_along_surface_n"] == pytest.approx(20.0 * math.cos(theta + a))
    assert d["thruster_force_off_surface_n"] == pytest.approx(20.0 * math.sin(theta + a))
    assert d["thruster_moment_nm"] == pytest.approx(tau[4])


# -- the paper's simulation results (Figures 13 and 15), with a test-local PID on theta --------


class ThetaPid:
    """alpha = kp e + ki int e + kd de/dt, e = theta_ref - theta_surface (the paper's attitude loop)."""

    def __init__(self, ref, kp=3.0, ki=3.0, kd=1.0, dt=0.01, wheel_torque=lambda t: 0.0) -> None:
        self.ref, self.kp, self.ki, self.kd, self.dt = ref, kp, ki, kd, dt
        self.wheel_torque = wheel_torque
        self.integral = 0.0
        self.prev: float | None = None

    def __call__(self, t: float, x: np.ndarray, d: dict[str, float]) -> dict[str, float]:
        e = self.ref(t) - d["theta_surface_rad"]
        self.integral += e * self.dt
        de = 0.0 if self.prev is None else (e - self.prev) / self.dt
        self.prev = e
        tau = self.wheel_torque(t)
        return {"thruster_angle_rad": self.kp * e + self.ki * self.integral + self.kd * de,
                "wheel_left_torque_nm": tau, "wheel_right_torque_nm": tau}


THETA = math.radians(23.0)  # the paper's theta = -23 deg, a 23 deg lift off the hull in our sign


def ramp(t: float) -> float:
    return THETA * min(1.0, t / 0.9)  # the paper's predefined ramp over the first 0.9 s


def closed_loop(t_end: float, control, env: Environment, **params) -> SimRun:
    p = SearazorParams(**params)
    body, contributors = build_searazor(p, env)
    x0 = searazor_initial_state(p, env)
    return simulate(body, contributors, env, x0, t_end, h=p.integration_step, control=control, sample=0.01)


def test_figure_13_attitude_follows_the_ramp_and_settles_after_the_wheels_start():
    """Ramp to 23 deg in 0.9 s with the thruster; at 2 s both wheels drive (0.5 N m); their reaction
    lifts the nose, the thruster angle changes sign to counteract, theta settles (paper: by 7 s)."""
    r = closed_loop(10.0, ThetaPid(ramp, wheel_torque=lambda t: 0.5 if t >= 2.0 else 0.0),
                    Environment(hull=PlateHull(math.pi / 2)))
    theta = r.series("theta_surface_rad")
    alpha = r.series("thruster_angle_rad")
    off = np.nonzero(np.abs(theta - THETA) > math.radians(1.0))[0]
    assert r.t[off.max()] < 7.0  # within 1 deg for good before 7 s
    assert alpha[np.searchsorted(r.t, 1.9)] > 0.0 > alpha[-1]  # the paper's switch of the thruster angle
    assert r.series("attached").min() == 1.0
    assert r.x[-1, 2] - r.x[0, 2] < -1.0  # climbing


def test_figure_15_theta_is_held_in_the_papers_band_under_the_wave_disturbance():
    """Wheels fixed (braked), theta held at 23 deg against F_dis at l_dis = 0.25 m: a 0.1 Hz wave
    plus Gaussian noise. The amplitudes (10 N, 2 N at 2 Hz) are assumed: the paper gives none.
    Paper: theta stays in [16, 28] deg."""
    env = Environment(hull=PlateHull(math.pi / 2), disturbance_amplitude=10.0, disturbance_frequency_hz=0.1,
                      disturbance_noise_std=2.0, disturbance_noise_hz=2.0)
    r = closed_loop(20.0, ThetaPid(ramp), env, wheel_brake=True)
    late = r.t >= 7.0
    theta = np.degrees(r.series("theta_surface_rad")[late])
    assert 16.0 < theta.min() and theta.max() < 28.0
    assert theta.max() - theta.min() > 4.0  # the disturbance does move it
    moment = r.series("disturbance_moment_nm")
    assert np.abs(moment).max() > 2.0
    assert r.series("attached").min() == 1.0


# -- the integration step ---------------------------------------------------------------------


def _linearised_spectrum(brake: bool) -> np.ndarray:
    """Eigenvalues of the 12-state linearisation (position, rotation vector, nu) at rest on the wall."""
    p = SearazorParams(thrust=0.0, wheel_brake=brake)
    env = Environment(hull=PlateHull(math.pi / 2))
    body, contributors = build_searazor(p, env)
    x0 = searazor_initial_state(p, env)
    prime(body, contributors, x0, {}, env)

    def state(dz: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[0:3] += dz[0:3]
        a, (b0, b1, b2, b3) = x0[3:7], (1.0, *(0.5 * dz[3:6]))
        q = np.array((a[0] * b0 - a[1] * b1 - a[2] * b2 - a[3] * b3, a[0] * b1 + a[1] * b0 + a[2] * b3 - a[3] * b2,
                      a[0] * b2 - a[1] * b3 + a[2] * b0 + a[3] * b1, a[0] * b3 + a[1] * b2 - a[2] * b1 + a[3] * b0))
        x[3:7] = q / np.linalg.norm(q)
        x[7:13] += dz[6:12]
        return x

    def rate(x: np.ndarray) -> np.ndarray:
        dx = body.derivative(0.0, x, {}, env, contributors, {})
        return np.concatenate((dx[0:3], x[10:13], dx[7:13]))

    eps = 1e-7
    jac = np.zeros((12, 12))
    for i in range(12):
        d = np.zeros(12)
        d[i] = eps
        jac[:, i] = (rate(state(d)) - rate(state(-d))) / (2 * eps)
    return np.linalg.eigvals(jac)


@pytest.mark.parametrize("brake", [False, True])
def test_the_default_step_is_inside_the_rk4_stability_region_with_margin(brake):
    """The fastest mode is the roll on the tyres, over-damped: about -905 1/s; RK4's real-axis limit
    is |lambda h| < 2.785, so h < 3.0 ms. The default 2 ms keeps a 1.5x margin."""
    ev = _linearised_spectrum(brake)
    assert np.all(ev.real < 1e-6)  # stable at rest
    fastest = np.abs(ev).max()
    assert 800.0 < fastest < 1000.0
    h = SearazorParams().integration_step
    z = ev * h * 1.5
    assert np.all(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) <= 1.0)


def test_the_default_step_agrees_with_a_quarter_of_it():
    """Lateral stick and differential drive at 2 ms against 0.5 ms: the figures agree to 0.1 %."""
    def figures(h: float) -> np.ndarray:
        lat = run(1.0, force=(0.0, 0.8 * MU * N_REST, 0.0), thrust=0.0, integration_step=h, sample=0.1)
        turn = run(2.0, inputs={"wheel_left_torque_nm": 0.3, "wheel_right_torque_nm": -0.1}, thrust=0.0,
                   integration_step=h, sample=0.1)
        return np.array((lat.x[-1, 1] - lat.x[0, 1], heading_on_wall(turn.x[-1]), turn.x[-1, 2] - turn.x[0, 2]))

    assert figures(0.002) == pytest.approx(figures(0.0005), rel=1e-3)
