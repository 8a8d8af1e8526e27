"""The sensors' fast paths against what they must give.

The simulated sensors compute their samples element by element in floats and draw their noise in blocks
through a :class:`~eaauvs._sensor.NormalStream`. Held here, for every sensor and every fault type:

- the stream hands out what ``rng.normal`` would draw (numpy's claims it rests on);
- every sample a sensor emits is one its model validates: ``model_validate`` of its own fields gives it
  back to the bit, on a wandering vehicle (every attitude, repeated times, bottom lock lost and regained);
- the same seed gives the same samples to the bit, another seed other ones;
- the noise has the spread the parameters give it, around the noiseless sample, on every noisy element;
- the faults do what ``eaauvs._sensor`` says: a bias, drift or spike adds exactly its amount to every
  faulted element (or to one channel), stuck repeats the last good sample, dropout publishes nothing,
  delay hands out old samples, a noise burst widens the spread, a fault that makes a sample impossible is
  refused and counted;
- where a sensor has a general path besides its fast one, the two agree to the bit: the IMU's Euler angles
  are ``quat_to_euler``'s, the sonar's range is the nearest of ``ray_range`` over its rays; the pressure's
  Simpson integral is the water column's weight.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
import pytest
from pydantic import ValidationError

from eaauvs._environment import Environment, PlateHull
from eaauvs._rigid_body import RigidBody, initial_state
from eaauvs._sensor import NORMAL_BLOCK, NormalStream, Sensor, build_sensors
from eaauvs.kinematics import euler_to_quat, quat_to_euler, quat_to_euler_floats
from vehicles.sensors.dvl import Dvl, DvlParams
from vehicles.sensors.encoders import EncoderParams, WheelEncoders
from vehicles.sensors.imu import Imu, ImuParams
from vehicles.sensors.ins import Ins, InsParams
from vehicles.sensors.power import (Battery, BatteryParams, HousingParams, InternalPressure, InternalPressureParams,
                                    LeakDetector, LeakParams)
from vehicles.sensors.pressure import PressureParams, PressureSensor, hydrostatic_pressure
from vehicles.sensors.sonar import Sonar, SonarParams, ray_range

from conftest import Fault, bits, refusal

BODY = RigidBody(50.0, (0.0, 0.0, 0.02), np.diag((1.0, 5.0, 5.0)), np.diag((5.0, 40.0, 40.0, 0.5, 5.0, 5.0)))
SCALES = (1.0, 0.005, 1e-4, 3.7, 1e-300, 1e300, math.inf, math.nan)
INTERNAL = ("wheel_left_angle_rad", "wheel_right_angle_rad", "wheel_left_speed_rad_s", "wheel_right_speed_rad_s")


# -- numpy's claims ------------------------------------------------------------------------------------

@pytest.mark.parametrize("scale", SCALES)
def test_numpy_normal_is_zero_plus_scale_times_the_standard_normal(scale: float) -> None:
    a, b = np.random.default_rng(42), np.random.default_rng(42)
    for n in (None, 1, 3, 7):
        drawn = a.normal(0.0, scale, n)
        z = b.standard_normal(n)
        assert bits(np.atleast_1d(drawn).tolist()) == bits([0.0 + scale * float(x) for x in np.atleast_1d(z)])
    assert a.random() == b.random()  # and it used as much of the generator


def test_one_block_of_standard_normals_is_the_small_draws_in_a_row() -> None:
    a, b = np.random.default_rng(9), np.random.default_rng(9)
    block = a.standard_normal(NORMAL_BLOCK).tolist()
    small: list[float] = []
    sizes = [1, 3, 3, 3, 2, 5, 1, 12]  # 30 a round: 34 rounds and 4 more, 1024 in all
    while len(small) < NORMAL_BLOCK:
        for n in sizes:
            n = min(n, NORMAL_BLOCK - len(small))
            small += b.standard_normal(n).tolist() if n > 1 else [b.standard_normal()] if n else []
    assert len(small) == NORMAL_BLOCK and bits(block) == bits(small)
    assert a.random() == b.random()  # and the generators are at the same point after them


REQUESTS = [(0.01, 3), (1.0, 3), (2.5, 1), (1e-4, 3), (0.3, 2), (7.0, 1000), (0.02, 3), (1.0, 1), (5.0, 40)]


@pytest.mark.parametrize("block", [1, 4, NORMAL_BLOCK])
def test_a_normal_stream_hands_out_what_rng_normal_draws(block: int) -> None:
    stream, rng = NormalStream(np.random.default_rng(4), block), np.random.default_rng(4)
    for _ in range(3):  # across block boundaries, requests longer than a block included
        for scale, n in REQUESTS:
            assert bits(stream.normals(scale, n)) == bits(rng.normal(0.0, scale, n).tolist())
            assert bits(stream.standard(2)) == bits(rng.standard_normal(2).tolist())


def test_a_stream_of_block_one_draws_nothing_ahead() -> None:
    stream, rng = NormalStream(np.random.default_rng(5), 1), np.random.default_rng(5)
    for scale, n in REQUESTS:
        stream.normals(scale, n)
        rng.normal(0.0, scale, n)
        assert stream.rng.random() == rng.random()  # another kind of draw in between stays in its place


def test_the_zero_of_zero_plus_scale_times_z_has_numpys_sign() -> None:
    class Zeros:
        def standard_normal(self, n: int) -> np.ndarray:
            return np.array([-0.0, 0.0] * n)[:n]

    stream = NormalStream(Zeros(), 2)  # type: ignore[arg-type]
    got = stream.normals(2.0, 2)
    assert bits(got) == bits((np.float64(0.0) + 2.0 * np.array([-0.0, 0.0])).tolist()) == bits([0.0, 0.0])


@pytest.mark.parametrize("scale", [-1.0, -0.0, -math.inf])
def test_a_negative_scale_is_refused_as_numpy_refuses_it_before_any_draw(scale: float) -> None:
    stream, rng = NormalStream(np.random.default_rng(6), NORMAL_BLOCK), np.random.default_rng(6)
    with pytest.raises(ValueError, match="scale < 0") as ours:
        stream.normals(scale, 3)
    with pytest.raises(ValueError, match="scale < 0") as numpys:
        rng.normal(0.0, scale, 3)
    assert str(ours.value) == str(numpys.value)
    assert bits(stream.normals(1.0, 3)) == bits(rng.normal(0.0, 1.0, 3).tolist())
    nan = -math.nan  # a NaN is not refused, even with its sign bit set: it draws and gives NaN
    assert all(math.isnan(x) for x in stream.normals(nan, 2)) and np.isnan(rng.normal(0.0, nan, 2)).all()
    assert bits(stream.normals(1.0, 3)) == bits(rng.normal(0.0, 1.0, 3).tolist())


def test_setting_a_sensors_generator_starts_a_new_stream() -> None:
    imu = Imu()
    first = imu.normals
    imu.rng = np.random.default_rng(1)
    assert imu.normals is not first and imu.normals.rng is imu.rng and imu.normals.block == NORMAL_BLOCK
    assert Sonar().normals.block == 1  # the sonar draws uniforms too


# -- the sensors, their states and their faults -------------------------------------------------------------

def state(t: float, position: tuple = (0.0, 0.0, 20.0), euler: tuple = (0.05, -0.02, 0.3),
          nu: tuple = (0.8, 0.05, -0.02, 0.01, -0.02, 0.03), env: Environment | None = None) -> Any:
    internal = {INTERNAL[0]: 12.3, INTERNAL[1]: -4.5, INTERNAL[2]: 0.5, INTERNAL[3]: -0.5}
    return BODY.state(t, initial_state(position, euler, nu), env or Environment(bottom_depth=30.0), internal)


def wandering(env: Environment, n: int = 300, seed: int = 8) -> list[Any]:
    """A wandering vehicle: depths across the DVL's lock limits, every attitude, repeated times (dt = 0)."""
    rng = np.random.default_rng(seed)
    out, t = [], 0.0
    for k in range(n):
        t = t if k % 37 == 5 else round(t + 0.05, 9)
        depth = 20.0 + 12.0 * math.sin(0.01 * k)  # the DVL has lock, loses it (k 91-223), has it again
        euler = tuple(rng.uniform(-3.0, 3.0, 3)) if k % 5 == 0 else (0.1 * math.sin(0.1 * k), -0.0, 0.3 * k)
        nu = tuple(rng.normal(0.0, 0.5, 6)) if k % 7 else (0.0, -0.0, 0.0, 0.0, 0.0, 0.0)
        internal = {INTERNAL[0]: 0.37 * k, INTERNAL[1]: -0.41 * k, INTERNAL[2]: 0.5 + 0.01 * k, INTERNAL[3]: -0.5}
        out.append(BODY.state(t, initial_state((-3.0 + 0.01 * k, 0.0, depth), euler, nu), env, internal))
    return out


def leaky() -> HousingParams:
    return HousingParams(leak_start_s=5.0, ingress_rate_l_s=0.002)


# every sensor, some with a second set of params (a beam, the noise in proportion to the speed alone)
SENSORS: list[Callable[[], Sensor]] = [
    lambda: Imu(), lambda: Imu(ImuParams(gyro_bias_initial_rad_s=0.01, gyro_noise_rad_s=0.0)),
    lambda: PressureSensor(), lambda: Dvl(),
    lambda: Dvl(DvlParams(velocity_noise_m_s=0.0, velocity_noise_fraction=0.01)),
    lambda: WheelEncoders(), lambda: Sonar(SonarParams(dropout_probability=0.1)),
    lambda: Sonar(SonarParams(direction_body=(1.0, 0.0, 0.3), beam_width_deg=6.0, position_body_m=(0.3, 0, 0))),
    lambda: Battery(), lambda: LeakDetector(LeakParams(housing=leaky())),
    lambda: InternalPressure(InternalPressureParams(housing=leaky())), lambda: Ins(InsParams(enabled=True)),
]
SENSOR_IDS = ["imu", "imu-turn-on-bias", "pressure", "dvl", "dvl-speed-noise", "encoders", "sonar-dropouts",
              "sonar-beam", "battery", "leak", "internal-pressure", "ins"]

FAULTS = [
    [],
    [("stuck", 1.0, 3.0, 0.0)],
    [("dropout", 1.0, 2.0, 0.0)],
    [("bias", 1.0, 4.0, 0.5)],
    [("drift", 2.0, None, 0.1)],
    [("spike", 1.5, None, 3.0)],
    [("noise_burst", 1.0, 5.0, 0.2)],
    [("delay", 1.0, 6.0, 0.3)],
    [("bias", 1.0, 8.0, -1e3), ("noise_burst", 2.0, 6.0, 0.05), ("delay", 3.0, 7.0, 0.2), ("stuck", 5.0, 5.5, 0.0)],
    # refusals: faults that make a sample impossible (a non-finite value; a negative sonar range)
    [("bias", 1.0, 2.0, math.inf)],
    [("bias", 1.0, 2.0, math.nan)],
    [("noise_burst", 1.0, 2.0, math.nan)],
    [("spike", 1.0, None, -1e6)],
]
FAULT_IDS = ["+".join(f[0] for f in fs) or "none" for fs in FAULTS]


def seeded(sensor: Sensor, faults: list[tuple] | tuple = (), seed: int = 17) -> Sensor:
    return build_sensors([sensor], {}, [Fault(sensor.name, *f) for f in faults], np.random.default_rng(seed))[0]


def environment(sensor: Sensor) -> Environment:
    beam = isinstance(sensor, Sonar) and sensor.params.beam_width_deg > 0.0  # type: ignore[attr-defined]
    return Environment(bottom_depth=30.0, hull=PlateHull(math.pi / 2)) if beam else Environment(bottom_depth=30.0)


def outcome(sensor: Sensor, st: Any, env: Environment) -> Any:
    """What ``sensor.sample`` gives, or what its ValidationError says (the leak detector applies its faults to
    the probe voltage itself, so a non-finite bias makes its own sample raise)."""
    try:
        return sensor.sample(st, env)
    except ValidationError as exc:
        return refusal(exc)


def run(make: Callable[[], Sensor], faults: list[tuple], seed: int = 17) -> tuple[list[Any], Sensor]:
    sensor = seeded(make(), faults, seed)
    env = environment(sensor)
    return [outcome(sensor, s, env) for s in wandering(env)], sensor


@pytest.mark.parametrize("faults", FAULTS, ids=FAULT_IDS)
@pytest.mark.parametrize("make", SENSORS, ids=SENSOR_IDS)
def test_every_sample_a_sensor_emits_is_what_its_model_validates(make: Callable[[], Sensor],
                                                                  faults: list[tuple]) -> None:
    out, sensor = run(make, faults)
    published = 0
    for k, m in enumerate(out):
        if m is None or isinstance(m, str):
            continue
        published += 1
        again = type(m).model_validate(dict(m))
        assert again == m and bits(dict(again)) == bits(dict(m)), k
        assert type(m).model_validate_json(m.model_dump_json()) == m, k
    assert published > 0
    # a non-finite offset on a sensor's fields is refused and counted, not skipped; so is a sonar range pushed
    # below zero (a spike may fall on a ping without an echo, and do nothing)
    non_finite = bool(faults) and not math.isfinite(faults[0][3])
    if non_finite and sensor.fields:
        assert sensor.fault_refused > 0
    elif not (faults and faults[0][3] <= -1e3 and isinstance(sensor, Sonar)):
        assert sensor.fault_refused == 0
    if not non_finite:
        assert not any(isinstance(m, str) for m in out)  # only the leak's own faulted probe raises


@pytest.mark.parametrize("faults", [[], FAULTS[8]], ids=["none", "several"])
@pytest.mark.parametrize("make", SENSORS, ids=SENSOR_IDS)
def test_a_seed_gives_the_same_samples_to_the_bit_and_another_seed_others(make: Callable[[], Sensor],
                                                                          faults: list[tuple]) -> None:
    (a, _), (b, _), (c, _) = run(make, faults), run(make, faults), run(make, faults, seed=18)

    def key(m: Any) -> Any:
        return m if m is None or isinstance(m, str) else (type(m).__name__, bits(dict(m)))
    assert [key(m) for m in a] == [key(m) for m in b]
    assert [key(m) for m in a] != [key(m) for m in c]


# -- the noise ------------------------------------------------------------------------------------------------

def elements(msg: Any, fields: tuple[str, ...]) -> list[float]:
    out: list[float] = []
    for name in fields:
        v = getattr(msg, name)
        out += list(v) if isinstance(v, tuple) else [v]
    return out


N_NOISE = 4000
# (noisy sensor, the same without noise, its noisy fields, the 1-sigma of each of their elements)
NOISE: list[tuple[str, Callable[[], Sensor], Callable[[], Sensor], tuple[str, ...], list[float]]] = [
    ("imu", lambda: Imu(ImuParams(gyro_bias_walk_rad_s_per_sqrt_s=0.0)),
     lambda: Imu(ImuParams(gyro_bias_walk_rad_s_per_sqrt_s=0.0, attitude_noise_deg=0.0, heading_noise_deg=0.0,
                           gyro_noise_rad_s=0.0, accel_noise_m_s2=0.0)),
     ("attitude", "angular_rate", "specific_force"),
     [math.radians(0.2)] * 2 + [math.radians(0.5)] + [0.005] * 3 + [0.02] * 3),
    ("pressure", lambda: PressureSensor(PressureParams(resolution_pa=0.0)),
     lambda: PressureSensor(PressureParams(resolution_pa=0.0, noise_pa=0.0)), ("pressure",), [10.0]),
    ("dvl", lambda: Dvl(), lambda: Dvl(DvlParams(velocity_noise_m_s=0.0, velocity_noise_fraction=0.0,
                                                 altitude_noise_fraction=0.0)),
     ("velocity", "altitude"), [math.hypot(0.005, 0.002 * math.sqrt(0.8**2 + 0.05**2 + 0.02**2))] * 3 + [0.005 * 10.0]),
    ("encoders", lambda: WheelEncoders(), lambda: WheelEncoders(EncoderParams(speed_noise_rad_s=0.0)),
     ("left_speed", "right_speed"), [0.01, 0.01]),
    ("sonar", lambda: Sonar(SonarParams(dropout_probability=0.0)),
     lambda: Sonar(SonarParams(dropout_probability=0.0, range_noise_fraction=0.0)), ("range",), [0.005 * 10.0]),
    ("battery", lambda: Battery(BatteryParams(initial_soc=0.5)),
     lambda: Battery(BatteryParams(initial_soc=0.5, voltage_noise_v=0.0, current_noise_a=0.0, soc_noise=0.0)),
     ("voltage", "current", "soc"), [0.01, 0.05, 0.002]),
    ("leak", lambda: LeakDetector(), lambda: LeakDetector(LeakParams(probe_noise_v=0.0)), ("probe_voltage",), [0.01]),
    ("internal-pressure", lambda: InternalPressure(), lambda: InternalPressure(InternalPressureParams(noise_pa=0.0)),
     ("pressure",), [5.0]),
    ("ins", lambda: Ins(InsParams(enabled=True, position_walk_m_per_sqrt_s=0.0)),
     lambda: Ins(InsParams(enabled=True, position_walk_m_per_sqrt_s=0.0, roll_pitch_noise_deg=0.0,
                           heading_noise_deg=0.0, rate_noise_rad_s=0.0, velocity_noise_m_s=0.0, depth_noise_m=0.0)),
     ("position", "velocity", "attitude", "angular_rate"),
     [0.0, 0.0, 0.02] + [0.005] * 3 + [math.radians(0.01)] * 2 + [math.radians(0.03)] + [0.001] * 3),
]


@pytest.mark.parametrize("name,make,quiet,fields,sigmas", NOISE, ids=[n[0] for n in NOISE])
def test_the_noise_has_the_spread_of_the_params_around_the_noiseless_sample(name: str, make: Any, quiet: Any,
                                                                            fields: tuple, sigmas: list) -> None:
    """A vehicle held still (1 s between samples, so the housing and the battery barely change): the errors
    against the same sensor without noise have the params' standard deviations (within 5 %: 4.5 standard
    errors of a std over 4000 samples), a mean within 4.5 standard errors of zero, and no correlation."""
    noisy, clean = seeded(make()), seeded(quiet())
    env = Environment(bottom_depth=30.0)
    errors = []
    for k in range(N_NOISE):
        s = state(float(k), env=env)
        errors.append(np.subtract(elements(noisy.sample(s, env), fields), elements(clean.sample(s, env), fields)))
    err = np.array(errors)
    for i, sigma in enumerate(sigmas):
        if sigma == 0.0:
            assert np.all(err[:, i] == 0.0), i
            continue
        std = float(np.std(err[:, i], ddof=1))
        assert abs(std - sigma) <= 0.05 * sigma, (i, std, sigma)
        assert abs(float(np.mean(err[:, i]))) <= 4.5 * sigma / math.sqrt(N_NOISE), i
    noisy_columns = [i for i, s in enumerate(sigmas) if s > 0.0]
    if len(noisy_columns) > 1:
        corr = np.corrcoef(err[:, noisy_columns].T)
        assert np.max(np.abs(corr - np.eye(len(noisy_columns)))) < 0.07


def test_the_sonar_loses_the_share_of_echoes_its_params_say() -> None:
    sonar = seeded(Sonar(SonarParams(dropout_probability=0.1)))
    env = Environment(bottom_depth=30.0)
    lost = sum(sonar.sample(state(0.1 * k, env=env), env).range is None for k in range(N_NOISE))
    assert abs(lost / N_NOISE - 0.1) <= 4.5 * math.sqrt(0.1 * 0.9 / N_NOISE)


# -- the faults ---------------------------------------------------------------------------------------------

# the elements a numeric fault acts on: the sensor's fields, the probe voltage for the leak detector
FAULTED = [(i, make) for i, make in enumerate(SENSORS) if SENSOR_IDS[i] not in ("imu-turn-on-bias", "sonar-beam")]


def faulted_fields(sensor: Sensor) -> tuple[str, ...]:
    return sensor.fields or ("probe_voltage",)


def twins(make: Callable[[], Sensor], faults: list[tuple], n: int = 120) -> list[tuple[float, Any, Any]]:
    """(t, the faulted sensor's sample, the same sensor's without the fault) on a vehicle cruising at 20 m,
    the two seeded alike."""
    faulty, clean = seeded(make(), faults), seeded(make())
    env = Environment(bottom_depth=30.0)
    out = []
    for k in range(n):
        s = state(round(0.05 * k, 9), position=(0.01 * k, 0.0, 20.0), env=env)
        out.append((s.t, faulty.sample(s, env), clean.sample(s, env)))
    return out


def close(a: list[float | None], b: list[float | None], amount: float) -> bool:
    """Each of ``a`` is the one of ``b`` plus ``amount`` (to the rounding of the sum), or both are None."""
    return len(a) == len(b) and all((x is None and y is None) or (x is not None and y is not None and
                                                                  abs((x - y) - amount) <= 1e-9 * max(1.0, abs(x)))
                                    for x, y in zip(a, b))


@pytest.mark.parametrize("i,make", FAULTED, ids=[SENSOR_IDS[i] for i, _ in FAULTED])
def test_a_bias_a_drift_and_a_spike_add_their_amount_to_every_faulted_element(i: int, make: Any) -> None:
    fields = faulted_fields(make())
    for kind, start, end, magnitude in [("bias", 1.0, 2.0, 0.25), ("drift", 1.0, None, 0.1),
                                        ("spike", 1.5, None, 3.0)]:
        first = None
        for t, f, c in twins(make, [(kind, start, end, magnitude)]):
            if c is None:
                assert f is None
                continue
            active = start <= t and (end is None or t < end)
            if active and first is None:
                first = t
            amount = (magnitude if kind == "bias" else magnitude * (t - start) if kind == "drift"
                      else magnitude if t == first else 0.0) if active else 0.0
            assert close(elements(f, fields), elements(c, fields), amount), (kind, t)
            # the other fields are untouched (the leak detector's verdict follows its faulted probe voltage)
            others = [name for name in type(c).model_fields if name not in (*fields, "t", "detected")]
            assert bits([getattr(f, n) for n in others]) == bits([getattr(c, n) for n in others]), (kind, t)
        assert first is not None


@pytest.mark.parametrize("i,make", FAULTED, ids=[SENSOR_IDS[i] for i, _ in FAULTED])
def test_stuck_dropout_and_delay(i: int, make: Any) -> None:
    out = twins(make, [("stuck", 1.0, 2.0, 0.0)])
    last_good = None
    for t, f, c in out:
        if 1.0 <= t < 2.0 and last_good is not None:
            assert f.t == t and bits({**dict(f), "t": 0.0}) == bits({**dict(last_good), "t": 0.0}), t
        else:
            assert bits(None if f is None else dict(f)) == bits(None if c is None else dict(c)), t
            last_good = f if f is not None else last_good
    for t, f, c in twins(make, [("dropout", 1.0, 2.0, 0.0)]):
        assert (f is None) == (1.0 <= t < 2.0 or c is None), t
    out = twins(make, [("delay", 1.0, None, 0.5)])
    clean = {t: c for t, _, c in out}
    for t, f, c in out:
        if t >= 1.5 and f is not None:
            assert f.t == pytest.approx(t - 0.5, abs=1e-9)  # the sample of 0.5 s ago, with its own time
            assert bits(dict(f)) == bits(dict(clean[f.t])), t
        elif t < 1.0:
            assert bits(None if f is None else dict(f)) == bits(None if c is None else dict(c)), t


@pytest.mark.parametrize("name,make,quiet,fields,sigmas", NOISE, ids=[n[0] for n in NOISE])
def test_a_noise_burst_adds_noise_of_its_std_to_every_faulted_element(name: str, make: Any, quiet: Any,
                                                                     fields: tuple, sigmas: list) -> None:
    """On the sensor without its own noise, held still: the burst's errors against the same sensor without
    the fault have the burst's std (5 %, as above) and no mean, element by element."""
    burst = 0.2
    faulty, clean = seeded(quiet(), [("noise_burst", 0.0, None, burst)]), seeded(quiet())
    fields = faulted_fields(faulty)
    env = Environment(bottom_depth=30.0)
    err = []
    for k in range(N_NOISE):
        s = state(float(k), env=env)
        err.append(np.subtract(elements(faulty.sample(s, env), fields), elements(clean.sample(s, env), fields)))
    for i, column in enumerate(np.array(err).T):
        std = float(np.std(column, ddof=1))
        assert abs(std - burst) <= 0.05 * burst, (i, std)
        assert abs(float(np.mean(column))) <= 4.5 * burst / math.sqrt(N_NOISE), i


def test_a_channel_bias_moves_that_element_alone() -> None:
    one = build_sensors([Imu()], {}, [Fault("imu", "bias", 0.0, None, 0.5, "angular_rate[2]")],
                        np.random.default_rng(17))[0]
    clean = seeded(Imu())
    env = Environment(bottom_depth=30.0)
    for k in range(20):
        s = state(0.05 * k, env=env)
        f, c = one.sample(s, env), clean.sample(s, env)
        assert f.angular_rate[:2] == c.angular_rate[:2] and close([f.angular_rate[2]], [c.angular_rate[2]], 0.5)
        assert f.attitude == c.attitude and f.specific_force == c.specific_force


def test_a_non_finite_state_is_refused_by_the_sample_model_or_gives_a_valid_sample() -> None:
    env = Environment(bottom_depth=30.0)
    for make, name in zip(SENSORS, SENSOR_IDS):
        sensor = seeded(make())
        for st in wandering(env, n=3):
            sensor.sample(st, env)
        good = wandering(env, n=3)[-1]
        x = good.x.copy()
        x[7] = math.nan  # a diverged plant: a NaN surge speed
        bad = BODY.state(good.t + 0.05, x, env, dict(good.internal))
        try:
            msg = sensor.sample(bad, env)
        except ValidationError:
            continue
        assert not isinstance(sensor, (Imu, Dvl, Ins)), name  # the NaN reaches these, and is refused
        if msg is not None:
            assert type(msg).model_validate(dict(msg)) == msg, name


@pytest.mark.parametrize("make", [m for m, n in zip(SENSORS, SENSOR_IDS) if m().fields],
                         ids=[n for m, n in zip(SENSORS, SENSOR_IDS) if m().fields])
def test_a_negative_noise_burst_is_refused_by_numpys_error(make: Callable[[], Sensor]) -> None:
    """(A mission file cannot ask for one: FaultSpec refuses a negative noise_burst; tests/test_mission_files.)"""
    sensor = seeded(make(), [("noise_burst", 0.0, None, -0.5)], seed=1)
    env = environment(sensor)
    with pytest.raises(ValueError, match="scale < 0"):
        for st in wandering(env, n=20):  # until a sample has a value to add noise to (a sonar may have none)
            sensor.sample(st, env)


# -- the fast paths against the general ones -----------------------------------------------------------------

def test_the_imus_euler_angles_are_quat_to_eulers_to_the_bit() -> None:
    rng = np.random.default_rng(2)
    qs = [q / np.linalg.norm(q) for q in rng.normal(size=(20000, 4))]
    qs += [euler_to_quat(*e) for e in rng.uniform(-4.0, 4.0, (5000, 3))]
    special = (0.0, -0.0, math.pi, -math.pi, math.pi / 2, -math.pi / 2, 1e-300)
    qs += [euler_to_quat(a, b, c) for a in special for b in special for c in special]
    qs += [np.array(q, dtype=float) for q in [(1, 0, 0, 0), (-1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1),
                                              (0.5, 0.5, 0.5, 0.5), (math.sqrt(0.5), 0, math.sqrt(0.5), 0),
                                              (math.sqrt(0.5), 0, -math.sqrt(0.5), 0), (1.0, 1e-9, -1e-9, 0.0)]]
    for q in qs:
        assert bits(quat_to_euler_floats(*q.tolist())) == bits(tuple(quat_to_euler(q).tolist())), q


def test_a_noiseless_imu_gives_the_states_euler_angles() -> None:
    imu = seeded(Imu(ImuParams(attitude_noise_deg=0.0, heading_noise_deg=0.0)))
    env = Environment()
    for k, s in enumerate(wandering(env, n=100)):
        phi, theta, psi = s.euler().tolist()
        m = imu.sample(s, env)
        # plus a noise of zero (whose sign, a draw's times 0.0, may turn a 0.0 into a -0.0)
        assert m.attitude == (phi, theta, math.remainder(psi, 2.0 * math.pi)), k


@pytest.mark.parametrize("params", [SonarParams(dropout_probability=0.0, range_noise_fraction=0.0),
                                    SonarParams(dropout_probability=0.0, range_noise_fraction=0.0,
                                                direction_body=(1.0, 0.0, 0.3), beam_width_deg=6.0,
                                                position_body_m=(0.3, 0.0, 0.0), max_range_m=80.0)],
                         ids=["axis", "beam"])
@pytest.mark.parametrize("hull", [None, PlateHull(math.pi / 2)], ids=["bottom", "bottom-and-hull"])
def test_the_sonars_range_is_the_nearest_ray_range_over_its_rays(params: SonarParams, hull: Any) -> None:
    sonar = seeded(Sonar(params))
    env = Environment(bottom_depth=30.0, hull=hull)
    hits = 0
    for k, s in enumerate(wandering(env)):
        origin = s.position + s.R @ np.asarray(params.position_body_m, dtype=float)
        ranges = [r for d in sonar.rays() @ s.R.T if (r := ray_range(origin, d, env)) is not None]
        nearest = min(ranges) if ranges else None
        expected = nearest if nearest is not None and params.min_range_m <= nearest <= params.max_range_m else None
        got = sonar.sample(s, env).range
        assert bits(got) == bits(expected), k
        hits += got is not None
    assert hits > 50


def test_the_bottom_range_of_a_level_vehicle_is_its_altitude() -> None:
    env = Environment(bottom_depth=30.0)
    for depth in (0.5, 10.0, 29.0):
        s = state(0.0, position=(0.0, 0.0, depth), euler=(0.0, 0.0, 1.0), env=env)
        assert ray_range(s.position, np.array((0.0, 0.0, 1.0)), env) == 30.0 - depth == env.altitude(depth)
    assert ray_range(np.array((0.0, 0.0, 31.0)), np.array((0.0, 0.0, 1.0)), env) is None  # below the bottom
    assert ray_range(np.array((0.0, 0.0, 1.0)), np.array((1.0, 0.0, 0.0)), env) is None  # level: no echo


def test_the_hydrostatic_integral_is_the_water_columns_weight() -> None:
    """Simpson's rule on EOS-80's smooth density gives the integral of rho g over the column (quad's) to 1e-9."""
    from scipy.integrate import quad

    env = Environment(temperature_c=4.0)
    assert hydrostatic_pressure(-1.0, env) == hydrostatic_pressure(0.0, env) == 0.0
    for depth in (1e-9, 0.05, 3.0, 17.3, 500.0, 6000.0):
        column, _ = quad(lambda z: env.density(z) * env.g, 0.0, depth, epsabs=0.0, epsrel=1e-13)
        assert hydrostatic_pressure(depth, env) == pytest.approx(column, rel=1e-9, abs=0.0), depth


def test_imu_gyro_bias_is_a_copy() -> None:
    imu = seeded(Imu(ImuParams(gyro_bias_initial_rad_s=0.01)), seed=1)
    env = Environment()
    assert imu.gyro_bias is None  # type: ignore[attr-defined]
    imu.sample(wandering(env, n=1)[0], env)
    b = imu.gyro_bias  # type: ignore[attr-defined]
    assert b.shape == (3,) and np.all(b != 0.0)
    b[0] = 99.0
    assert imu.gyro_bias[0] != 99.0  # type: ignore[attr-defined]
