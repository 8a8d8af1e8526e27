"""Sensor models: noise statistics, physics, fault injection through ``Sensor.sample``, the camera with OpenCV."""

from __future__ import annotations

import base64
import math

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from eaauvs._sensor_messages import (BatterySample, CameraFrame, DvlSample, EncoderSample, ImuSample,
                                    InternalPressureSample, LeakSample, PressureSample, SonarSample)
from eaauvs._environment import Environment, PlateHull
from eaauvs.kinematics import quat_to_rotation
from eaauvs._rigid_body import RigidBody, initial_state
from eaauvs._sensor import build_sensors
from vehicles.sensors.camera import Camera, CameraParams, HullTexture, camera_rotation, make_texture
from vehicles.sensors.dvl import Dvl, DvlParams
from vehicles.sensors.encoders import EncoderParams, WheelEncoders
from vehicles.sensors.imu import Imu, ImuParams
from vehicles.sensors.power import (Battery, BatteryParams, HousingParams, InternalPressure, LeakDetector,
                                    housing_pressure, power_sensors)
from vehicles.sensors.pressure import PressureParams, PressureSensor, depth_from_pressure, hydrostatic_pressure
from vehicles.sensors.sonar import Sonar, SonarParams

from conftest import Fault

N = 2000
BODY = RigidBody(50.0, (0.0, 0.0, 0.02), np.diag((1.0, 5.0, 5.0)), np.diag((5.0, 40.0, 40.0, 0.5, 5.0, 5.0)))
WALL = PlateHull(math.pi / 2)  # the plane x = 0, facing south (normal -x)


def state(t=0.0, position=(0.0, 0.0, 5.0), euler=(0.0, 0.0, 0.0), nu=(0.0,) * 6, env=None, internal=None):
    x = initial_state(position, euler, nu)
    return BODY.state(t, x, env or Environment(), dict(internal or {}))


def samples(sensor, env, n=N, dt=0.1, **kw):
    return [sensor.sample(state(k * dt, env=env, **kw), env) for k in range(n)]


def rel_std_ok(values, sigma, tol=0.10):
    s = float(np.std(values, ddof=1))
    return abs(s - sigma) <= tol * sigma, s


def seeded(sensor, faults=(), seed=7):
    return build_sensors([sensor], {}, list(faults), np.random.default_rng(seed))[0]


# -- messages ------------------------------------------------------------------------------------

@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_messages_refuse_non_finite_values(bad):
    cases = [
        (ImuSample, dict(t=0.0, attitude=(0.0, bad, 0.0), angular_rate=(0.0, 0.0, 0.0), specific_force=(0, 0, -9.8))),
        (PressureSample, dict(t=0.0, pressure=bad)),
        (DvlSample, dict(t=0.0, bottom_lock=True, velocity=(bad, 0.0, 0.0))),
        (SonarSample, dict(t=0.0, range=bad)),
        (EncoderSample, dict(t=0.0, left_ticks=0, right_ticks=0, left_speed=bad, right_speed=0.0, counts_per_rev=8)),
        (BatterySample, dict(t=0.0, voltage=bad, current=1.0, soc=0.5)),
        (LeakSample, dict(t=0.0, detected=False, probe_voltage=bad)),
        (InternalPressureSample, dict(t=bad, pressure=1e5)),
        (CameraFrame, dict(t=0.0, width=2, height=2, encoding="png", data="", fx=bad, fy=1.0, cx=0.0, cy=0.0)),
    ]
    for cls, kw in cases:
        with pytest.raises(ValidationError):
            cls(**kw)
    with pytest.raises(ValidationError, match="bottom lock"):
        DvlSample(t=0.0, bottom_lock=False, velocity=(0.0, 0.0, 0.0))


def test_a_nan_fault_magnitude_cannot_reach_a_message():
    from eaauvs._mission import FaultSpec

    env = Environment()
    try:
        fault = FaultSpec(sensor="pressure", type="bias", start=0.0, magnitude=math.nan)
        msg = seeded(PressureSensor(), [fault]).sample(state(env=env), env)
    except (ValidationError, ValueError):
        return
    assert msg is None or math.isfinite(msg.pressure)


# -- IMU -----------------------------------------------------------------------------------------

def test_imu_noise_statistics():
    p = ImuParams(gyro_bias_walk_rad_s_per_sqrt_s=0.0)
    imu = seeded(Imu(p))
    env = Environment()
    euler = (0.1, -0.05, 0.3)
    out = [imu.sample(state(k * 0.01, euler=euler, env=env), env) for k in range(N)]
    att = np.array([m.attitude for m in out])
    rate = np.array([m.angular_rate for m in out])
    acc = np.array([m.specific_force for m in out])
    for i, sigma in enumerate((p.attitude_noise_deg, p.attitude_noise_deg, p.heading_noise_deg)):
        ok, s = rel_std_ok(att[:, i], math.radians(sigma))
        assert ok, (i, s)
        assert abs(att[:, i].mean() - euler[i]) < 4 * math.radians(sigma) / math.sqrt(N)
    for i in range(3):
        assert rel_std_ok(rate[:, i], p.gyro_noise_rad_s)[0]
        assert rel_std_ok(acc[:, i], p.accel_noise_m_s2)[0]
    # at rest: f = -R^T g_NED
    r = state(euler=euler).R
    assert np.allclose(acc.mean(axis=0), -r.T @ (0.0, 0.0, env.g), atol=4 * p.accel_noise_m_s2 / math.sqrt(N))


def test_imu_specific_force_from_finite_difference():
    quiet = ImuParams(attitude_noise_deg=0, heading_noise_deg=0, gyro_noise_rad_s=0, gyro_bias_walk_rad_s_per_sqrt_s=0,
                      accel_noise_m_s2=0)
    env = Environment()
    imu = seeded(Imu(quiet))
    a = 0.5  # m/s^2 surge acceleration
    out = [imu.sample(state(k * 0.01, nu=(a * k * 0.01, 0, 0, 0, 0, 0), env=env), env) for k in range(5)]
    assert out[0].specific_force == pytest.approx((0.0, 0.0, -env.g))  # no previous sample: v_dot = 0
    for m in out[1:]:
        assert m.specific_force == pytest.approx((a, 0.0, -env.g), abs=1e-9)
    # a steady turn: the transport term omega x v is the centripetal acceleration, towards starboard
    imu = seeded(Imu(quiet))
    u, r = 1.5, 0.2
    out = [imu.sample(state(k * 0.01, nu=(u, 0, 0, 0, 0, r), env=env), env) for k in range(3)]
    assert out[-1].specific_force == pytest.approx((0.0, u * r, -env.g), abs=1e-9)
    # nose up by theta: the accelerometer reads +g sin(theta) forward
    imu = seeded(Imu(quiet))
    theta = 0.3
    f = imu.sample(state(euler=(0, theta, 0), env=env), env).specific_force
    assert f == pytest.approx((env.g * math.sin(theta), 0.0, -env.g * math.cos(theta)), abs=1e-9)


def test_gyro_bias_random_walk_grows_like_sqrt_t():
    sigma_b = 1e-4
    p = ImuParams(gyro_bias_walk_rad_s_per_sqrt_s=sigma_b)
    env = Environment()
    imus = build_sensors([Imu(p, name=f"imu{i}") for i in range(300)], {}, [], np.random.default_rng(3))
    at = {}
    for k in range(101):  # 1 Hz for 100 s: the walk's spread depends on elapsed time only
        s = state(float(k), env=env)
        for imu in imus:
            imu.sample(s, env)
        if k in (25, 100):
            at[k] = np.std([imu.gyro_bias for imu in imus], axis=0, ddof=1).mean()
    assert at[100] / at[25] == pytest.approx(2.0, rel=0.15)  # sqrt(100 / 25)
    assert at[100] == pytest.approx(sigma_b * math.sqrt(100.0), rel=0.1)
    # the rate output carries the bias: averaged over 200 samples the white noise is below it
    imu = imus[0]
    bias = imu.gyro_bias.copy()
    mean_rate = np.mean([imu.sample(state(100.0 + k * 1e-6, env=env), env).angular_rate for k in range(1, 201)], axis=0)
    assert np.allclose(mean_rate, bias, atol=4 * p.gyro_noise_rad_s / math.sqrt(200) + 1e-5)


# -- pressure ------------------------------------------------------------------------------------

def test_pressure_noise_and_depth_back():
    env = Environment()
    p = PressureParams()
    sensor = seeded(PressureSensor(p))
    depth = 50.0
    values = np.array([m.pressure for m in samples(sensor, env, position=(0, 0, depth))])
    expected = p.atmospheric_pa + hydrostatic_pressure(depth, env)
    ok, s = rel_std_ok(values, math.sqrt(p.noise_pa**2 + p.resolution_pa**2 / 12.0))
    assert ok, s
    assert abs(values.mean() - expected) < 4 * p.noise_pa / math.sqrt(N)
    assert np.allclose(np.round(values / p.resolution_pa) * p.resolution_pa, values)  # quantised
    sigma_depth = p.noise_pa / (env.rho * env.g)  # about 1 mm
    depths = np.array([depth_from_pressure(v, env, p.atmospheric_pa) for v in values])
    assert np.max(np.abs(depths - depth)) < 5 * sigma_depth
    assert abs(depths.mean() - depth) < 4 * sigma_depth / math.sqrt(N)
    # the integral of rho(z) g dz: slightly above rho_0 g d, because the water is compressed
    ph = hydrostatic_pressure(1000.0, env)
    assert 1.0 < ph / (env.rho * env.g * 1000.0) < 1.006
    assert hydrostatic_pressure(-1.0, env) == 0.0


# -- DVL -----------------------------------------------------------------------------------------

def test_dvl_noise_over_ground_and_bottom_lock():
    env = Environment(bottom_depth=40.0, current_speed=0.5)
    p = DvlParams()
    dvl = seeded(Dvl(p))
    out = samples(dvl, env, position=(0, 0, 20.0))  # altitude 20 m, at rest over ground in a 0.5 m/s current
    assert all(m.bottom_lock for m in out)
    v = np.array([m.velocity for m in out])
    for i in range(3):
        ok, s = rel_std_ok(v[:, i], p.velocity_noise_m_s)
        assert ok, s
    assert np.allclose(v.mean(axis=0), 0.0, atol=4 * p.velocity_noise_m_s / math.sqrt(N))  # not -nu_c
    assert np.mean([m.altitude for m in out]) == pytest.approx(20.0, rel=1e-3)
    for depth in (40.0 - 85.0, 40.0 - 0.3):  # above the range, and too close
        m = dvl.sample(state(300.0, position=(0, 0, depth), env=env), env)
        assert not m.bottom_lock and m.velocity is None and m.altitude is None
    m = dvl.sample(state(301.0, env=Environment()), Environment())  # no bottom at all
    assert not m.bottom_lock


# -- sonar ---------------------------------------------------------------------------------------

def test_sonar_range_to_a_vertical_plate():
    env = Environment(hull=WALL)
    p = SonarParams(direction_body=(1.0, 0.0, 0.0), dropout_probability=0.0)
    sonar = seeded(Sonar(p))
    d = 3.0
    r = np.array([m.range for m in samples(sonar, env, position=(-d, 0, 5.0))])
    ok, s = rel_std_ok(r, p.range_noise_fraction * d)
    assert ok, s
    assert abs(r.mean() - d) < 4 * p.range_noise_fraction * d / math.sqrt(N)
    # yawed by 30 deg the beam is slanted: d / cos(30 deg)
    r30 = np.mean([m.range for m in samples(sonar, env, n=400, position=(-d, 0, 5.0), euler=(0, 0, math.radians(30)))])
    assert r30 == pytest.approx(d / math.cos(math.radians(30)), rel=2e-3)
    # beyond the maximum range, and looking away: no echo
    assert all(m.range is None for m in samples(sonar, env, n=20, position=(-(p.max_range_m + 1), 0, 5.0)))
    assert all(m.range is None for m in samples(sonar, env, n=20, position=(-d, 0, 5.0), euler=(0, 0, math.pi)))


def test_sonar_altitude_and_random_dropouts():
    env = Environment(bottom_depth=20.0)
    sonar = seeded(Sonar(SonarParams(dropout_probability=0.2)))
    out = samples(sonar, env, position=(0, 0, 5.0))
    ranges = np.array([m.range for m in out if m.range is not None])
    assert 1 - len(ranges) / N == pytest.approx(0.2, abs=0.03)
    assert ranges.mean() == pytest.approx(env.altitude(5.0), rel=1e-3)


# -- encoders ------------------------------------------------------------------------------------

def test_encoders_quantise_and_need_the_wheel_states():
    p = EncoderParams(counts_per_rev=1024)
    enc = seeded(WheelEncoders(p))
    env = Environment()
    assert enc.sample(state(env=env), env) is None  # this vehicle has no wheels
    tick = 2 * math.pi / p.counts_per_rev
    out = []
    for k in range(N):
        angle = 10.25 * tick + k * 0.01 * tick  # creeps forward a hundredth of a tick per sample
        internal = {"wheel_left_angle_rad": angle, "wheel_right_angle_rad": -angle,
                    "wheel_left_speed_rad_s": 0.5, "wheel_right_speed_rad_s": -0.5}
        out.append(enc.sample(state(k * 0.02, env=env, internal=internal), env))
    left = np.array([m.left_ticks for m in out])
    assert all(isinstance(m.left_ticks, int) for m in out)
    assert left[0] == 10 and left[-1] == math.floor(10.25 + (N - 1) * 0.01)
    assert set(np.diff(left)) <= {0, 1}
    assert out[0].right_ticks == -11  # floor, not truncation
    assert rel_std_ok([m.left_speed for m in out], p.speed_noise_rad_s)[0]
    assert np.mean([m.right_speed for m in out]) == pytest.approx(-0.5, abs=4 * p.speed_noise_rad_s / math.sqrt(N))


# -- power ---------------------------------------------------------------------------------------

def test_battery_drains_and_voltage_noise():
    p = BatteryParams()
    bat = seeded(Battery(p))
    env = Environment()
    full = [bat.sample(state(10.0 + k * 1e-3, env=env), env) for k in range(N)]  # 2 s: the drain is negligible
    assert rel_std_ok([m.voltage for m in full], p.voltage_noise_v)[0]
    assert rel_std_ok([m.current for m in full], p.current_noise_a)[0]
    assert np.mean([m.voltage for m in full]) == pytest.approx(4 * 4.2 - 60.0 / 16.8 * p.internal_resistance_ohm,
                                                              abs=0.01)
    later = bat.sample(state(3600.0, env=env), env)
    assert later.soc == pytest.approx(1.0 - p.average_power_w / p.capacity_wh, abs=0.01)
    assert later.voltage < full[0].voltage - 0.5
    assert later.current == pytest.approx(p.average_power_w / later.voltage, abs=0.3)
    empty = bat.sample(state(3600.0 * p.capacity_wh / p.average_power_w + 10, env=env), env)
    assert empty.soc <= 0.01


def test_leak_detector_and_internal_pressure():
    env = Environment()
    battery, leak, internal = build_sensors(power_sensors(HousingParams(leak_start_s=100.0)), {}, [],
                                            np.random.default_rng(1))
    dry = [leak.sample(state(float(k), env=env), env) for k in range(100)]
    assert not any(m.detected for m in dry)
    assert leak.sample(state(101.0, env=env), env).detected
    p_dry = np.array([internal.sample(state(50.0, env=env), env).pressure for _ in range(N)])
    assert rel_std_ok(p_dry, internal.params.noise_pa)[0]
    assert p_dry.mean() == pytest.approx(101325.0, abs=1.0)
    wet = internal.sample(state(200.0, env=env), env).pressure  # 1 l in a 5 l housing: p0 * 5 / 4
    assert wet == pytest.approx(101325.0 * 5.0 / 4.0, abs=30.0)
    assert housing_pressure(200.0, internal.params.housing) == pytest.approx(101325.0 * 1.25)
    # a faulty detector: a bias turns the alarm on, a spike for one sample only
    biased = seeded(LeakDetector(), [Fault("leak", "bias", 1.0, 2.0, 3.0)])
    flags = [biased.sample(state(k * 0.5, env=env), env).detected for k in range(6)]
    assert flags == [False, False, True, True, False, False]
    spiked = seeded(LeakDetector(), [Fault("leak", "spike", 1.0, None, 3.0)])
    flags = [spiked.sample(state(k * 0.5, env=env), env).detected for k in range(6)]
    assert flags == [False, False, True, False, False, False]
    # ... while the internal pressure of the dry housing says nothing leaks
    assert seeded(InternalPressure()).sample(state(1.5, env=env), env).pressure == pytest.approx(101325.0, abs=50)


# -- faults through Sensor.sample ------------------------------------------------------------------

def twin(faults, seed=11):
    """A pressure sensor with the faults and its fault-free twin (same seed: same noise)."""
    return seeded(PressureSensor(), faults, seed), seeded(PressureSensor(), [], seed)


def run_twin(faulty, clean, n=40, dt=0.1, env=None):
    env = env or Environment()
    out = []
    for k in range(n):
        s = state(round(k * dt, 9), position=(0, 0, 10.0), env=env)
        out.append((s.t, faulty.sample(s, env), clean.sample(s, env)))
    for _, m, _ in out:
        if m is not None:
            m.model_dump_json()  # serialises without warnings (filterwarnings = error)
    return out


def test_fault_stuck_repeats_the_last_good_value():
    out = run_twin(*twin([Fault("pressure", "stuck", 1.0, 2.0)]))
    last_good = next(m for t, m, _ in out if t == pytest.approx(0.9))
    during = [(t, m) for t, m, _ in out if 1.0 <= t < 2.0 - 1e-9]
    assert len(during) == 10
    assert all(m.pressure == last_good.pressure and m.t == pytest.approx(t) for t, m in during)
    after = [m for t, m, c in out if t >= 2.0]
    assert all(m == c for (t, m, c) in out if t >= 2.0) and len({m.pressure for m in after}) > 1


def test_fault_dropout_bias_drift_spike():
    out = run_twin(*twin([Fault("pressure", "dropout", 1.0, 1.5)]))
    assert [m is None for t, m, _ in out] == [1.0 <= t < 1.5 - 1e-9 for t, _, _ in out]
    out = run_twin(*twin([Fault("pressure", "bias", 1.0, 2.0, 500.0)]))
    for t, m, c in out:
        assert m.pressure - c.pressure == pytest.approx(500.0 if 1.0 <= t < 2.0 - 1e-9 else 0.0, abs=1e-6)
    out = run_twin(*twin([Fault("pressure", "drift", 1.0, None, 100.0)]))
    for t, m, c in out:
        assert m.pressure - c.pressure == pytest.approx(100.0 * max(0.0, t - 1.0), abs=1e-6)
    out = run_twin(*twin([Fault("pressure", "spike", 1.0, None, 1000.0)]))
    diffs = [round(m.pressure - c.pressure, 6) for _, m, c in out]
    assert diffs.count(1000.0) == 1 and diffs.count(0.0) == len(diffs) - 1 and diffs[10] == 1000.0


def test_fault_noise_burst_and_delay():
    faulty, clean = twin([Fault("pressure", "noise_burst", N * 0.1, None, 50.0)])
    out = run_twin(faulty, clean, n=2 * N)
    before = [m.pressure for t, m, _ in out if t < N * 0.1 - 1e-9]
    during = [m.pressure for t, m, _ in out if t >= N * 0.1 - 1e-9]
    assert len(before) == len(during) == N
    assert rel_std_ok(before, math.hypot(10.0, 2.0 / math.sqrt(12.0)))[0]
    assert rel_std_ok(during, math.hypot(10.0, 50.0))[0]
    out = run_twin(*twin([Fault("pressure", "delay", 1.0, None, 0.5)]))
    for t, m, c in out:
        if t < 1.0 - 1e-9:
            assert m == c
        elif t < 1.5 - 1e-9:
            assert m is None  # the first delayed sample is not out yet
        else:
            assert m.t == pytest.approx(t - 0.5)
            assert m.pressure == next(cc.pressure for tt, _, cc in out if tt == pytest.approx(t - 0.5))


def test_fault_imu_bias_acts_on_every_axis():
    imu, clean = seeded(Imu(), [Fault("imu", "bias", 0.0, None, 0.01)]), seeded(Imu())
    env = Environment()
    m, c = imu.sample(state(env=env), env), clean.sample(state(env=env), env)
    assert np.allclose(np.subtract(m.angular_rate, c.angular_rate), 0.01)
    assert np.allclose(np.subtract(m.attitude, c.attitude), 0.01)
    ImuSample.model_validate_json(m.model_dump_json())


# -- default noise is real: a stuck detector must not trip on a healthy sensor -------------------------

def longest_constant_run(values):
    run = best = 0
    for a, b in zip(values, values[1:]):
        run = run + 1 if np.all(np.abs(np.subtract(a, b)) < 1e-6) else 0
        best = max(best, run)
    return best


def numbers(msg, fields):
    return tuple(np.ravel([getattr(msg, f) for f in fields]).astype(float))


def test_zero_noise_repeats_exactly_and_default_noise_does_not():
    env = Environment(hull=WALL, bottom_depth=30.0)
    quiet = seeded(PressureSensor(PressureParams(noise_pa=0.0, resolution_pa=0.0)))
    values = [quiet.sample(state(k * 0.1, position=(-3, 0, 10), env=env), env).pressure for k in range(150)]
    assert longest_constant_run(values) == 149  # PX4's DataValidator calls > 100 of these stale
    internal = {"wheel_left_angle_rad": 1.0, "wheel_right_angle_rad": 1.0, "wheel_left_speed_rad_s": 0.0,
                "wheel_right_speed_rad_s": 0.0}
    checks = [(Imu(), ("attitude", "angular_rate", "specific_force")), (PressureSensor(), ("pressure",)),
              (Dvl(), ("velocity",)), (Sonar(SonarParams(direction_body=(1, 0, 0))), ("range",)),
              (WheelEncoders(), ("left_speed", "right_speed")), (Battery(), ("voltage",)),
              (LeakDetector(), ("probe_voltage",)), (InternalPressure(), ("pressure",))]
    for sensor, fields in checks:
        s = seeded(sensor)
        out = [s.sample(state(k * 0.1, position=(-3, 0, 10), env=env, internal=internal), env) for k in range(150)]
        vals = [numbers(m, fields) for m in out if m is not None and getattr(m, fields[0]) is not None]
        assert len(vals) > 140 and longest_constant_run(vals) < 3, sensor.name


# -- camera --------------------------------------------------------------------------------------

SEAMS = HullTexture(seam_spacing_m=0.4, butt_spacing_m=0.0, welds=False, fouling_fraction=0.05)


def project(points_ned, centre, r_nc, frame):
    pc = (np.asarray(points_ned) - centre) @ r_nc  # rows: R_nc^T (P - C)
    return np.column_stack((frame.fx * pc[:, 0] / pc[:, 2] + frame.cx, frame.fy * pc[:, 1] / pc[:, 2] + frame.cy))


def detect_lines(img):
    edges = cv2.Canny(cv2.GaussianBlur(img, (5, 5), 1.5), 20, 60)
    lines = cv2.HoughLinesP(edges, 1, np.pi / 360, threshold=80, minLineLength=120, maxLineGap=20)
    return [] if lines is None else [tuple(map(float, seg)) for seg in np.reshape(lines, (-1, 4))]


def cluster(segments, angle_deg, tol_deg=3.0, gap_px=10.0):
    """Group segments near ``angle_deg`` into lines: (angle, rho) of each group."""
    a0 = math.radians(angle_deg)
    picked = []
    for x1, y1, x2, y2 in segments:
        a = math.atan2(y2 - y1, x2 - x1)
        a = (a + math.pi / 2) % math.pi - math.pi / 2  # fold to [-90, 90) deg
        if abs(math.degrees(a - a0)) < tol_deg:
            picked.append((a, -x1 * math.sin(a0) + y1 * math.cos(a0)))
    picked.sort(key=lambda ar: ar[1])
    groups: list[list[tuple[float, float]]] = []
    for a, rho in picked:
        if groups and rho - groups[-1][-1][1] < gap_px:
            groups[-1].append((a, rho))
        else:
            groups.append([(a, rho)])
    return [(math.degrees(np.mean([g[0] for g in grp])), float(np.mean([g[1] for g in grp]))) for grp in groups]


def expected_seams(cam, s, frame, margin_px=20):
    """(angle_deg, rho) in the image of each seam z = k * spacing crossing the image's middle column."""
    centre, r_nc = cam.pose(s)
    out = []
    for k in range(-50, 50):
        z = k * SEAMS.seam_spacing_m
        (x1, y1), (x2, y2) = project([(0.0, -3.0, z), (0.0, 3.0, z)], centre, r_nc, frame)
        a = math.atan2(y2 - y1, x2 - x1)
        y_mid = y1 + (frame.cx - x1) * math.tan(a)
        if margin_px < y_mid < frame.height - margin_px:
            out.append((math.degrees(a), -x1 * math.sin(a) + y1 * math.cos(a)))
    return out


@pytest.mark.parametrize("roll_deg", [0.0, 15.0])
def test_camera_seams_found_by_canny_and_hough(roll_deg):
    env = Environment(hull=WALL)
    cam = seeded(Camera(CameraParams(texture=SEAMS)))
    s = state(position=(-1.5, 0.3, 5.0), euler=(math.radians(roll_deg), 0.0, 0.0), env=env)
    frame = cam.sample(s, env)
    img = frame.decode()
    assert img.shape == (240, 320) and img.dtype == np.uint8
    expected = expected_seams(cam, s, frame)
    assert len(expected) == 4
    angle = expected[0][0]
    assert angle == pytest.approx(-roll_deg, abs=0.5)  # the camera rolls starboard down, the seams turn the other way
    found = cluster(detect_lines(img), angle)
    assert len(found) == len(expected), (found, expected)
    for (a, rho), (a_e, rho_e) in zip(found, expected):
        assert a == pytest.approx(a_e, abs=1.5)
        assert rho == pytest.approx(rho_e, abs=4.0)
    assert not cluster(detect_lines(img), angle + 90.0)  # no butts in this texture


def test_camera_dark_fault_leaves_black_noise():
    env = Environment(hull=WALL)
    cam = seeded(Camera(CameraParams(texture=SEAMS)), [Fault("camera", "dark", 1.0, 2.0)])
    s = dict(position=(-1.5, 0.3, 5.1), env=env)
    lit = cam.sample(state(0.0, **s), env).decode()
    dark = cam.sample(state(1.0, **s), env).decode()
    again = cam.sample(state(2.0, **s), env).decode()
    assert len(detect_lines(lit)) > 0 and len(detect_lines(again)) > 0
    assert detect_lines(dark) == []
    assert dark.mean() < 6.0 and dark.std() > 0.5  # black, but noise: not a frozen frame
    assert lit.mean() > 40.0


def contrast(img):
    h, w = img.shape
    core = cv2.GaussianBlur(img, (7, 7), 2.0)[h // 4:3 * h // 4, w // 4:3 * w // 4].astype(float)
    lo, hi = np.percentile(core, (2, 98))
    return (hi - lo) / (hi + lo)


def test_camera_turbidity_and_distance_lower_contrast():
    env = Environment(hull=WALL)
    tex = HullTexture(seam_spacing_m=0.25, butt_spacing_m=0.5, welds=False, fouling_fraction=0.0)

    def frame(distance, ntu):
        cam = seeded(Camera(CameraParams(texture=tex, turbidity_ntu=ntu, encoding="png")))
        return cam.render(state(position=(-distance, 0.1, 5.1), env=env), env)

    clear, default, turbid = (contrast(frame(1.0, ntu)) for ntu in (0.2, 1.0, 4.0))
    assert clear >= default > turbid and turbid < 0.75 * clear  # the veil of backscattered light
    near, mid, far = (contrast(frame(d, 1.0)) for d in (1.0, 2.0, 3.0))
    assert near > mid > far and far < 0.75 * near


def test_camera_floor_water_and_encoding():
    s = state(position=(0.0, 0.0, 6.5))
    floor = Environment(bottom_depth=8.0)
    down = CameraParams(direction_body=(0.0, 0.0, 1.0), encoding="png")
    a, b = seeded(Camera(down), seed=5), seeded(Camera(down), seed=5)
    img = a.render(s, floor)
    frame = b.sample(s, floor)
    assert np.array_equal(frame.decode(), img)  # png is lossless, same seed same noise
    # in this process the png frame carries its pixels; on the wire it is the PNG, which decodes to them
    assert frame.data == "" and not frame.decode().flags.writeable
    wire = CameraFrame.model_validate_json(frame.model_dump_json())
    assert wire.data == frame.encoded() != "" and np.array_equal(wire.decode(), img)
    assert wire.model_dump(exclude={"data"}) == frame.model_dump(exclude={"data"})
    assert wire.model_dump_json() == frame.model_dump_json()
    r_bc = quat_to_rotation(np.array(frame.mount_quaternion))
    assert np.allclose(r_bc, camera_rotation((0.0, 0.0, 1.0))) and np.allclose(r_bc[:, 2], (0, 0, 1))
    assert img.mean() > 30 and img.std() > 5  # the sea floor, textured
    fixed = down.model_copy(update={"auto_exposure": False})
    water = seeded(Camera(fixed)).render(s, Environment())
    assert water.mean() < 20 and water.std() < 6  # only the lamps' veil in open water
    jpeg = seeded(Camera()).sample(s, floor)
    assert jpeg.encoding == "jpeg" and jpeg.data and len(jpeg.data) < len(frame.encoded())
    with pytest.raises(ValueError, match="lossless"):
        CameraFrame.with_pixels(img, **{**jpeg.model_dump(exclude={"data"}), "encoding": "jpeg"})


def test_weld_is_a_bright_dark_double_line():
    tex = HullTexture(seam_spacing_m=0.0, butt_spacing_m=1.0, welds=True, fouling_fraction=0.0)
    tile = make_texture(tex).levels[0].astype(float)
    du = make_texture(tex).du
    profile = tile.mean(axis=0)
    centre = int(0.5 / du)
    paint, crest, shadow = np.median(profile), profile[centre - 2], profile[centre + 1]
    assert crest > 1.4 * paint and shadow < 0.5 * paint
    assert profile[0] < 0.3 * paint  # the butt at u = 0 is a dark groove


def test_camera_frames_of_the_benchmarked_pose_are_320x240():
    """What a frame costs is ``bench/bench_camera.py``'s; here, the frames of the pose it times."""
    env = Environment(hull=WALL)
    cam = seeded(Camera())
    s = state(position=(-1.5, 0.3, 5.0), euler=(0.05, 0.1, 0.2), env=env)
    img = cam.render(s, env)
    assert img.shape == (240, 320) and img.dtype == np.uint8 and img.std() > 0.0  # the wall, not a blank
    assert cam.measure(s, env).decode().shape == (240, 320)


@pytest.mark.parametrize("data", ["", "not base64!!", base64.b64encode(b"not an image").decode()])
def test_a_frame_that_does_not_decode_says_so_in_one_sentence(data: str) -> None:
    """A remote frame with no image, bad base64 or bytes no codec reads: a ValueError naming the frame."""
    frame = CameraFrame(t=1.0, width=320, height=240, encoding="jpeg", data=data, fx=300.0, fy=300.0, cx=160.0,
                        cy=120.0, seq=7)
    with pytest.raises(ValueError, match="frame 7|base64|Incorrect padding|characters"):
        frame.decode()
