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
    Params: ClassVar[type[SensorParams]] = ImuParams
    fields: ClassVar[tuple[str, ...]] = ("attitude", "angular_rate", "specific_force")

    def __init__(self, params: ImuParams | None = None, name: str | None = None) -> None:
        super().__init__(params, name)
        self.gyro_bias: np.ndarray | None = None  # rad/s, drawn at the first sample from the seeded generator
        self._prev_t: float | None = None
        self._prev_v: np.ndarray | None = None

    def measure(self, state: Any, env: Any) -> ImuSample:
        p: ImuParams = self.params  # type: ignore[assignment]
        rng = self.rng
        t = state.t
        nu = state.nu
        v, w = nu[0:3], nu[3:6]
        if self.gyro_bias is None:
            self.gyro_bias = rng.normal(0.0, p.gyro_bias_initial_rad_s, 3) if p.gyro_bias_initial_rad_s else np.zeros(3)
            v_dot = np.zeros(3)
        else:
            dt = t - self._prev_t  # type: ignore[operator]
            if dt > 0.0:
                walk = p.gyro_bias_walk_rad_s_per_sqrt_s * math.sqrt(dt)
                if walk:
                    self.gyro_bias = self.gyro_bias + rng.normal(0.0, walk, 3)
                v_dot = (v - self._prev_v) / dt
            else:
                v_dot = np.zeros(3)
        self._prev_t, self._prev_v = t, v.copy()

        wxv = np.array((w[1] * v[2] - w[2] * v[1], w[2] * v[0] - w[0] * v[2], w[0] * v[1] - w[1] * v[0]))
        f = v_dot + wxv - env.g * state.R[2, :]  # R^T (0, 0, g) is g times the third row of R
        att = state.euler()
        att_std = np.radians((p.attitude_noise_deg, p.attitude_noise_deg, p.heading_noise_deg))
        att = att + rng.normal(0.0, 1.0, 3) * att_std
        att[2] = math.remainder(att[2], 2.0 * math.pi)
        rate = w + self.gyro_bias + (rng.normal(0.0, p.gyro_noise_rad_s, 3) if p.gyro_noise_rad_s else 0.0)
        if p.accel_noise_m_s2:
            f = f + rng.normal(0.0, p.accel_noise_m_s2, 3)
        return ImuSample(t=t, attitude=_tuple(att), angular_rate=_tuple(rate), specific_force=_tuple(f))
