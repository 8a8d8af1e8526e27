"""The Searazor's attitude on the hull: chassis-to-surface angle and heading, from IMU, gyro and hull sonar.

On a plate hull of inclination beta (the environment's ``PlateHull``: 0 a
floor, 90 deg a wall facing south) the outward normal is
n = (-sin beta, 0, -cos beta) in NED. With x_b, the chassis axis, the first
column of the IMU's ZYX rotation R(phi, theta, psi)::

    theta_surface = asin(x_b . n)                      (seed 000's theta, our sign: nose off the hull > 0)
    heading       = atan2(x_b . e_right, x_b . e_up)   (about the normal; 0 up the slope, > 0 turning right)

where e_up is "up" projected on the plate (north on a floor) and
e_right = (-n) x e_up. x_b depends on theta and psi only, so the Euler
singularity of a crawler on a wall (theta = 90 deg) costs no accuracy:
the angle noise passes through with gain at most 1.

On a plate the rate of theta_surface is the gyro's q (the wheel axis is
parallel to the plate), so the angle is a complementary filter,
theta += q dt, corrected towards the IMU's theta_surface with time
constant ``fusion_tau_s``; it gives the controller a smooth angle and rate.

The hull-range sonar (beam along body z from ``sonar_position_m``) sees
the plate at range rho = (h + x_s sin theta - z_s cos theta) / cos theta,
h the axle's height over the plate. Solved for theta, this is a second,
independent measurement: it needs no hull inclination and no IMU.

Confidence, the product of:

    c_agree = exp(-max(0, NISbar - 1) / 2)   NIS = (theta_sonar - theta)^2 / (s_sonar^2 + s_imu^2), averaged
              over ``window_s``; s_sonar from the range noise through d rho / d theta, s_imu from
              ``attitude_sigma_deg``: a wrong hull inclination, a detached chassis or a faulty sensor
              shows as disagreement;
    c_sonar = 0.5 + 0.5 exp(-max(0, age - ping) / ``sonar_max_age_s``): without a recent echo the IMU angle
              stands uncorroborated, worth half;
    c_roll  = exp(-(y_b . n / ``max_roll``)^2 / 2): the wheel axis tilted out of the plate (rolled on one
              wheel) breaks the plate geometry of both measurements.

Value: {theta_surface, theta_surface_rate (rad/s), theta_surface_imu,
theta_surface_sonar (when an echo is recent), heading, heading_rate (rad/s),
nis}. Kind ``hull_attitude``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import ImuSample, PerceptionAgent, PerceptionParams, SonarSample, acquisition_context


__all__ = ["HullAttitude", "HullAttitudeParams", "plate_frame", "surface_angles", "theta_from_range"]

NIS_CLIP = 100.0  # a single echo enters the average at most this large


class HullAttitudeParams(PerceptionParams):
    hull_inclination_deg: float = Field(90.0, ge=0.0, le=180.0, description="deg; the plate's inclination as "
                                        "in the mission's environment.hull (0 a floor, 90 a wall facing south)")
    fusion_tau_s: PositiveFloat = Field(0.2, description="s; the complementary filter's time constant (gyro "
                                        "below, IMU angle above 1/(2 pi tau))")
    attitude_sigma_deg: PositiveFloat = Field(0.2, description="deg (1 sigma) of the IMU's pitch and heading")
    sonar: str = Field("sonar", pattern=r"^[A-Za-z0-9_-]+$", description="the hull-range sonar (sensor/<name>)")
    sonar_position_m: tuple[float, float, float] = Field(
        (0.2, 0.0, -0.1), description="m, the sonar in the body frame (the Searazor's); its beam is body +z")
    axle_height_m: PositiveFloat = Field(0.0475, description="m, wheel axis over the plate: the wheel radius "
                                         "less the tyre's static deflection (0.048 - 0.0005)")
    sonar_noise_fraction: NonNegativeFloat = Field(0.005, description="range noise (1 sigma) per m of range")
    sonar_max_age_s: PositiveFloat = Field(0.5, description="s; past one ping interval, corroboration decays "
                                           "with this time constant")
    max_roll: PositiveFloat = Field(0.05, description="y_b . n (sine of the roll off the plate) at which c_roll "
                                    "is exp(-1/2)")
    window_s: PositiveFloat = Field(1.0, description="s; averaging time of the NIS")


def plate_frame(inclination: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n_out, e_up, e_right) of a plate of this inclination (rad), NED."""
    n = np.array((-math.sin(inclination), 0.0, -math.cos(inclination)))
    up = np.array((0.0, 0.0, -1.0))
    u = up - (up @ n) * n
    if np.linalg.norm(u) < 1e-6:  # a floor or a ceiling: "up the slope" is north
        north = np.array((1.0, 0.0, 0.0))
        u = north - (north @ n) * n
    u /= np.linalg.norm(u)
    return n, u, np.cross(-n, u)


def surface_angles(r: np.ndarray, frame: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[float, float, float]:
    """(theta_surface, heading, y_b . n) of the body-to-NED rotation ``r`` on the plate ``frame``."""
    n, up, right = frame
    xb = r[:, 0]
    s = float(xb @ n)
    theta = math.asin(min(1.0, max(-1.0, s)))
    heading = math.atan2(float(xb @ right), float(xb @ up))
    return theta, heading, float(r[:, 1] @ n)


def theta_from_range(rho: float, position: tuple[float, float, float], axle_height: float) -> float | None:
    """theta_surface from the range ``rho`` (m) of a body-z beam at ``position`` (body, m): the root of
    (rho + z_s) cos theta - x_s sin theta = h nearest zero; None when the geometry has no solution."""
    x_s, _, z_s = position
    a, b = rho + z_s, -x_s
    norm = math.hypot(a, b)
    if norm < 1e-9 or abs(axle_height) > norm:
        return None
    phi = math.atan2(b, a)
    return phi + math.acos(axle_height / norm)


class HullAttitude(PerceptionAgent[HullAttitudeParams]):
    """Turns IMU samples (and hull-range echoes) into 'hull_attitude' {theta_surface, heading, ...}."""

    Params = HullAttitudeParams
    kinds = ("hull_attitude",)
    sensor = "imu"
    sample_model = ImuSample
    cost_s: ClassVar[float] = 4e-5

    async def prepare(self) -> None:
        p = self.params
        self.frame = plate_frame(math.radians(p.hull_inclination_deg))
        self._frame = tuple(tuple(float(c) for c in v) for v in self.frame)  # (n, up, right) as floats
        self.theta: float | None = None
        self.last_t: float | None = None
        self.sonar_theta: float | None = None
        self.sonar_sigma = math.inf
        self.sonar_t = -math.inf
        self.ping = 0.1  # s, the shortest interval seen between echoes
        self.nis_mean = 1.0
        self.ctx.subscribe(f"sensor/{p.sonar}", SonarSample, callback=self._on_sonar)

    def _on_sonar(self, key: str, s: SonarSample) -> None:
        p = self.params
        if s.range is None or not self.active:
            return
        theta = theta_from_range(s.range, p.sonar_position_m, p.axle_height_m)
        if theta is None or not self.admit([("sonar theta_surface", theta, -math.pi / 2, math.pi / 2)]):
            return
        x_s, _, z_s = p.sonar_position_m
        # d rho / d theta of rho = h / cos + x_s tan - z_s
        c = max(1e-3, math.cos(theta))
        slope = (p.axle_height_m * math.sin(theta) + x_s) / (c * c)
        if s.t > self.sonar_t:
            self.ping = min(self.ping, s.t - self.sonar_t) if math.isfinite(self.sonar_t) else self.ping
        self.sonar_theta = theta
        self.sonar_sigma = p.sonar_noise_fraction * s.range / max(1e-3, abs(slope))
        self.sonar_t = s.t
        if self.theta is not None:  # compare the two measurements at each echo
            s_imu = math.radians(p.attitude_sigma_deg)
            nis = (theta - self.theta) ** 2 / (self.sonar_sigma ** 2 + s_imu ** 2)
            self.nis_mean += min(1.0, self.ping / p.window_s) * (min(nis, NIS_CLIP) - self.nis_mean)

    def on_sample(self, s: ImuSample) -> None:
        p = self.params
        phi, th, psi = s.attitude
        q_rate, r_rate = s.angular_rate[1], s.angular_rate[2]
        if not self.admit([("phi", phi, -math.tau, math.tau), ("theta", th, -math.tau, math.tau),
                           ("psi", psi, -math.tau, math.tau), ("q", q_rate, -50.0, 50.0),
                           ("r", r_rate, -50.0, 50.0)]):
            return
        if self.last_t is not None and s.t <= self.last_t:
            return
        # surface_angles(rotation_zyx(phi, th, psi), frame) and R^T n, in scalars: the body axes x_b, y_b,
        # z_b in NED are the columns of R_zyx (Fossen 2021, Section 2.2.1)
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(th), math.sin(th)
        cp, sp = math.cos(psi), math.sin(psi)
        (n0, n1, n2), (u0, u1, u2), (e0, e1, e2) = self._frame
        x0, x1, x2 = cp * ct, sp * ct, -st
        y0, y1, y2 = -sp * cf + cp * st * sf, cp * cf + sf * st * sp, ct * sf
        z0, z1, z2 = sp * sf + cp * cf * st, -cp * sf + st * sp * cf, ct * cf
        xn = x0 * n0 + x1 * n1 + x2 * n2
        roll = y0 * n0 + y1 * n1 + y2 * n2
        theta_imu = math.asin(min(1.0, max(-1.0, xn)))
        heading = math.atan2(x0 * e0 + x1 * e1 + x2 * e2, x0 * u0 + x1 * u1 + x2 * u2)
        if self.theta is None or self.last_t is None:
            self.theta = theta_imu
        else:
            dt = s.t - self.last_t
            a = math.exp(-dt / p.fusion_tau_s)
            self.theta = a * (self.theta + q_rate * dt) + (1.0 - a) * theta_imu
        self.last_t = s.t
        zn = z0 * n0 + z1 * n1 + z2 * n2  # n_body = R^T n = (x_b.n, y_b.n, z_b.n)
        p_rate = s.angular_rate[0]
        heading_rate = -(p_rate * xn + q_rate * roll + r_rate * zn)  # about the inward normal: right turn > 0
        value: dict[str, Any] = {"theta_surface": self.theta, "theta_surface_rate": q_rate,
                                 "theta_surface_imu": theta_imu, "heading": heading, "heading_rate": heading_rate}
        age = s.t - self.sonar_t
        c_sonar = 0.5 + 0.5 * math.exp(-max(0.0, age - self.ping) / p.sonar_max_age_s)
        if self.sonar_theta is not None and age <= p.sonar_max_age_s:
            value["theta_surface_sonar"] = self.sonar_theta
        c_agree = math.exp(-max(0.0, self.nis_mean - 1.0) / 2.0)
        c_roll = math.exp(-0.5 * (roll / p.max_roll) ** 2)
        value["nis"] = self.nis_mean
        self.ctx.represent("hull_attitude", value, c_agree * c_sonar * c_roll,
                           acquisition_context(self.ctx.reps, s.t, attitude=(phi, th, psi)))
