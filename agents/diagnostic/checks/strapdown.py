"""The DVL against the IMU: the change of the DVL's body velocity over each of its intervals against the integral
of the kinematic acceleration the IMU gives, f + R^T g - omega x v (the specific force f is
v_dot + omega x v - R^T g, as vehicles/sensors/imu.py makes it). Gravity makes it sensitive to roll and pitch
errors (g * 0.02 rad is 0.2 m/s^2) and the Coriolis term to gyro biases; per axis (see ``checks/residual.py``)."""

from __future__ import annotations

import math
from collections import deque

from ..geometry import Vec3
from ..inputs import Inputs
from ..params import PhysicsParams
from .residual import MEDIAN_EFFICIENCY, DvlIntervalCheck, dvl_sigma, median, speed_of

__all__ = ["StrapdownCheck"]


class StrapdownCheck(DvlIntervalCheck):
    """The DVL's body velocity change against the IMU's integrated kinematic acceleration (module docstring)."""

    sensors = ("dvl", "imu")
    step_hold = 4.0

    def __init__(self, p: PhysicsParams, inputs: Inputs) -> None:
        super().__init__(p, 3, p.strap_threshold, inputs)
        self.blocks: deque[tuple[float, tuple[float, ...], float]] = deque(maxlen=3)  # (t, medians, sigma)
        self.block: list[tuple[float, ...]] = []
        self.speed = 0.0
        self.previous_z: tuple[float, ...] | None = None
        self.spike: tuple[float, int, float] | None = None  # (t, axis, m/s) of a DVL sample out of line

    def restart(self, since: float | None = None) -> None:
        super().restart(since)
        self.blocks.clear()
        self.block = []

    def covered_until(self) -> float:
        return self.inputs.last_imu()

    def interval(self, ta: float, va: Vec3, tb: float, vb: Vec3) -> bool:
        p, n = self.p, self.p.noise
        got = self.inputs.integral(ta, tb)
        if got is None:
            return False
        a0, a1, a2, w0, w1, w2, dt_sq, phi, theta = got
        span = tb - ta
        # omega x v with v at the interval's middle: the linear part of v's change cancels over the interval
        m0, m1, m2 = 0.5 * (va[0] + vb[0]), 0.5 * (va[1] + vb[1]), 0.5 * (va[2] + vb[2])
        acc = (a0 - (w1 * m2 - w2 * m1), a1 - (w2 * m0 - w0 * m2), a2 - (w0 * m1 - w1 * m0))
        speed = 0.5 * (speed_of(va) + speed_of(vb))
        self.speed = speed
        s_ends = math.hypot(dvl_sigma(n, va), dvl_sigma(n, vb))
        g_att = n.g * n.attitude_rad
        tilt = abs(math.sin(theta)) + abs(math.sin(phi))
        white = (n.accel_m_s2 ** 2 + (speed * n.gyro_rad_s) ** 2)
        sig = tuple(math.sqrt(s_ends ** 2 + dt_sq * (white + g2)) for g2 in
                    (g_att ** 2, g_att ** 2, (g_att * tilt) ** 2))
        rho = tuple(vb[i] - va[i] - acc[i] for i in range(3))
        self._spike_of(ta, rho, sig)
        allowance = (p.strap_allowance + speed * n.gyro_bias_rad_s) * span
        walk = dt_sq * (white + g_att ** 2)
        self._judge(tb, rho, sig, (allowance,) * 3, walk)
        self._block(tb, s_ends, walk / span if span > 0 else 0.0)
        return True

    def _block(self, t: float, s_ends: float, walk_rate: float) -> None:
        p = self.p
        self.block.append(tuple(self.accumulated))
        if len(self.block) < p.strap_block:
            return
        n = len(self.block)
        medians = tuple(median([b[i] for b in self.block]) for i in range(3))
        self.block = []
        sigma = MEDIAN_EFFICIENCY * s_ends / math.sqrt(2.0 * n)  # one DVL sample's noise, over n samples
        if len(self.blocks) >= 2:
            t2, m2, s2 = self.blocks[-2]
            span = t - t2
            sig = math.sqrt(sigma ** 2 + s2 ** 2 + walk_rate * span)
            drift = 0.5 * (p.strap_allowance + self.speed * p.noise.gyro_bias_rad_s) * span  # a healthy residual's
            threshold = max(p.strap_step_floor, p.strap_step_sigma * sig) + drift  # largest drift over the span
            steps = {i for i in range(3) if abs(medians[i] - m2[i]) > threshold}
            if steps:
                self.step_t, self.step_axes = t, steps
        self.blocks.append((t, medians, sigma))

    def noisy(self) -> bool:
        return self.mean_nis() > self.p.nis_gate

    def _spike_of(self, ta: float, rho: tuple[float, ...], sig: tuple[float, ...]) -> None:
        """One DVL sample off by s is in two intervals, +s then -s: two outliers of opposite signs that cancel
        (an IMU sample out of line is in one). Noted, as the spike gate notes a rejected sample."""
        z = tuple(r / s for r, s in zip(rho, sig))
        prev, self.previous_z = self.previous_z, z
        gate = 1.5 * self.p.clip
        if prev is None:
            return
        for i in range(3):
            if abs(z[i]) > gate and abs(prev[i]) > gate and z[i] * prev[i] < 0.0 and \
                    abs(z[i] + prev[i]) < 0.5 * max(abs(z[i]), abs(prev[i])):
                self.spike = (ta, i, -rho[i])
                return

    def steady(self, t: float, window: float = 2.0) -> set[int]:
        """The axes whose residual has stopped moving since the last step (at least 1 s, at most ``window``):
        a step, not a ramp."""
        if self.step_t is None or t - self.step_t < 1.0:
            return set()
        r = self.history.rate(max(self.step_t, t - window))
        if r is None:
            return set()
        rates, sigma, _ = r
        limit = self.p.strap_allowance + self.speed * self.p.noise.gyro_bias_rad_s + 3.0 * sigma
        return {i for i in range(3) if abs(rates[i]) <= max(limit, self.p.strap_step_floor / window)}
