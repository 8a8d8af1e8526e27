"""The sensors' fast paths give exactly what the plain ones gave: the same numbers to the bit, the same refusals.

Three things are held here:

- numpy's claims the block-drawn noise rests on: ``Generator.normal(0.0, s, n)``
  is ``0.0 + s * z`` for the generator's next n standard normals z, and one
  draw of n standard normals is the same as several smaller draws adding up
  to n (so ``NormalStream`` hands out what ``rng.normal`` would have drawn);
- the ``make_*`` sample builders of ``eaauvs._sensor_messages`` against the
  models' constructors: the same instances for plain values, pydantic's own
  conversions and ValidationErrors for anything else;
- every sensor against a reference: the sensor's measurement as it was
  written before the fast paths (one ``rng.normal`` call per noise vector,
  the model's constructor, ``state.euler()``, ``np.linalg.norm``, the array
  arithmetic of the fault offsets), run on the same states, with every fault
  type, and compared float by float (sign of zero included) and JSON by JSON.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from eaauvs._sensor_messages import (BatterySample, DvlSample, EncoderSample, ImuSample, InsSample,
                                    InternalPressureSample, LeakSample, PressureSample, SonarSample,
                                    make_battery_sample, make_dvl_sample, make_encoder_sample, make_imu_sample,
                                    make_ins_sample, make_internal_pressure_sample, make_leak_sample,
                                    make_pressure_sample, make_sonar_sample)
from eaauvs._environment import Environment, PlateHull
from eaauvs.kinematics import euler_to_quat, quat_to_euler, quat_to_euler_floats
from eaauvs._rigid_body import RigidBody, initial_state
from eaauvs._sensor import NORMAL_BLOCK, NormalStream, Sensor, build_sensors
from vehicles.sensors.dvl import Dvl, DvlParams
from vehicles.sensors.encoders import INTERNAL_KEYS, WheelEncoders
from vehicles.sensors.imu import Imu, ImuParams
from vehicles.sensors.power import Battery, InternalPressure, LeakDetector, flooded_volume_l, housing_pressure
from vehicles.sensors.power import open_circuit_voltage
from vehicles.sensors.pressure import PressureSensor, hydrostatic_pressure
from vehicles.sensors.sonar import PARALLEL_EPS, Sonar, SonarParams, ray_range

from conftest import Fault, bits, refusal

BODY = RigidBody(50.0, (0.0, 0.0, 0.02), np.diag((1.0, 5.0, 5.0)), np.diag((5.0, 40.0, 40.0, 0.5, 5.0, 5.0)))
SCALES = (1.0, 0.005, 1e-4, 3.7, 1e-300, 1e300, math.inf, math.nan)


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


# -- the euler angles of the IMU -------------------------------------------------------------------------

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


# -- the sample builders against pydantic ------------------------------------------------------------------

V = (0.1, -0.0, 3.5)
BUILDERS: list[tuple[Any, type, tuple[str, ...], list[tuple], list[tuple]]] = [
    # (builder, model, field names, plain and converted arguments, refused arguments)
    (make_imu_sample, ImuSample, ("t", "attitude", "angular_rate", "specific_force"),
     [(1.0, V, V, (0.0, 0.0, -9.8)), (0.0, V, (1e300, -1e-300, 0.0), V),
      (1, V, V, V), (1.0, [0.1, 0.2, 0.3], V, V), (1.0, (1, 2, 3), V, V), (np.float64(1.5), V, V, V),
      (1.0, V, (np.float64(0.5), 0.0, 0.0), V)],
     [(math.nan, V, V, V), (1.0, (0.0, math.inf, 0.0), V, V), (1.0, V, (0.0, 0.0, -math.inf), V),
      (1.0, V, V, (math.nan, 0.0, 0.0)), (1.0, (0.0, 0.0), V, V), (1.0, None, V, V), (1.0, V, V, "abc")]),
    (make_pressure_sample, PressureSample, ("t", "pressure"),
     [(1.0, 101325.0), (0.0, -0.0), (2, 101325), (1.0, np.float64(1e5))],
     [(1.0, math.nan), (1.0, math.inf), (math.inf, 1.0), (1.0, None), (1.0, "x")]),
    (make_dvl_sample, DvlSample, ("t", "bottom_lock", "velocity", "altitude"),
     [(1.0, False, None, None), (1.0, True, V, 12.5), (1.0, True, V, None), (1.0, False, None, 3.0),
      (1.0, True, [0.1, 0.2, 0.3], 12.5), (1.0, True, V, 12)],
     [(1.0, True, None, 12.5), (1.0, False, V, 12.5), (1.0, True, (math.nan, 0.0, 0.0), 1.0),
      (1.0, True, V, math.inf), (math.nan, False, None, None)]),
    (make_sonar_sample, SonarSample, ("t", "range"),
     [(1.0, None), (1.0, 4.25), (1.0, 0.0), (1.0, -0.0), (1.0, 4), (1.0, np.float64(2.0))],
     [(1.0, -0.1), (1.0, math.nan), (1.0, math.inf), (math.nan, None), (1.0, -math.inf)]),
    (make_encoder_sample, EncoderSample, ("t", "left_ticks", "right_ticks", "left_speed", "right_speed",
                                          "counts_per_rev"),
     [(1.0, 10, -11, 0.5, -0.5, 4096), (1.0, 0, 0, -0.0, 0.0, 1), (1.0, np.int64(3), 0, 0.5, 0.5, 8),
      (1.0, 1, 2, 1, 2, 8)],
     [(1.0, 1, 2, math.nan, 0.0, 8), (1.0, 1, 2, 0.0, math.inf, 8), (1.0, 1, 2, 0.0, 0.0, 0),
      (1.0, 1, 2, 0.0, 0.0, -4), (1.0, 1.5, 2, 0.0, 0.0, 8)]),
    (make_battery_sample, BatterySample, ("t", "voltage", "current", "soc"),
     [(1.0, 16.4, 3.7, 0.5), (1.0, 16.4, -0.0, 0.0), (1.0, 16.4, 3.7, 1.0), (1.0, 16, 3, 1)],
     [(1.0, 16.4, 3.7, 1.0000001), (1.0, 16.4, 3.7, -1e-9), (1.0, 16.4, 3.7, math.nan), (1.0, math.inf, 3.7, 0.5),
      (1.0, 16.4, math.nan, 0.5)]),
    (make_leak_sample, LeakSample, ("t", "detected", "probe_voltage"),
     [(1.0, False, 0.01), (1.0, True, 3.3), (1.0, 1, 3.3), (1.0, False, 0)],
     [(1.0, False, math.nan), (1.0, True, -math.inf), (math.nan, False, 0.0), (1.0, "maybe", 0.0)]),
    (make_internal_pressure_sample, InternalPressureSample, ("t", "pressure"),
     [(1.0, 101325.0), (1.0, 1e5), (1, 101325)],
     [(1.0, math.nan), (math.inf, 1e5)]),
    (make_ins_sample, InsSample, ("t", "position", "velocity", "attitude", "angular_rate", "position_std"),
     [(1.0, V, V, V, V, 0.5), (0.0, (1e300, -1e-300, 0.0), V, V, V, 0.0), (1.0, V, V, V, V, -0.0),
      (1, V, V, V, V, 1), (1.0, [1.0, 2.0, 3.0], V, V, V, 0.5), (np.float64(2.0), V, V, V, V, np.float64(0.1)),
      (1.0, V, V, (1, 2, 3), V, 0.5)],
     [(math.nan, V, V, V, V, 0.5), (1.0, (0.0, math.inf, 0.0), V, V, V, 0.5), (1.0, V, (math.nan,) * 3, V, V, 0.5),
      (1.0, V, V, (0.0, 0.0, -math.inf), V, 0.5), (1.0, V, V, V, (0.0, 0.0), 0.5), (1.0, V, V, V, V, -0.1),
      (1.0, V, V, V, V, math.nan), (1.0, V, V, V, V, math.inf), (1.0, None, V, V, V, 0.5), (1.0, V, V, V, V, None)]),
]


@pytest.mark.parametrize("builder,model,names,good,bad", BUILDERS, ids=[b[1].__name__ for b in BUILDERS])
def test_builders_build_what_the_models_build(builder: Any, model: type, names: tuple, good: list,
                                             bad: list) -> None:
    assert names == tuple(model.model_fields)  # the builder's arguments are the model's fields, in order
    for args in good:
        fast, slow = builder(*args), model(**dict(zip(names, args)))
        assert type(fast) is model
        assert fast == slow and bits(fast.__dict__) == bits(slow.__dict__)
        assert list(fast.__dict__) == list(slow.__dict__)  # the field order, the order of the JSON
        assert fast.model_dump_json() == slow.model_dump_json() and bits(fast.model_dump()) == bits(slow.model_dump())
        assert fast.model_fields_set == set(names) >= slow.model_fields_set
        assert fast.__pydantic_extra__ is slow.__pydantic_extra__ is None
        assert fast.__pydantic_private__ is slow.__pydantic_private__ is None
        assert model.model_validate_json(fast.model_dump_json()) == fast
        with pytest.raises(ValidationError):
            setattr(fast, "t", 2.0)  # frozen, like any message
    for args in bad:
        with pytest.raises(ValidationError) as ours:
            builder(*args)
        with pytest.raises(ValidationError) as pydantics:
            model(**dict(zip(names, args)))
        assert refusal(ours.value) == refusal(pydantics.value), args


# -- the sensors against their reference ---------------------------------------------------------------------
#
# Each reference is the sensor's measure as it was before the fast paths, drawing straight from rng.normal and
# building through the model; RefOffset is the fault offset's array arithmetic of that time.

class RefOffset:
    fields: tuple[str, ...]
    rng: np.random.Generator

    def _offset(self, msg: Any, amount: float | None, noise: float = 0.0) -> Any:
        update: dict[str, Any] = {}
        for name in self.fields:
            v = getattr(msg, name)
            if v is None:
                continue
            if isinstance(v, tuple):
                arr = np.asarray(v, dtype=float)
                arr = arr + (amount or 0.0) + (self.rng.normal(0.0, noise, arr.shape) if noise else 0.0)
                update[name] = tuple(float(a) for a in arr)
            elif isinstance(v, float):
                update[name] = v + (amount or 0.0) + (float(self.rng.normal(0.0, noise)) if noise else 0.0)
        try:
            return type(msg).model_validate({**msg.model_dump(), **update})
        except ValidationError:
            return None


class RefImu(RefOffset, Imu):
    block_normals = False

    def __init__(self, params: ImuParams | None = None) -> None:
        super().__init__(params)
        self.ref_bias: np.ndarray | None = None

    def measure(self, state: Any, env: Any) -> ImuSample:
        p: ImuParams = self.params  # type: ignore[assignment]
        rng = self.rng
        t = state.t
        x = state.x
        v0, v1, v2, w0, w1, w2 = float(x[7]), float(x[8]), float(x[9]), float(x[10]), float(x[11]), float(x[12])
        if self.ref_bias is None:
            self.ref_bias = rng.normal(0.0, p.gyro_bias_initial_rad_s, 3) if p.gyro_bias_initial_rad_s else np.zeros(3)
            a0 = a1 = a2 = 0.0
        else:
            dt = t - self._prev_t  # type: ignore[operator]
            if dt > 0.0:
                walk = p.gyro_bias_walk_rad_s_per_sqrt_s * math.sqrt(dt)
                if walk:
                    self.ref_bias = self.ref_bias + rng.normal(0.0, walk, 3)
                pv = self._prev_v
                a0, a1, a2 = (v0 - pv[0]) / dt, (v1 - pv[1]) / dt, (v2 - pv[2]) / dt  # type: ignore[index]
            else:
                a0 = a1 = a2 = 0.0
        self._prev_t, self._prev_v = t, (v0, v1, v2)
        g, r2 = env.g, state.R[2]
        f0 = a0 + (w1 * v2 - w2 * v1) - g * float(r2[0])
        f1 = a1 + (w2 * v0 - w0 * v2) - g * float(r2[1])
        f2 = a2 + (w0 * v1 - w1 * v0) - g * float(r2[2])
        e0, e1, e2 = state.euler()
        s0, s1, s2 = self._att_std(p)
        n = rng.normal(0.0, 1.0, 3)
        att = (float(e0 + n[0] * s0), float(e1 + n[1] * s1), math.remainder(float(e2 + n[2] * s2), 2.0 * math.pi))
        b = self.ref_bias
        q0, q1, q2 = w0 + float(b[0]), w1 + float(b[1]), w2 + float(b[2])
        if p.gyro_noise_rad_s:
            n = rng.normal(0.0, p.gyro_noise_rad_s, 3)
            q0, q1, q2 = q0 + float(n[0]), q1 + float(n[1]), q2 + float(n[2])
        else:
            q0, q1, q2 = q0 + 0.0, q1 + 0.0, q2 + 0.0
        if p.accel_noise_m_s2:
            n = rng.normal(0.0, p.accel_noise_m_s2, 3)
            f0, f1, f2 = f0 + float(n[0]), f1 + float(n[1]), f2 + float(n[2])
        return ImuSample(t=t, attitude=att, angular_rate=(q0, q1, q2), specific_force=(f0, f1, f2))


class RefPressure(RefOffset, PressureSensor):
    block_normals = False

    def measure(self, state: Any, env: Any) -> PressureSample:
        p = self.params
        depth = state.depth
        if any(p.position_body_m):  # type: ignore[attr-defined]
            depth += float(state.R[2] @ np.asarray(p.position_body_m))  # type: ignore[attr-defined]
        value = p.atmospheric_pa + hydrostatic_pressure(depth, env)  # type: ignore[attr-defined]
        if p.noise_pa:  # type: ignore[attr-defined]
            value += float(self.rng.normal(0.0, p.noise_pa))  # type: ignore[attr-defined]
        if p.resolution_pa:  # type: ignore[attr-defined]
            value = p.resolution_pa * math.floor(value / p.resolution_pa + 0.5)  # type: ignore[attr-defined]
        return PressureSample(t=state.t, pressure=value)


def ref_hydrostatic_pressure(depth: float, env: Any) -> float:
    if depth <= 0.0:
        return 0.0
    n = 8
    h = depth / n
    total = env.density(0.0) + env.density(depth)
    for k in range(1, n):
        total += (4.0 if k % 2 else 2.0) * env.density(k * h)
    return env.g * total * h / 3.0


class RefDvl(RefOffset, Dvl):
    block_normals = False

    def measure(self, state: Any, env: Any) -> DvlSample:
        p: Any = self.params
        altitude = env.altitude(state.depth)
        if altitude is None or not (p.min_altitude_m <= altitude <= p.max_altitude_m):
            return DvlSample(t=state.t, bottom_lock=False)
        v = np.array(state.nu[0:3], dtype=float)
        std = math.hypot(p.velocity_noise_m_s, p.velocity_noise_fraction * float(np.linalg.norm(v)))
        if std:
            v = v + self.rng.normal(0.0, std, 3)
        if p.altitude_noise_fraction:
            altitude = max(0.0, altitude + float(self.rng.normal(0.0, p.altitude_noise_fraction * altitude)))
        return DvlSample(t=state.t, bottom_lock=True, velocity=(float(v[0]), float(v[1]), float(v[2])),
                         altitude=float(altitude))


class RefEncoders(RefOffset, WheelEncoders):
    block_normals = False

    def measure(self, state: Any, env: Any) -> EncoderSample | None:
        p: Any = self.params
        internal = state.internal
        if any(k not in internal for k in INTERNAL_KEYS):
            return None
        n = p.counts_per_rev
        ticks = [math.floor(float(internal[k]) * n / (2.0 * math.pi)) for k in INTERNAL_KEYS[:2]]
        speeds = [float(internal[k]) for k in INTERNAL_KEYS[2:]]
        if p.speed_noise_rad_s:
            speeds = [s + float(self.rng.normal(0.0, p.speed_noise_rad_s)) for s in speeds]
        return EncoderSample(t=state.t, left_ticks=ticks[0], right_ticks=ticks[1], left_speed=speeds[0],
                             right_speed=speeds[1], counts_per_rev=n)


class RefSonar(RefOffset, Sonar):
    def measure(self, state: Any, env: Any) -> SonarSample:
        p: Any = self.params
        r = state.R
        origin = state.position + r @ np.asarray(p.position_body_m, dtype=float)
        dirs = self.rays() @ r.T
        rng_m = None
        if env.hull is None and not env.obstacles:
            if env.bottom_depth is not None:
                alt = env.bottom_depth - float(origin[2])
                down = dirs[:, 2]
                down = down[down > PARALLEL_EPS]
                if alt > 0.0 and down.size:
                    rng_m = float((alt / down).min())
        else:
            for d in dirs:
                s = ray_range(origin, d, env)
                if s is not None and (rng_m is None or s < rng_m):
                    rng_m = s
        lost = p.dropout_probability > 0.0 and self.rng.random() < p.dropout_probability
        if rng_m is None or lost or not (p.min_range_m <= rng_m <= p.max_range_m):
            return SonarSample(t=state.t, range=None)
        if p.range_noise_fraction:
            rng_m = max(0.0, rng_m + float(self.rng.normal(0.0, p.range_noise_fraction * rng_m)))
        return SonarSample(t=state.t, range=float(rng_m))


class RefBattery(RefOffset, Battery):
    block_normals = False

    def measure(self, state: Any, env: Any) -> BatterySample:
        p: Any = self.params
        soc = max(0.0, p.initial_soc - p.average_power_w * max(0.0, state.t) / (3600.0 * p.capacity_wh))
        e = open_circuit_voltage(soc, p.cells_series)
        power = p.average_power_w if soc > 0.0 else 0.0
        disc = e * e - 4.0 * power * p.internal_resistance_ohm
        v = 0.5 * (e + math.sqrt(disc)) if disc > 0.0 else 0.5 * e
        current = power / v
        rng = self.rng
        if p.voltage_noise_v:
            v += float(rng.normal(0.0, p.voltage_noise_v))
        if p.current_noise_a:
            current += float(rng.normal(0.0, p.current_noise_a))
        if p.soc_noise:
            soc = min(1.0, max(0.0, soc + float(rng.normal(0.0, p.soc_noise))))
        return BatterySample(t=state.t, voltage=v, current=current, soc=soc)


class RefLeak(RefOffset, LeakDetector):
    block_normals = False

    def measure(self, state: Any, env: Any) -> LeakSample:
        p: Any = self.params
        t = state.t
        wet = min(1.0, flooded_volume_l(t, p.housing) / p.wet_volume_l)
        v = p.probe_wet_v * wet
        noise2 = p.probe_noise_v ** 2
        for f in self._active.values():
            if f.type == "bias":
                v += f.magnitude
            elif f.type == "drift":
                v += f.magnitude * (t - f.start)
            elif f.type == "spike" and not f.fired:
                v += f.magnitude
            elif f.type == "noise_burst":
                noise2 += f.magnitude ** 2
        if noise2:
            v += float(self.rng.normal(0.0, math.sqrt(noise2)))
        return LeakSample(t=t, detected=v > p.threshold_v, probe_voltage=v)


class RefInternalPressure(RefOffset, InternalPressure):
    block_normals = False

    def measure(self, state: Any, env: Any) -> InternalPressureSample:
        p: Any = self.params
        value = housing_pressure(state.t, p.housing)
        if p.noise_pa:
            value += float(self.rng.normal(0.0, p.noise_pa))
        return InternalPressureSample(t=state.t, pressure=value)


def states(env: Environment, n: int = 300, seed: int = 8) -> list[Any]:
    """A wandering vehicle: depths across the DVL's lock limits, every attitude, repeated times (dt = 0)."""
    rng = np.random.default_rng(seed)
    out, t = [], 0.0
    for k in range(n):
        t = t if k % 37 == 5 else round(t + 0.05, 9)
        depth = 20.0 + 12.0 * math.sin(0.01 * k)  # the DVL has lock, loses it (k 91-223), has it again
        euler = tuple(rng.uniform(-3.0, 3.0, 3)) if k % 5 == 0 else (0.1 * math.sin(0.1 * k), -0.0, 0.3 * k)
        nu = tuple(rng.normal(0.0, 0.5, 6)) if k % 7 else (0.0, -0.0, 0.0, 0.0, 0.0, 0.0)
        internal = {"wheel_left_angle_rad": 0.37 * k, "wheel_right_angle_rad": -0.41 * k,
                    "wheel_left_speed_rad_s": 0.5 + 0.01 * k, "wheel_right_speed_rad_s": -0.5}
        x = initial_state((-3.0 + 0.01 * k, 0.0, depth), euler, nu)
        out.append(BODY.state(t, x, env, internal))
    return out


PAIRS: list[tuple[Any, Any]] = [
    (lambda: Imu(), lambda: RefImu()),
    (lambda: Imu(ImuParams(gyro_bias_initial_rad_s=0.01, gyro_noise_rad_s=0.0)),
     lambda: RefImu(ImuParams(gyro_bias_initial_rad_s=0.01, gyro_noise_rad_s=0.0))),
    (lambda: Imu(ImuParams(gyro_bias_walk_rad_s_per_sqrt_s=0.0, accel_noise_m_s2=0.0, attitude_noise_deg=0.0)),
     lambda: RefImu(ImuParams(gyro_bias_walk_rad_s_per_sqrt_s=0.0, accel_noise_m_s2=0.0, attitude_noise_deg=0.0))),
    (lambda: PressureSensor(), lambda: RefPressure()),
    (lambda: Dvl(), lambda: RefDvl()),
    # the noise in proportion to the speed alone: the speed |v| (np.linalg.norm's) shows in every last bit
    (lambda: Dvl(DvlParams(velocity_noise_m_s=0.0, velocity_noise_fraction=0.01)),
     lambda: RefDvl(DvlParams(velocity_noise_m_s=0.0, velocity_noise_fraction=0.01))),
    (lambda: WheelEncoders(), lambda: RefEncoders()),
    (lambda: Sonar(SonarParams(dropout_probability=0.1)), lambda: RefSonar(SonarParams(dropout_probability=0.1))),
    (lambda: Sonar(SonarParams(direction_body=(1.0, 0.0, 0.3), beam_width_deg=6.0, position_body_m=(0.3, 0, 0))),
     lambda: RefSonar(SonarParams(direction_body=(1.0, 0.0, 0.3), beam_width_deg=6.0, position_body_m=(0.3, 0, 0)))),
    (lambda: Battery(), lambda: RefBattery()),
    (lambda: LeakDetector(), lambda: RefLeak()),
    (lambda: InternalPressure(), lambda: RefInternalPressure()),
]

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


def run_pair(make: Any, make_ref: Any, faults: list[tuple], env: Environment) -> tuple[list, Sensor, Sensor]:
    """The sensor and its reference seeded alike, with the same faults, on the same states, side by side."""
    sensor, ref = make(), make_ref()
    specs = [Fault(sensor.name, *f) for f in faults]
    built = [build_sensors([s], {}, specs, np.random.default_rng(17))[0] for s in (sensor, ref)]
    assert built[1].normals.block == 1  # the reference draws only through rng.normal (or through a stream of 1)
    out = []
    for s in states(env):
        out.append((outcome(built[0], s, env), outcome(built[1], s, env)))
    return out, built[0], built[1]


def outcome(sensor: Sensor, state: Any, env: Environment) -> Any:
    """What ``sensor.sample`` gives, or what its ValidationError says (the leak detector's measurement itself
    refuses a non-finite bias: the message it builds raises, before and after)."""
    try:
        return sensor.sample(state, env)
    except ValidationError as exc:
        return refusal(exc)


@pytest.mark.parametrize("faults", FAULTS, ids=["+".join(f[0] for f in fs) or "none" for fs in FAULTS])
@pytest.mark.parametrize("pair", range(len(PAIRS)))
def test_every_sensor_gives_its_references_samples_to_the_bit(pair: int, faults: list[tuple]) -> None:
    beam = isinstance(PAIRS[pair][0](), Sonar) and PAIRS[pair][0]().params.beam_width_deg > 0.0
    env = Environment(bottom_depth=30.0, hull=PlateHull(math.pi / 2)) if beam else Environment(bottom_depth=30.0)
    out, sensor, ref = run_pair(*PAIRS[pair], faults, env)
    published = 0
    for k, (m, r) in enumerate(out):
        assert (m is None) == (r is None), k
        if isinstance(m, str) or isinstance(r, str):
            assert m == r, k  # refused alike, for the same reason
        elif m is not None:
            published += 1
            assert type(m) is type(r) and bits(m.__dict__) == bits(r.__dict__), k
            assert m.model_dump_json() == r.model_dump_json()
    assert published > 0
    assert sensor.fault_refused == ref.fault_refused
    if faults and faults[0][0] == "bias" and not math.isfinite(faults[0][3]) and sensor.fields:
        assert sensor.fault_refused > 0  # the refusal is exercised, not skipped


def test_the_reference_pair_can_tell_a_difference() -> None:
    """The comparison above is not blind: a sensor one draw out of step with its reference differs."""
    env = Environment(bottom_depth=30.0)

    class OffByOne(Imu):
        def measure(self, state: Any, env: Any) -> ImuSample:
            if self._bias is None:
                self.normals.standard(1)
            return super().measure(state, env)

    out, _, _ = run_pair(OffByOne, RefImu, [], env)
    assert any(bits(m.__dict__) != bits(r.__dict__) for m, r in out)


def test_a_non_finite_state_is_refused_as_the_reference_refuses_it() -> None:
    env = Environment(bottom_depth=30.0)
    for make, make_ref in PAIRS:
        sensor, ref = (build_sensors([s], {}, [], np.random.default_rng(3))[0] for s in (make(), make_ref()))
        good = states(env, n=3)
        x = good[-1].x.copy()
        x[7] = math.nan  # a diverged plant: a NaN surge speed
        bad = BODY.state(good[-1].t + 0.05, x, env, dict(good[-1].internal))
        results = []
        for s in (sensor, ref):
            for st in good:
                s.sample(st, env)
            try:
                msg = s.sample(bad, env)
                results.append(("published", None if msg is None else bits(msg.__dict__)))
            except ValidationError as exc:
                results.append(("refused", refusal(exc)))
        assert results[0] == results[1], sensor.name
        if isinstance(sensor, (Imu, Dvl)):
            assert results[0][0] == "refused"  # the NaN reaches these two, and is refused


# (the leak detector, which has no noisy fields, adds the burst's variance itself: not among these)
@pytest.mark.parametrize("pair", [i for i, (make, _) in enumerate(PAIRS) if make().fields])
def test_a_negative_noise_burst_is_refused_by_numpys_error_as_before(pair: int) -> None:
    """(A mission file cannot ask for one: FaultSpec refuses a negative noise_burst; tests/test_mission_files.)"""
    env = Environment(bottom_depth=30.0)
    make, make_ref = PAIRS[pair]
    for s in (make(), make_ref()):
        s = build_sensors([s], {}, [Fault(s.name, "noise_burst", 0.0, None, -0.5)], np.random.default_rng(1))[0]
        with pytest.raises(ValueError, match="scale < 0"):
            for st in states(env, n=20):  # until a sample has a value to add noise to (a sonar may have none)
                s.sample(st, env)


def test_the_hydrostatic_integral_is_the_loop_it_was() -> None:
    env = Environment(temperature_c=4.0)
    for depth in (-1.0, 0.0, 1e-9, 0.05, 3.0, 17.3, 500.0, 6000.0):
        assert hydrostatic_pressure(depth, env).hex() == ref_hydrostatic_pressure(depth, env).hex()


def test_imu_gyro_bias_is_a_copy() -> None:
    imu = build_sensors([Imu(ImuParams(gyro_bias_initial_rad_s=0.01))], {}, [], np.random.default_rng(1))[0]
    env = Environment()
    assert imu.gyro_bias is None
    imu.sample(states(env, n=1)[0], env)
    b = imu.gyro_bias
    assert b.shape == (3,) and np.all(b != 0.0)
    b[0] = 99.0
    assert imu.gyro_bias[0] != 99.0
