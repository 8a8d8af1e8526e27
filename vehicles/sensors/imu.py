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
from typing import Any, ClassVar, Mapping

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import ImuSample, Sensor, SensorParams, make_imu_sample
from eaauvs.kinematics import quat_to_euler_floats

__all__ = ["Imu", "ImuParams"]


class ImuParams(SensorParams):
    rate_hz: PositiveFloat = Field(100.0, description="Hz")
    attitude_noise_deg: NonNegativeFloat = Field(0.2, description="roll and pitch white noise, deg (1 sigma)")
    heading_noise_deg: NonNegativeFloat = Field(0.5, description="heading white noise, deg (1 sigma)")
    gyro_noise_rad_s: NonNegativeFloat = Field(0.005, description="rate white noise per sample, rad/s")
    gyro_bias_walk_rad_s_per_sqrt_s: NonNegativeFloat = Field(1e-4, description="bias random walk, rad/s/sqrt(s)")
    gyro_bias_initial_rad_s: NonNegativeFloat = Field(0.0, description="turn-on bias spread, rad/s (1 sigma)")
    accel_noise_m_s2: NonNegativeFloat = Field(0.02, description="specific-force white noise, m/s^2")


class Imu(Sensor):
    name: ClassVar[str] = "imu"
    reads_internal: ClassVar[bool] = False
    block_normals: ClassVar[bool] = True
    Params: ClassVar[type[SensorParams]] = ImuParams
    fields: ClassVar[tuple[str, ...]] = ("attitude", "angular_rate", "specific_force")
    field_sizes: ClassVar[Mapping[str, int]] = {"attitude": 3, "angular_rate": 3, "specific_force": 3}
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py); theta, not psi or phi: they are
    #: not unique at 90 deg of pitch
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"imu": {
        "sample": ImuSample, "policy": {"field": "attitude.1", "spike_sigma_floor": 0.01},
        "produces": ["attitude", "heading"], "role": "imu"}}

    def __init__(self, params: ImuParams | None = None, name: str | None = None) -> None:
        super().__init__(params, name)
        self._bias: tuple[float, float, float] | None = None  # rad/s, drawn at the first sample
        self._prev_t: float | None = None
        self._prev_v: tuple[float, float, float] | None = None
        self._att_std_cache: tuple[ImuParams, tuple[float, float, float]] | None = None

    @property
    def gyro_bias(self) -> np.ndarray | None:
        """The gyro bias b (rad/s, a new (3,) array), None before the first sample."""
        return None if self._bias is None else np.array(self._bias)

    def measure(self, state: Any, env: Any) -> ImuSample:
        # Element by element in floats: the same IEEE operations as the array expressions they replace
        # (f = v_dot + w x v - g R[2, :], att + n * std, b + rng.normal(0, walk, 3), ...), so the same samples
        # to the bit. The draws are those of rng.normal(0.0, scale, 3), in the same order (bias, attitude,
        # gyro, accelerometer): all the sample needs are taken from the stream at once and each is
        # 0.0 + scale * z, as numpy computes it (see NormalStream).
        p: ImuParams = self.params  # type: ignore[assignment]
        t = state.t
        qw, qx, qy, qz, v0, v1, v2, w0, w1, w2 = state.x[3:13].tolist()  # quaternion, velocity, rates
        gyro_noise, accel_noise = p.gyro_noise_rad_s, p.accel_noise_m_s2
        bias = self._bias
        walk = 0.0
        if bias is None:
            walk = p.gyro_bias_initial_rad_s  # the turn-on bias: one "step" from zero
            dt = 0.0
        else:
            dt = t - self._prev_t  # type: ignore[operator]
            if dt > 0.0:
                walk = p.gyro_bias_walk_rad_s_per_sqrt_s * math.sqrt(dt)
        k = 0
        z = self.normals.standard(3 * (1 + bool(walk) + bool(gyro_noise) + bool(accel_noise)))  # what it draws
        if bias is None:
            bias = (0.0 + walk * z[0], 0.0 + walk * z[1], 0.0 + walk * z[2]) if walk else (0.0, 0.0, 0.0)
            k = 3 if walk else 0
        elif walk:
            bias = (bias[0] + (0.0 + walk * z[0]), bias[1] + (0.0 + walk * z[1]), bias[2] + (0.0 + walk * z[2]))
            k = 3
        self._bias = bias
        if dt > 0.0:
            pv = self._prev_v
            a0, a1, a2 = (v0 - pv[0]) / dt, (v1 - pv[1]) / dt, (v2 - pv[2]) / dt  # type: ignore[index]
        else:
            a0 = a1 = a2 = 0.0
        self._prev_t, self._prev_v = t, (v0, v1, v2)

        g = env.g
        r20, r21, r22 = state.R[2].tolist()
        f0 = a0 + (w1 * v2 - w2 * v1) - g * r20  # v_dot + w x v - R^T (0, 0, g)
        f1 = a1 + (w2 * v0 - w0 * v2) - g * r21
        f2 = a2 + (w0 * v1 - w1 * v0) - g * r22
        e0, e1, e2 = quat_to_euler_floats(qw, qx, qy, qz)  # state.euler(), to the bit
        s0, s1, s2 = self._att_std(p)
        att = (e0 + (0.0 + z[k]) * s0, e1 + (0.0 + z[k + 1]) * s1,  # n = rng.normal(0.0, 1.0, 3): 0.0 + 1.0 z
               math.remainder(e2 + (0.0 + z[k + 2]) * s2, 2.0 * math.pi))
        k += 3
        q0, q1, q2 = w0 + bias[0], w1 + bias[1], w2 + bias[2]
        if gyro_noise:
            q0, q1, q2 = (q0 + (0.0 + gyro_noise * z[k]), q1 + (0.0 + gyro_noise * z[k + 1]),
                          q2 + (0.0 + gyro_noise * z[k + 2]))
            k += 3
        else:
            q0, q1, q2 = q0 + 0.0, q1 + 0.0, q2 + 0.0
        if accel_noise:
            f0, f1, f2 = (f0 + (0.0 + accel_noise * z[k]), f1 + (0.0 + accel_noise * z[k + 1]),
                          f2 + (0.0 + accel_noise * z[k + 2]))
        return make_imu_sample(t, att, (q0, q1, q2), (f0, f1, f2))

    def _att_std(self, p: ImuParams) -> tuple[float, float, float]:
        """(s_phi, s_theta, s_psi) rad, as np.radians gives them, for these params (kept while they hold)."""
        cached = self._att_std_cache
        if cached is None or cached[0] is not p:
            rp, hd = math.radians(p.attitude_noise_deg), math.radians(p.heading_noise_deg)  # = np.radians
            cached = self._att_std_cache = (p, (rp, rp, hd))
        return cached[1]
