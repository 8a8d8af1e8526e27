"""What the speed-ups must not change (timing itself is measured in bench/, never asserted here).

- The torpedo's integration step: a mission may raise it above the 5 ms default only where the
  trajectory stays within 1 cm and 0.1 deg of the 5 ms one over a typical 60 s manoeuvre (a rudder and
  stern-plane step from a settled cruise, the servo transients included).
- The torpedo's whole-tick integration gives the step-by-step loop's state and actuator states to 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from eaauvs.kinematics import quat_to_euler
from eaauvs._rigid_body import initial_state
from vehicles.torpedo import TorpedoParams, build_torpedo, simulate

MANOEUVRE = {"n_rpm": 1500.0, "rudder_rad": math.radians(10.0), "stern_plane_rad": math.radians(-3.0)}
DURATION_S = 60.0
MAX_POSITION_M = 0.01
MAX_ANGLE_DEG = 0.1


@pytest.fixture(scope="module")
def cruise() -> np.ndarray:
    """The state after 30 s at 1500 rpm, fins at zero, 5 m deep: the start of the manoeuvre."""
    _, xs = simulate(TorpedoParams(), {"n_rpm": 1500.0}, 30.0, 0.005, x0=initial_state(position=(0, 0, 5)),
                     settled=True)
    return xs[-1]


def _manoeuvre(x0: np.ndarray, h: float) -> np.ndarray:
    """States once a second over the manoeuvre, the actuators starting from the cruise's (transients included)."""
    _, xs = simulate(TorpedoParams(integration_step=h), MANOEUVRE, DURATION_S, h, x0=x0,
                     every=int(round(1.0 / h)))
    return xs


def _deviation(xs: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    n = min(len(xs), len(ref))
    dp = float(np.max(np.linalg.norm(xs[:n, 0:3] - ref[:n, 0:3], axis=1)))
    da = max(abs(math.degrees(math.remainder(a - b, math.tau)))
             for i in range(n) for a, b in zip(quat_to_euler(xs[i, 3:7]), quat_to_euler(ref[i, 3:7])))
    return dp, da


@pytest.fixture(scope="module")
def reference(cruise: np.ndarray) -> np.ndarray:
    return _manoeuvre(cruise, 0.005)


def test_torpedo_survey_step_changes_nothing_that_matters(cruise: np.ndarray, reference: np.ndarray) -> None:
    """missions/torpedo-survey.yaml integrates at 10 ms: within 1 cm and 0.1 deg of 5 ms over 60 s."""
    dp, da = _deviation(_manoeuvre(cruise, 0.01), reference)
    assert dp < MAX_POSITION_M and da < MAX_ANGLE_DEG, (dp, da)


def test_alpha_equivalent_step_error_is_what_is_reported(cruise: np.ndarray, reference: np.ndarray) -> None:
    """missions/alpha-equivalent.yaml integrates at 50 ms (one step per 20 Hz tick), as a helm-and-autopilot
    comparison with MOOS-IvP's 3-DOF simulator can: 8.2 cm and 0.28 deg off the 5 ms trajectory after a
    10 deg rudder step over 60 s (the 0.2 s fin servo, held over each step, lags by half a step), short of
    the 1 cm / 0.1 deg that torpedo-survey's 10 ms meets, and far inside the survey's 5 m capture radius.
    The bound stated in the mission and in BENCHMARKS.md is checked here."""
    dp, da = _deviation(_manoeuvre(cruise, 0.05), reference)
    assert dp < 0.10 and da < 0.3, (dp, da)


@pytest.mark.parametrize("steps", [1, 2, 4])
def test_torpedo_tick_equals_the_step_loop(steps: int) -> None:
    """TorpedoBody.integrate_tick gives the state and actuator states of rk4 + advance, step by step, to 1e-12
    (relative; absolute where a value crosses zero)."""
    h = 0.005
    a_body, a_parts, env = build_torpedo()
    b_body, b_parts, _ = build_torpedo(env=env)
    x = initial_state(position=(0, 0, 5), nu=(1.2, 0.0, 0.0, 0.0, 0.0, 0.0))
    xa = xb = x
    t = 0.0
    for k in range(20):
        u = {"n_rpm": 1500.0 - 10.0 * k, "rudder_rad": 0.01 * k, "stern_plane_rad": -0.005 * k}
        y = a_body.integrate_tick(t, xa, h, steps, u, env, a_parts, {})
        assert y is not None
        xa = y
        for _ in range(steps):
            xb = b_body.rk4(t, xb, h, u, env, b_parts, {})
            t += h
            s = b_body.state(t, xb, env, {})
            for c in b_parts:
                c.advance(h, s, u, env)
        np.testing.assert_allclose(xa, xb, rtol=1e-12, atol=1e-12)
        ia, ib = [c.internal() for c in a_parts], [c.internal() for c in b_parts]
        assert [sorted(d) for d in ia] == [sorted(d) for d in ib]
        np.testing.assert_allclose([v for d in ia for v in d.values()], [v for d in ib for v in d.values()],
                                   rtol=1e-12, atol=1e-12)
