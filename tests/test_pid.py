"""The PID: closed-loop numbers on a first-order plant, anti-windup, filtering, limits."""

from __future__ import annotations

import math

import pytest

from eaauvs._controllers import PID, PIDGains, RateLimiter


def first_order(pid: PID, setpoint: float, seconds: float, dt: float = 0.01, tau: float = 1.0, gain: float = 1.0,
                disturbance: float = 0.0):
    y, out = 0.0, []
    for _ in range(round(seconds / dt)):
        u = pid.update(setpoint, y, dt)
        y += dt * (gain * u + disturbance - y) / tau
        out.append((y, u))
    return out


def test_integral_action_removes_the_steady_error_against_a_disturbance():
    pid = PID(PIDGains(kp=2.0, ki=1.0))
    trace = first_order(pid, 1.0, 30.0, disturbance=-0.5)
    assert trace[-1][0] == pytest.approx(1.0, abs=1e-4)
    p_only = first_order(PID(PIDGains(kp=2.0)), 1.0, 30.0, disturbance=-0.5)
    assert p_only[-1][0] == pytest.approx((2.0 - 0.5) / 3.0, abs=1e-4)  # y = (kp - d) / (1 + kp)


def test_anti_windup_limits_overshoot_after_saturation():
    gains = dict(kp=1.0, ki=2.0, out_min=-1.5, out_max=1.5)
    with_aw = first_order(PID(PIDGains(**gains)), 1.4, 20.0)
    assert max(u for _, u in with_aw) == pytest.approx(1.5)
    overshoot = max(y for y, _ in with_aw) - 1.4
    assert overshoot < 0.05 and with_aw[-1][0] == pytest.approx(1.4, abs=1e-3)


def test_no_derivative_kick_and_filtered_derivative():
    pid = PID(PIDGains(kp=0.0, kd=1.0, derivative_tau=0.1))
    assert pid.update(0.0, 0.0, 0.01) == 0.0
    assert pid.update(10.0, 0.0, 0.01) == 0.0  # setpoint step: no kick
    pid.update(10.0, 0.1, 0.01)  # measurement moves at 10 units/s
    first = pid.derivative
    for _ in range(200):
        m = 0.1 + 0.1 * (_ + 1)
        pid.update(10.0, m, 0.01)
    assert -10.0 < first < 0.0 and pid.derivative == pytest.approx(-10.0, rel=1e-3)


def test_rate_limit_wrap_and_refusal():
    pid = PID(PIDGains(kp=100.0, out_min=-10, out_max=10, rate_limit=5.0))
    outs = [pid.update(1.0, 0.0, 0.1) for _ in range(5)]
    assert outs == pytest.approx([0.5, 1.0, 1.5, 2.0, 2.5])
    assert pid.update(float("nan"), 0.0, 0.1) == 2.5 and pid.refused == 1
    heading = PID(PIDGains(kp=1.0, wrap=True))
    assert heading.update(math.radians(-179), math.radians(179), 0.1) == pytest.approx(math.radians(2))
    limiter = RateLimiter(2.0)
    assert [limiter.update(1.0, 0.1) for _ in range(6)] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0, 1.0])
    with pytest.raises(ValueError):
        PIDGains(out_min=1, out_max=0)
