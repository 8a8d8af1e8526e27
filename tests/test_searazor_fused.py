"""The Searazor's fused RK4 step against the composed path (the hub's loop over its contributors).

Two bodies are built from the same parameters, one with ``fused=True`` (the
default: :class:`vehicles.searazor.SearazorBody`'s compiled step and the wheel
pair's compiled ``advance``), one with ``fused=False``, and integrated side by
side exactly as the plant steps (RK4, then ``body.state`` and every
contributor's ``advance``), with the same inputs, in two environments built
alike (the disturbance's noise from the same seed). After every step the
states and every reported internal value must agree to 1e-12, relative (with
an absolute 1e-12 where a value crosses zero): both paths call the same
compiled force laws; the order of a few sums differs (the plate's distance is
the hull's own method on the composed path).

The whole tick (``SearazorBody.integrate_tick``: several steps and their
``advance`` in one compiled call, as the plant takes it) is checked against the
plant's step loop on the fused body, to the same tolerance; the wheel and servo
states and the disturbance's draws too.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pytest

from eaauvs._environment import Environment, PlateHull
from eaauvs._rigid_body import Contributor
from vehicles.searazor import SearazorBody, SearazorParams, build_searazor, prime, searazor_initial_state

RTOL = 1e-12  # relative, per step
ATOL = 1e-12  # where a value crosses zero


def environment() -> Environment:
    return Environment(hull=PlateHull(math.pi / 2, (0.3, 0.0, 0.0)), disturbance_amplitude=6.0,
                       disturbance_frequency_hz=0.5, disturbance_noise_std=1.5, disturbance_noise_hz=5.0,
                       current_speed=0.15, current_direction=0.7, current_variation_amplitude=0.05,
                       current_variation_period=3.0, rng=np.random.default_rng(11))


def drive(t: float) -> dict[str, float]:
    """Climb and turn on the wheels while the thruster sweeps; a harder push on the left wheel at 1.5-2 s."""
    left, right = (0.8, 0.3) if t >= 0.3 else (0.0, 0.0)
    if 1.5 <= t < 2.0:
        left = 3.5
    return {"wheel_left_torque_nm": left, "wheel_right_torque_nm": right,
            "thruster_angle_rad": 0.5 * math.sin(2.0 * t) + 0.1}


def lift_off(t: float) -> dict[str, float]:
    """The thruster turned off the hull (alpha = pi/2), the wheels driven."""
    return {"wheel_left_torque_nm": 0.2, "wheel_right_torque_nm": -0.1, "thruster_angle_rad": math.pi / 2}


def side_by_side(params: dict, control: Callable[[float], dict[str, float]], t_end: float):
    """Integrate the fused and the composed body together; return both runs' states and reports per step."""
    runs = []
    for fused in (True, False):
        p = SearazorParams(fused=fused, **params)
        env = environment()
        body, contributors = build_searazor(p, env)
        x = searazor_initial_state(p, env)
        inputs = control(0.0)
        prime(body, contributors, x, inputs, env)
        runs.append((p, env, body, contributors, x))
    h = runs[0][0].integration_step
    n = int(round(t_end / h))
    xs = np.zeros((2, n, 13))
    reports: list[list[dict[str, float]]] = [[], []]
    for j, (p, env, body, contributors, x) in enumerate(runs):
        internal: dict[str, float] = {}
        t = 0.0
        for k in range(n):
            inputs = control(t)
            x = body.rk4(t, x, h, inputs, env, contributors, internal)
            t = (k + 1) * h
            s = body.state(t, x, env, internal)
            for c in contributors:
                c.advance(h, s, inputs, env)
            xs[j, k] = x
            d: dict[str, float] = {}
            for c in contributors:
                d.update(c.internal())
            reports[j].append(d)
    return runs, xs, reports


def assert_close(a, b, what: str = "") -> None:
    np.testing.assert_allclose(a, b, rtol=RTOL, atol=ATOL, err_msg=what)


def assert_agree(xs: np.ndarray, reports: list[list[dict[str, float]]]) -> None:
    fused, composed = xs
    assert_close(fused, composed, "states")
    keys = sorted(reports[1][0])
    assert sorted(reports[0][0]) == keys
    rf = np.array([[d[k] for k in keys] for d in reports[0]])
    rc = np.array([[d[k] for k in keys] for d in reports[1]])
    bad = ~np.isclose(rf, rc, rtol=RTOL, atol=ATOL)
    assert not bad.any(), f"reports differ: {sorted({keys[i] for i in np.nonzero(bad)[1]})}"


def series(reports: list[dict[str, float]], key: str) -> np.ndarray:
    return np.array([d[key] for d in reports])


def test_the_fused_step_is_taken_only_for_its_own_contributors_on_a_plate():
    env = environment()
    body, contributors = build_searazor(SearazorParams(), env)
    assert isinstance(body, SearazorBody) and contributors[0].fused
    x0 = searazor_initial_state(SearazorParams(), env)
    assert body._plate(contributors, env) is None  # not primed yet: the composed path primes the anchors
    prime(body, contributors, x0, {}, env)
    assert body._plate(contributors, env) is not None
    assert body._plate([*contributors, Contributor()], env) is None
    plain, plain_contributors = build_searazor(SearazorParams(fused=False), env)
    prime(plain, plain_contributors, x0, {}, env)
    assert plain._plate(plain_contributors, env) is None and not plain_contributors[0].fused
    # one derivative: the fused kernel against the hub's sum over the contributors
    inputs = {"wheel_left_torque_nm": 0.5, "wheel_right_torque_nm": -0.2, "thruster_angle_rad": 0.3}
    x = x0.copy()
    x[7:13] = (0.02, -0.01, 0.003, 0.05, -0.2, 0.1)
    composed = body.derivative(0.25, x, inputs, env, contributors, {})
    fused = body.fused_derivative(0.25, x, inputs, env)
    assert_close(fused, composed, "derivative")
    assert np.abs(composed[7:13]).max() > 1.0  # a state far from rest: the contact is working


def test_climbing_turning_and_slipping_with_the_thruster_working_agree_step_for_step():
    """3 s: both wheels driven (the right slower), the thruster sweeping, the wave disturbance with noise and
    a varying current; the left wheel slips when the thruster unloads it."""
    runs, xs, reports = side_by_side({}, drive, 3.0)
    assert_agree(xs, reports)
    composed = reports[1]
    assert xs[1, -1, 2] - xs[1, 0, 2] < -0.3  # climbing (NED z up the wall)
    heading = series(composed, "heading_surface_rad")
    assert abs(heading[-1] - heading[0]) > 0.1  # turning
    assert np.ptp(series(composed, "thruster_angle_rad")) > 0.5
    assert series(composed, "wheel_left_slipping").max() == 1.0  # the stick/slip state changes
    assert series(composed, "attached").min() == 1.0
    assert np.abs(series(composed, "disturbance_force_n")).max() > 3.0


def test_braked_wheels_on_the_stick_spring_agree_step_for_step():
    """Both wheels braked (the shear springs in both directions, the friction circle) under the disturbance."""
    runs, xs, reports = side_by_side({"wheel_brake": True, "friction": 0.08}, drive, 2.0)
    assert_agree(xs, reports)
    assert np.abs(series(reports[1], "wheel_left_lateral_force_n")).max() > 1.0


def test_lifting_off_the_hull_and_spinning_free_agree_step_for_step():
    """A weak magnet (8 N a wheel) and the thruster turned off the hull: the wheels lose contact, the
    adhesion falls off with the gap and the driven wheels spin up freely."""
    runs, xs, reports = side_by_side({"adhesion": 8.0, "thrust": 20.0}, lift_off, 1.0)
    assert_agree(xs, reports)
    composed = reports[1]
    assert series(composed, "attached")[-1] == 0.0 and series(composed, "attached")[0] == 1.0
    assert series(composed, "wheel_left_gap_m")[-1] > 0.005
    assert series(composed, "wheel_left_speed_rad_s")[-1] > 1.0


# -- the whole tick (SearazorBody.integrate_tick) against the plant's step loop ----------------------------------


def tick_and_loop(params: dict, control: Callable[[float], dict[str, float]], steps: int, ticks: int):
    """Two fused bodies alike: one integrated a tick at a time by ``integrate_tick``, the other by the plant's
    generic loop (``rk4``, then ``body.state`` and every contributor's ``advance``, step by step); the inputs
    change at each tick. Yields, after every tick, both states and both bodies' contributors."""
    built = []
    for _ in range(2):
        p = SearazorParams(**params)
        env = environment()
        body, contributors = build_searazor(p, env)
        x = searazor_initial_state(p, env)
        prime(body, contributors, x, control(0.0), env)
        built.append((env, body, contributors))
    h = SearazorParams(**params).integration_step
    (env_a, a, parts_a), (env_b, b, parts_b) = built
    xa = xb = searazor_initial_state(SearazorParams(**params), env_a)
    t = 0.0
    for _ in range(ticks):
        inputs = control(t)
        y = a.integrate_tick(t, xa, h, steps, inputs, env_a, parts_a, {})
        assert y is not None
        xa = y
        for _ in range(steps):
            xb = b.rk4(t, xb, h, inputs, env_b, parts_b, {})
            t += h
            s = b.state(t, xb, env_b, {})
            for c in parts_b:
                c.advance(h, s, inputs, env_b)
        yield (env_a, xa, parts_a), (env_b, xb, parts_b)


@pytest.mark.parametrize("steps", [1, 2, 5])
@pytest.mark.parametrize("case", ["drive", "braked", "lift-off"])
def test_searazor_tick_equals_the_step_loop(case: str, steps: int) -> None:
    """SearazorBody.integrate_tick gives the step loop's state, wheel and servo states and reports to 1e-12,
    and the same disturbance draws, while climbing and turning, braked, and lifting off the hull."""
    params, control, t_end = {"drive": ({}, drive, 3.0),
                              "braked": ({"wheel_brake": True, "friction": 0.08}, drive, 1.5),
                              "lift-off": ({"adhesion": 8.0, "thrust": 20.0}, lift_off, 1.0)}[case]
    ticks = int(round(t_end / (steps * SearazorParams(**params).integration_step)))
    seen_slip = seen_detached = False
    for (env_a, xa, parts_a), (env_b, xb, parts_b) in tick_and_loop(params, control, steps, ticks):
        assert_close(xa, xb, "states")
        reports_a, reports_b = [c.internal() for c in parts_a], [c.internal() for c in parts_b]
        assert [sorted(r) for r in reports_a] == [sorted(r) for r in reports_b]
        for ra, rb in zip(reports_a, reports_b):
            assert_close([ra[k] for k in sorted(ra)], [rb[k] for k in sorted(ra)], "reports")
        wa, wb = parts_a[0], parts_b[0]
        assert_close(wa.left.ws, wb.left.ws, "left wheel")
        assert_close(wa.right.ws, wb.right.ws, "right wheel")
        ta, tb = parts_a[1], parts_b[1]
        assert_close((ta.alpha, ta.limited, ta.cmd), (tb.alpha, tb.limited, tb.cmd), "servo")
        assert (env_a._noise_k, env_a._noise) == (env_b._noise_k, env_b._noise)
        seen_slip |= reports_b[0]["wheel_left_slipping"] == 1.0
        seen_detached |= reports_b[0]["attached"] == 0.0
    if case == "drive":
        assert seen_slip
    if case == "lift-off":
        assert seen_detached


def test_the_whole_tick_is_taken_only_where_the_fused_step_is() -> None:
    env = environment()
    plain, parts = build_searazor(SearazorParams(fused=False), env)
    x0 = searazor_initial_state(SearazorParams(), env)
    prime(plain, parts, x0, {}, env)
    assert plain.integrate_tick(0.0, x0, 0.002, 5, {}, env, parts, {}) is None
    body, parts = build_searazor(SearazorParams(), env)
    assert body.integrate_tick(0.0, x0, 0.002, 5, {}, env, parts, {}) is None  # not primed
    prime(body, parts, x0, {}, env)
    assert body.integrate_tick(0.0, x0, 0.002, 5, {}, env, [*parts, Contributor()], {}) is None
    assert body.integrate_tick(0.0, x0, 0.002, 5, {}, env, parts, {}) is not None
