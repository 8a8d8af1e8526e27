"""The diagnostic agent's physics-aware cross checks (agents/diagnostic/checks/) on synthetic flights.

A vehicle flies in the vertical plane at u = 2 m/s, its pitch reversed every 4 s (theta = 0.2 sin(2 pi t / 8)
rad, heave up to 0.4 m/s, the REMUS 100's stern-plane reversals), its body heave w_b = 0.05 sin(...) m/s. The
samples are what the kinematics give, exactly: the IMU's specific force f = v_dot + omega x v - R^T g (Fossen
2021, eq. 2.82), the DVL's body velocity, the depth integrated from z_dot = -sin(theta) u + cos(theta) w (eq.
2.18); each with the sensor models' default noise. The checks must stay quiet on it, and blame the right
sensor for each fault injected into it.
"""

from __future__ import annotations

import math
import random
from typing import Callable

import pytest

from agents.diagnostic.alarm import Alarm
from agents.diagnostic.checks.attitude_gyro import ImuCheck
from agents.diagnostic.checks.strapdown import StrapdownCheck
from agents.diagnostic.checks.stream import StreamMonitor
from agents.diagnostic.checks.vertical import VerticalCheck
from agents.diagnostic.geometry import body_attitude_noise, quat_zyx, rotation_between
from agents.diagnostic.inputs import Inputs
from agents.diagnostic.isolation import PhysicsChecks, isolate_vertical
from agents.diagnostic.params import PhysicsParams, StreamPolicy

G = 9.81
U = 2.0
OMEGA = 2.0 * math.pi / 8.0  # rad/s: a pitch reversal every 4 s
TICK = 0.5  # s, the slow loop


def motion(t: float) -> dict[str, float]:
    theta = 0.2 * math.sin(OMEGA * t)
    q = 0.2 * OMEGA * math.cos(OMEGA * t)
    w = 0.05 * math.sin(OMEGA * t + 1.0)
    w_dot = 0.05 * OMEGA * math.cos(OMEGA * t + 1.0)
    return {"theta": theta, "q": q, "w": w, "w_dot": w_dot, "z_dot": -math.sin(theta) * U + math.cos(theta) * w}


def fly(until: float, faults: dict | None = None, seed: int = 1, physics: PhysicsChecks | None = None,
        depth_error: Callable[[float], float] | None = None,
        ) -> tuple[PhysicsChecks, list[tuple[float, dict[str, str | None]]]]:
    """Feed the checks 50 Hz IMU, 5 Hz DVL and 10 Hz depth samples, tick them at 2 Hz; return the verdicts.

    ``faults``: {"depth_drift": (t0, m/s), "dvl_w_bias": (t0, m/s), "dvl_w_drift": (t0, m/s^2),
    "pitch_bias": (t0, rad), "q_bias": (t0, rad/s)}; ``depth_error(t)``: m added to the depth (a healthy
    residual's slow wander, which the simulated vehicles show and the noise model does not).
    """
    faults = faults or {}
    rng = random.Random(seed)
    physics = physics or PhysicsChecks(PhysicsParams())
    dt = 0.02
    z, t, k = 10.0, 0.0, 0
    verdicts: list[tuple[float, dict[str, str | None]]] = []

    def on(name: str) -> float:
        t0, amount = faults.get(name, (math.inf, 0.0))
        return amount if t >= t0 else 0.0

    while t <= until + 1e-9:
        m = motion(t)
        theta = m["theta"] + on("pitch_bias")
        # attitude with 0.2 deg of noise on roll and pitch, 0.5 deg on heading; gyro 0.005 rad/s; accel 0.02
        att = (rng.gauss(0.0, 0.0035), theta + rng.gauss(0.0, 0.0035), 1.0 + rng.gauss(0.0, 0.0087))
        rate = (rng.gauss(0.0, 0.005), m["q"] + on("q_bias") + rng.gauss(0.0, 0.005), rng.gauss(0.0, 0.005))
        st, ct = math.sin(m["theta"]), math.cos(m["theta"])
        force = (0.0 + m["q"] * m["w"] + G * st + rng.gauss(0.0, 0.02), rng.gauss(0.0, 0.02),
                 m["w_dot"] - m["q"] * U - G * ct + rng.gauss(0.0, 0.02))
        physics.feed_imu(t, att, rate, force)
        if k % 5 == 0:
            drift = (t - faults["depth_drift"][0]) * faults["depth_drift"][1] if on("depth_drift") else 0.0
            depth = z + drift + (depth_error(t) if depth_error is not None else 0.0)
            physics.feed_depth("depth-from-pressure", t, depth + rng.gauss(0.0, 0.001))
        if k % 10 == 0:
            sigma = math.hypot(0.005, 0.002 * U)
            physics.feed_dvl(t, (U + rng.gauss(0.0, sigma), rng.gauss(0.0, sigma),
                                 m["w"] + on("dvl_w_bias") + on("dvl_w_drift") * (t - faults.get("dvl_w_drift", (t,))[0])
                                 + rng.gauss(0.0, sigma)))
        if k % 25 == 0 and t > 0.0:
            physics.tick(t, {}, {})
            verdicts.append((t, {name: (c.verdict.blamed if c.raisable(t) else "pending") if c.verdict is not None
                                 else None for name, c in physics.checks()}))
        # RK2 on the depth: z_dot is smooth
        z += 0.5 * (m["z_dot"] + motion(t + dt)["z_dot"]) * dt
        k += 1
        t = k * dt
    return physics, verdicts


def first(verdicts: list[tuple[float, dict[str, str | None]]], after: float = 0.0,
          raised: bool = True) -> tuple[float, str, str] | None:
    """The first verdict that would raise an alarm (``raised``), or the first at all: (t, check, sensor)."""
    for t, v in verdicts:
        for name, blamed in v.items():
            if blamed is not None and t >= after and (not raised or blamed != "pending"):
                return t, name, blamed
    return None


def raised(verdicts: list[tuple[float, dict[str, str | None]]], after: float) -> set[str]:
    return {b for t, v in verdicts if t >= after for b in v.values() if b not in (None, "pending")}


def test_rotation_between_two_attitudes_is_the_body_rotation():
    q0 = quat_zyx(0.1, -0.2, 1.0)
    assert rotation_between(q0, q0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # a yaw of 0.01 rad at theta = 0 is a rotation of 0.01 rad about body z
    assert rotation_between(quat_zyx(0.0, 0.0, 1.0), quat_zyx(0.0, 0.0, 1.01)) == pytest.approx((0.0, 0.0, 0.01))
    # at theta = 90 deg (a crawler on a wall) a change of psi is a rotation about -body x: no singularity
    d = rotation_between(quat_zyx(0.0, math.pi / 2, 0.3), quat_zyx(0.0, math.pi / 2, 0.31))
    assert d == pytest.approx((-0.01, 0.0, 0.0), abs=1e-9)
    # the heading's 0.5 deg of noise shows on body z at level, on body x on a wall
    assert body_attitude_noise(0.0, 0.0, 0.0035, 0.0087) == pytest.approx((0.0035, 0.0035, 0.0087))
    assert body_attitude_noise(0.0, math.pi / 2, 0.0035, 0.0087)[0] == pytest.approx(math.hypot(0.0035, 0.0087))


def test_pitch_reversals_are_no_fault_and_the_noise_model_holds():
    """A healthy REMUS 100 reversing its stern planes: heave up to 0.4 m/s reversing every 4 s raises nothing in 600 s."""
    physics, verdicts = fly(600.0)
    assert max(abs(motion(t / 10)["z_dot"]) for t in range(80)) == pytest.approx(0.4, abs=0.03)
    assert first(verdicts, raised=False) is None  # not even a suspicion
    for name, check in physics.checks():
        assert check.cusum.fraction() < 0.5, name
        assert 0.3 < check.mean_nis() < 2.0, name  # the residuals are as noisy as the sensors predict
    assert physics.confirmed("pressure", 600.0, 5.0) and physics.confirmed("dvl", 600.0, 5.0)
    assert all(abs(b) < 1e-3 for b in physics.imu.bias)  # no gyro bias is learned where there is none


def test_a_slow_depth_drift_is_the_pressure_sensor_s_before_one_metre():
    """0.005 m/s from 60 s: the CUSUM's excess is 0.005 - 0.0025 m/s, so 0.1 m takes 40 s, give or take the
    DVL's random walk (0.0095 m/s of heave noise a sample at 5 Hz: 0.02 m in 20 s)."""
    _, verdicts = fly(300.0, {"depth_drift": (60.0, 0.005)})
    t, check, blamed = first(verdicts)
    assert (check, blamed) == ("vertical/depth-from-pressure", "pressure")
    assert 10.0 < t - 60.0 < 0.6 * (1.0 / 0.005)  # well before 1 m of error (200 s)


def test_a_depth_drift_that_starts_on_a_healthy_wander_is_still_the_pressure_sensor_s():
    """The torpedo turning in a current (bench/adversarial.py torpedo:turn_in_current:drift_slow:1500:pressure):
    its healthy depth residual wanders by +-0.002 m/s over 10 s, and it ran at +0.003 m/s just before a drift of
    0.0087 m/s began at 42.4 s. The first blocks after the onset then grew like a ramp's: the run was once
    found quadratic (a velocity drift) and stayed so, and the drift was never blamed (1.5 m off at the end).
    A constant rate found for long undoes that, and a look at the growth from a block after the fitted onset
    keeps the wander out of it."""
    p = PhysicsParams()
    inputs = Inputs(p.noise)
    check, strap, imu = VerticalCheck(p, inputs, "d"), StrapdownCheck(p, inputs), ImuCheck(p)
    rng = random.Random(1)
    sigma, t, blamed = 0.001, 0.0, {}
    while t < 160.0:
        t = round(t + 0.2, 3)  # a DVL interval
        rate = -0.0014 if t < 30.0 else (0.0031 if t < 42.4 else 0.0087)
        check._judge(t, (rate * 0.2 + rng.gauss(0.0, sigma),), (sigma,), (p.drift_allowance * 0.2,), sigma ** 2)
        if round(t * 2) == t * 2 and check.tripped(t):  # the slow loop's ticks
            verdict = isolate_vertical(check, strap, imu, t, set())
            blamed.setdefault(verdict.blamed, t)
    assert set(blamed) == {None, "pressure"}, blamed
    assert blamed["pressure"] - 42.4 < 0.5 / 0.0087  # before half a metre of error


def test_a_dvl_heave_bias_is_the_dvl_s_not_the_depth_s():
    _, verdicts = fly(150.0, {"dvl_w_bias": (60.0, 0.15)})
    blamed = raised(verdicts, 60.0)
    assert "dvl" in blamed and "pressure" not in blamed, blamed
    t, _, _ = first(verdicts)
    assert t - 60.0 < 5.0


def test_an_imu_pitch_bias_is_the_imu_s_within_30_s_and_never_the_depth_s():
    _, verdicts = fly(150.0, {"pitch_bias": (60.0, 0.02)})
    blamed = raised(verdicts, 60.0)
    assert blamed == {"imu"}, blamed
    assert first(verdicts)[0] - 60.0 < 30.0


def test_a_gyro_bias_is_caught_by_the_imu_s_own_check_within_30_s():
    """0.02 rad/s on q: the CUSUM's excess over its 0.006 rad/s allowance reaches 0.05 rad in about 4 s."""
    _, verdicts = fly(150.0, {"q_bias": (60.0, 0.02)})
    t, check, blamed = first(verdicts)
    assert (check, blamed) == ("imu", "imu") and t - 60.0 < 30.0


def test_an_imu_check_learns_a_turn_on_gyro_bias_without_raising_it():
    check = ImuCheck(PhysicsParams())
    rng = random.Random(3)
    for k in range(3000):  # 60 s at 50 Hz, a constant 0.01 rad/s bias on r from the start
        t = k * 0.02
        check.feed(t, (rng.gauss(0.0, 0.0035), rng.gauss(0.0, 0.0035), 0.1 * t + rng.gauss(0.0, 0.0087)),
                   (rng.gauss(0.0, 0.005), rng.gauss(0.0, 0.005), 0.1 + 0.01 + rng.gauss(0.0, 0.005)))
    assert check.bias[2] == pytest.approx(0.01, abs=5e-4) and not check.tripped(t)


def test_a_recovered_sensor_waits_for_its_cross_checks():
    """An alarm whose condition has cleared stays raised while its hold says the sensor is not confirmed."""
    confirmed = {"ok": False}
    alarm = Alarm("sensor.stuck", "sensor pressure", 0.0, 5.0, hold=lambda t, window: not confirmed["ok"])
    assert alarm.update(10.0, True)
    assert alarm.update(11.0, False) and alarm.update(16.0, False)  # 5 s without the fault, but on probation
    assert alarm.update(18.0, False)
    confirmed["ok"] = True
    assert not alarm.update(18.5, False)  # released at once: its own window had long run out


def test_a_dvl_heave_drift_grows_the_depth_residual_quadratically_and_is_never_the_depth_s():
    """1e-3 m/s^2 on w from 60 s: the unexplained depth grows as t^2 / 2000, which a drifting depth (a
    constant rate) does not. A drifting pitch would grow it so too: the DVL and the IMU are down-weighted,
    the depth is not blamed."""
    physics, verdicts = fly(200.0, {"dvl_w_drift": (60.0, 1e-3)})
    assert "pressure" not in raised(verdicts, 60.0)
    suspicion = physics.suspicion()
    assert suspicion.get("dvl", 0.0) > 0.5 and suspicion.get("imu", 0.0) > 0.5, suspicion  # trust below 0.5


def test_the_spike_gate_lets_through_what_the_measured_acceleration_explains():
    """A crawler that slides from rest at 2.5 m/s^2: a line fitted to the last five 10 Hz depths misses the
    next one by 2.5 x 0.035 m, 0.0875 m: beyond a gate of 6 x 0.01 m unless the IMU's acceleration is heard."""
    def feed(monitor: StreamMonitor) -> int:
        rng = random.Random(2)
        for k in range(40):
            t = 0.1 * k
            z = 5.0 + (0.5 * 2.5 * (t - 2.0) ** 2 if t > 2.0 else 0.0) + rng.gauss(0.0, 0.001)
            monitor.feed(t, t, z)
        return len(monitor.rejections) + sum(monitor.outcomes)

    policy = StreamPolicy(field="depth", spike_sigma_floor=0.01)
    deaf = StreamMonitor("depth/x", policy, lambda *a, **k: Alarm(*a[:4]), lambda: ())
    assert feed(deaf) > 0
    heard = StreamMonitor("depth/x", policy, lambda *a, **k: Alarm(*a[:4]), lambda: ())
    heard.motion = lambda t: 2.5
    heard.history.extend((0.1 * k, 5.0) for k in range(5))
    assert heard._motion_sigma(0.5) == pytest.approx(2.0 * 2.5 * 0.035 / 6.0)  # twice the miss, at the gate
    heard = StreamMonitor("depth/x", policy, lambda *a, **k: Alarm(*a[:4]), lambda: ())
    heard.motion = lambda t: 2.5 if t > 2.0 else 0.0
    assert feed(heard) == 0


def test_a_depth_that_moves_while_the_imu_is_held_faulty_is_down_weighted_not_a_spike():
    """A Searazor whose IMU is stuck tumbles on its hull (bench/adversarial.py
    searazor:heading_reversals:stuck:1000): its depth jumps 0.35 m in half a second, for real. The stuck IMU
    explains none of it, so the gate rejects the samples; with the witness held faulty that lowers the trust,
    and raises no spike of the healthy pressure sensor."""
    def feed(monitor: StreamMonitor) -> StreamMonitor:
        rng = random.Random(2)
        for k in range(60):
            t = 0.1 * k
            z = 10.0 - (0.35 * min(1.0, (t - 4.0) / 0.5) if t > 4.0 else 0.0) + rng.gauss(0.0, 0.001)
            monitor.feed(t, t, z)
        return monitor

    policy = StreamPolicy(field="depth", spike_sigma_floor=0.01)
    alarms: list[Alarm] = []

    def make(*a, **k):
        alarms.append(Alarm(*a[:4]))
        return alarms[-1]

    trusting = feed(StreamMonitor("depth/x", policy, make, lambda: ()))
    assert trusting.alarms["spike"].active  # a witness that says nothing moved: a spike
    alarms.clear()
    held = StreamMonitor("depth/x", policy, make, lambda: ())
    held.witness_lost = lambda: True
    feed(held)
    assert sum(held.outcomes) > 0 and not held.alarms["spike"].active and held.trust() < 1.0


def test_an_attitude_bias_keeps_the_imu_unconfirmed_until_it_steps_back():
    """A bias is a step of the attitude that stays: after it, the attitude agrees with the gyro again, and the
    IMU was trusted again with its pitch still off (a REMUS with 0.06 rad of roll bias broached). The IMU's
    check holds the offset until the attitude is back at its level before the step, for as long as the gyro's
    bias is known well enough to vouch for it (3e-4 rad/s: 60 s for 0.04 rad)."""
    physics, _ = fly(120.0, {"pitch_bias": (60.0, 0.04)})
    imu = physics.imu
    assert not imu.stepped(120.0, 2.0) and imu.cusum.fraction() < 0.5  # its residual is quiet again ...
    assert imu.inconsistent(120.0) and imu.held.get(1) == pytest.approx(0.04, abs=0.008)  # ... the offset held
    physics, _ = fly(120.0)
    assert not physics.imu.held and not physics.imu.inconsistent(120.0)
