"""An AHRS-grade MEMS IMU: attitude, angular rate with a drifting bias, specific force.

- Attitude (phi, theta, psi) is the truth plus white noise (the AHRS filter's
  error, roll/pitch better than heading).
- Angular rate is omega + b + w, where the bias b is a random walk,
  b_k = b_{k-1} + sigma_b sqrt(dt) n_k (rad/s, sigma_b in rad/s/sqrt(s)),
  so its spread grows as sqrt(t), and w is white noise.
- Specific force (what an accelerometer at the body origin measures):

      f_b = v_dot_b + omega x v_b - R^T g_NED,    g_NED = (0, 0, g),

  with v_b = nu[0:3] the velocity over ground, v_dot_b a finite difference
  between this sample and the previous one (zero at the first sample), and
  omega x v_b the transport term of differentiating in the rotating body
  frame. At rest and level f_b = (0, 0, -g). Lever arms are neglected.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs.sensor_messages import ImuSample

from .base import Sensor, SensorParams

__all__ = ["Imu", "ImuParams"]


class ImuParams(SensorParams):
    rate_hz: PositiveFloat = Field(100.0, description="Hz")
    attitude_noise_deg: NonNegativeFloat = Field(0.2, description="roll and pitch white noise, deg (1 sigma)")
    heading_noise_deg: NonNegativeFloat = Field(0.5, description="heading white noise, deg (1 sigma)")
    gyro_noise_rad_s: NonNegativeFloat = Field(0.005, description="rate white noise per sample, rad/s")
    gyro_bias_walk_rad_s_per_sqrt_s: NonNegativeFloat = Field(1e-4, description="bias random walk, rad/s/sqrt(s)")
    gyro_bias_initial_rad_s: NonNegativeFloat = Field(0.0, description="turn-on bias spread, rad/s (1 sigma)")
    accel_noise_m_s2: NonNegativeFloat = Field(0.02, description="specific-force white noise, m/s^2")


def _tuple(a: np.ndarray) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


class Imu(Sensor):
    name: ClassVar[str] = "imu"
    reads_internal: ClassVar[bool] = False
    Params: ClassVar[type[SensorParams]] = ImuParams
    fields: ClassVar[tuple[str, ...]] = ("attitude", "angular_rate", "specific_force")

    def __init__(self, params: ImuParams | None = None, name: str | None = None) -> None:
        super().__init__(params, name)
        self.gyro_bias: np.ndarray | None = None  # rad/s, drawn at the first sample from the seeded generator
        self._prev_t: float | None = None
        self._prev_v: tuple[float, float, float] | None = None
        self._att_std_cache: tuple[ImuParams, tuple[float, float, float]] | None = None

    def measure(self, state: Any, env: Any) -> ImuSample:
        # Element by element in floats: the same IEEE operations as the array expressions they replace
        # (f = v_dot + w x v - g R[2, :], att + n * std, ...), so the same samples to the bit, and the same
        # draws from the generator in the same order.
        p: ImuParams = self.params  # type: ignore[assignment]
        rng = self.rng
        t = state.t
        x = state.x
        v0, v1, v2, w0, w1, w2 = float(x[7]), float(x[8]), float(x[9]), float(x[10]), float(x[11]), float(x[12])
        if self.gyro_bias is None:
            self.gyro_bias = rng.normal(0.0, p.gyro_bias_initial_rad_s, 3) if p.gyro_bias_initial_rad_s else np.zeros(3)
            a0 = a1 = a2 = 0.0
        else:
            dt = t - self._prev_t  # type: ignore[operator]
            if dt > 0.0:
                walk = p.gyro_bias_walk_rad_s_per_sqrt_s * math.sqrt(dt)
                if walk:
                    self.gyro_bias = self.gyro_bias + rng.normal(0.0, walk, 3)
                pv = self._prev_v
                a0, a1, a2 = (v0 - pv[0]) / dt, (v1 - pv[1]) / dt, (v2 - pv[2]) / dt  # type: ignore[index]
            else:
                a0 = a1 = a2 = 0.0
        self._prev_t, self._prev_v = t, (v0, v1, v2)

        g, r2 = env.g, state.R[2]
        f0 = a0 + (w1 * v2 - w2 * v1) - g * float(r2[0])  # v_dot + w x v - R^T (0, 0, g)
        f1 = a1 + (w2 * v0 - w0 * v2) - g * float(r2[1])
        f2 = a2 + (w0 * v1 - w1 * v0) - g * float(r2[2])
        e0, e1, e2 = state.euler()
        s0, s1, s2 = self._att_std(p)
        n = rng.normal(0.0, 1.0, 3)
        att = (float(e0 + n[0] * s0), float(e1 + n[1] * s1), math.remainder(float(e2 + n[2] * s2), 2.0 * math.pi))
        b = self.gyro_bias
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

    def _att_std(self, p: ImuParams) -> tuple[float, float, float]:
        """(s_phi, s_theta, s_psi) rad, as np.radians gives them, for these params (kept while they hold)."""
        cached = self._att_std_cache
        if cached is None or cached[0] is not p:
            rp, hd = math.radians(p.attitude_noise_deg), math.radians(p.heading_noise_deg)  # = np.radians
            cached = self._att_std_cache = (p, (rp, rp, hd))
        return cached[1]
