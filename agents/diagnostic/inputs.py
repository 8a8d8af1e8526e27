"""What the diagnostic agent's physics checks take in: the sensors' noise, and the samples of the IMU, the DVL and
the depth in acquisition-time order (see agents/diagnostic/checks/residual.py)."""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from typing import Iterable

from pydantic import Field, PositiveFloat

from eaauvs import Params

from .geometry import Vec3

__all__ = ["NoiseModel", "Inputs", "KEEP_S", "Vec3"]

KEEP_S = 8.0  # s of samples kept: the longest delay the checks wait for, with a margin


class NoiseModel(Params):
    """The sensors' noise, 1 sigma, as their data sheets give it (the defaults: vehicles/sensors' models).

    Each check predicts the variance of its residual from these, so a fast manoeuvre (a larger speed, more
    attitude noise projected into the heave) widens the residual's expected spread instead of raising it.
    """

    depth_m: PositiveFloat = Field(0.0015, description="m; the pressure depth's white noise (10 Pa with a "
                                   "margin for the 2 Pa steps)")
    dvl_m_s: PositiveFloat = Field(0.005, description="m/s per axis; the DVL's noise floor")
    dvl_fraction: float = Field(0.002, ge=0.0, description="per axis, of the speed; the DVL's scale noise")
    attitude_rad: PositiveFloat = Field(0.0035, description="rad; roll and pitch (0.2 deg)")
    heading_rad: PositiveFloat = Field(0.0087, description="rad; heading (0.5 deg)")
    gyro_rad_s: PositiveFloat = Field(0.005, description="rad/s; the gyro's white noise per sample")
    gyro_bias_rad_s: float = Field(0.002, ge=0.0, description="rad/s; the gyro bias the learned estimate may "
                                   "miss (its random walk over the learning time)")
    accel_m_s2: PositiveFloat = Field(0.02, description="m/s^2; the accelerometer's white noise per sample")
    g: PositiveFloat = Field(9.81, description="m/s^2; gravity, as the IMU's specific force has it")


class Inputs:
    """The samples the cross checks share, in acquisition-time order, kept for ``KEEP_S`` s.

    IMU samples are kept as parallel lists with prefix sums of the kinematic acceleration f + R^T g
    (v_dot + omega x v, body), of the gyro less its learned bias, of dt^2 and of the gaps and samples without
    a specific force, so that an integral over any interval costs two look-ups (each sample k holding over
    (t_k-1, t_k], the accelerometer's backward difference).
    """

    def __init__(self, noise: NoiseModel) -> None:
        self.noise = noise
        self.imu_t: list[float] = []
        self.imu_att: list[tuple[float, float]] = []  # (phi, theta)
        self.imu_accel: list[Vec3] = []
        self.cum: list[tuple[float, ...]] = []  # prefix sums: a (3), omega (3), dt^2, bad intervals
        self.imu_max_gap = 0.25
        self.dvl: list[tuple[float, Vec3 | None]] = []  # None: no bottom lock (a gap)
        self.dvl_t: list[float] = []
        self.depth: dict[str, tuple[list[float], list[float]]] = {}

    def add_imu(self, t: float, att: Vec3, rate: Vec3, force: Vec3 | None, bias: Iterable[float]) -> None:
        ts = self.imu_t
        if ts and t <= ts[-1]:
            return
        g = self.noise.g
        phi, theta = att[0], att[1]
        st, ct, sf, cf = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
        bad = force is None
        accel = (0.0, 0.0, 0.0) if force is None else (force[0] - g * st, force[1] + g * ct * sf,
                                                     force[2] + g * ct * cf)
        b0, b1, b2 = bias
        if ts:
            dt = t - ts[-1]
            c = self.cum[-1]
            bad = bad or dt > self.imu_max_gap
            self.cum.append((c[0] + accel[0] * dt, c[1] + accel[1] * dt, c[2] + accel[2] * dt,
                             c[3] + (rate[0] - b0) * dt, c[4] + (rate[1] - b1) * dt, c[5] + (rate[2] - b2) * dt,
                             c[6] + dt * dt, c[7] + (1.0 if bad else 0.0)))
        else:
            self.cum.append((0.0,) * 7 + (1.0,))
        ts.append(t)
        self.imu_att.append((phi, theta))
        self.imu_accel.append((math.nan,) * 3 if force is None else accel)
        if len(ts) > 64 and t - ts[0] > 1.5 * KEEP_S:
            k = bisect_right(ts, t - KEEP_S)
            for values in (ts, self.imu_att, self.imu_accel, self.cum):
                del values[:k]

    def integral(self, ta: float, tb: float) -> tuple[float, ...] | None:
        """The integrals over (ta, tb] of the kinematic acceleration (3) and the gyro (3), sum of dt^2 over the
        samples, and the attitude (phi, theta) at tb; None unless IMU samples without a gap cover it."""
        ts = self.imu_t
        if not ts or ta < ts[0] or ts[-1] < tb:
            return None
        ka, kb = bisect_right(ts, ta), bisect_right(ts, tb)
        ca, cb = self._at(ka, ta), self._at(kb, tb)
        # every sample whose interval overlaps (ta, tb]: from the first after ta to the first at or after tb
        if self.cum[bisect_left(ts, tb)][7] - self.cum[ka - 1][7] > 0.5:
            return None
        return tuple(cb[i] - ca[i] for i in range(7)) + self.imu_att[kb - 1]

    def _at(self, k: int, tau: float) -> tuple[float, ...]:
        """The prefix sums at time tau, inside sample k's interval (t_k-1, t_k] (k the index after it)."""
        ts, cum = self.imu_t, self.cum
        if k >= len(ts) or ts[k - 1] == tau:
            return cum[k - 1]
        c0, c1 = cum[k - 1], cum[k]
        f = (tau - ts[k - 1]) / (ts[k] - ts[k - 1])
        out = tuple(c0[i] + f * (c1[i] - c0[i]) for i in range(6))
        return out + (c0[6] + f * (c1[6] - c0[6]), c0[7] + (c1[7] - c0[7]))

    def add_dvl(self, t: float, v: Vec3 | None) -> None:
        if self.dvl_t and t <= self.dvl_t[-1]:
            return
        self.dvl.append((t, v))
        self.dvl_t.append(t)
        self._trim(self.dvl, self.dvl_t, t)

    def add_depth(self, source: str, t: float, z: float) -> None:
        ts, zs = self.depth.setdefault(source, ([], []))
        if ts and t <= ts[-1]:
            return
        ts.append(t)
        zs.append(z)
        self._trim(zs, ts, t)

    @staticmethod
    def _trim(values: list, times: list[float], t: float) -> None:
        if len(times) > 64 and t - times[0] > 1.5 * KEEP_S:
            k = bisect_right(times, t - KEEP_S)
            del values[:k]
            del times[:k]

    def attitude_at(self, t: float, max_gap: float) -> tuple[float, float] | None:
        """(phi, theta) interpolated at t between the IMU samples around it, if no further apart than max_gap."""
        ts = self.imu_t
        k = bisect_right(ts, t)
        if k == 0:
            return None
        a = self.imu_att[k - 1]
        if ts[k - 1] == t:
            return a
        if k == len(ts) or ts[k] - ts[k - 1] > max_gap:
            return None
        b = self.imu_att[k]
        f = (t - ts[k - 1]) / (ts[k] - ts[k - 1])
        return a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])

    def depth_at(self, source: str, t: float, max_gap: float) -> float | None:
        entry = self.depth.get(source)
        if entry is None:
            return None
        ts, zs = entry
        k = bisect_right(ts, t)
        if k == 0:
            return None
        if ts[k - 1] == t:
            return zs[k - 1]
        if k == len(ts) or ts[k] - ts[k - 1] > max_gap:
            return None
        f = (t - ts[k - 1]) / (ts[k] - ts[k - 1])
        return zs[k - 1] + f * (zs[k] - zs[k - 1])

    def vertical_acceleration(self, t: float, window: float = 0.5) -> float | None:
        """The largest |vertical acceleration| (NED, m/s^2) the IMU measured over [t - window, t]: the row
        (-sin theta, cos theta sin phi, cos theta cos phi) of R times f + R^T g; None without IMU samples there."""
        ts = self.imu_t
        k = bisect_right(ts, t)
        largest = None
        while k > 0 and ts[k - 1] >= t - window:
            k -= 1
            a0, a1, a2 = self.imu_accel[k]
            if a0 != a0:  # no specific force
                continue
            phi, theta = self.imu_att[k]
            ct = math.cos(theta)
            a = abs(-math.sin(theta) * a0 + ct * math.sin(phi) * a1 + ct * math.cos(phi) * a2)
            largest = a if largest is None else max(largest, a)
        return largest

    def surge_acceleration(self, t: float, window: float = 1.0) -> float | None:
        """The largest |u_dot + q w - r v| (body x, m/s^2) the IMU measured over [t - window, t]."""
        ts = self.imu_t
        k = bisect_right(ts, t)
        largest = None
        while k > 0 and ts[k - 1] >= t - window:
            k -= 1
            a = self.imu_accel[k][0]
            if a == a:
                largest = abs(a) if largest is None else max(largest, abs(a))
        return largest

    def last_imu(self) -> float:
        return self.imu_t[-1] if self.imu_t else -math.inf

    def last_depth(self, source: str) -> float:
        entry = self.depth.get(source)
        return entry[0][-1] if entry and entry[0] else -math.inf
