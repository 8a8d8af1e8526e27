"""AHRS: a multiplicative extended Kalman filter on the gyro, the IMU's attitude and gravity.

State: the attitude quaternion q (body to NED, scalar first) and the gyro
bias b (rad/s); the filter's error state is dx = (dtheta, db), dtheta the
small rotation in the body frame, q_true = q (x) (1, dtheta / 2)
(the MEKF of Markley and Crassidis 2014, ch. 6; quaternions as in Fossen 2021, Section 2.2).
Singularity-free, so a hull crawler at theta = 90 deg is filtered too.

Propagation between samples, omega = mean of the two gyro samples - b:

    q <- q (x) exp(omega dt / 2),    Phi = [[I - [omega]x dt, -I dt], [0, I]],
    Q = diag((s_g dt)^2 I, s_b^2 dt I)

with s_g = ``gyro_noise_rad_s`` (white, per sample) and s_b =
``gyro_bias_walk`` (rad/s/sqrt(s)), the IMU model's defaults.

Corrections, each a Joseph-form update of dx, then reset into q and b:

1. **Reference**: the IMU's own attitude output (phi, theta, psi), the
   absolute reference. y = 2 vec(q^-1 (x) q_ref), H = [I, 0],
   R = T^-1 diag(s_phi^2, s_theta^2, s_psi^2) T^-T + s_floor^2 I, where T^-1(phi,
   theta) maps Euler-angle errors to body rotations (the inverse of Fossen's
   T_Theta, Section 2.2.1). Rejected (counted) when NIS = y^T S^-1 y passes the
   ``gate_sigma`` chi-square gate (3 dof); after ``max_rejections`` in a
   row the filter restarts on the reference, with an info event.
2. **Gravity**, when the specific force f is near g, ||f| - g| <
   ``accel_gate``: the measured down direction d = -f / |f| against the
   predicted R(q)^T e_z, H = [[R^T e_z]x, 0], noise std
   (``accel_sigma`` + ||f| - g|) / g per axis: dynamic accelerations
   (turning, surging) bend f away from gravity, so the IMU's attitude
   dominates and gravity only pulls roll and pitch.

The confidence is computed from the innovations and the covariance (see the
class). Values: ``attitude`` {phi, theta, psi (rad, ZYX), p, q, r (rad/s,
the gyro less the estimated bias)} and ``heading`` {heading (rad)}.

The arithmetic is in numba kernels (:mod:`.filter_kernels`): one call per
sample does the propagation, both corrections, the restart and the
confidences. An innovation covariance S that is not positive definite (a
covariance gone wrong; never with these R) rejects its correction with
NIS = inf, so a run of them ends in the restart.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt

from eaauvs import G, ImuSample, PerceptionAgent, PerceptionParams, acquisition_context

from . import filter_kernels as fk
from .navigation import chi_square_gate

__all__ = ["Ahrs", "AhrsParams", "AttitudeFilter", "quat_from_euler", "euler_from_quat", "quat_multiply"]

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]
MEASUREMENT_DOF = 3
NIS_CLIP_FACTOR = 10.0  # a rejected NIS enters the average capped at this many gates


def quat_multiply(a: Quat, b: Quat) -> Quat:
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


def quat_from_euler(phi: float, theta: float, psi: float) -> Quat:
    """ZYX: q = q_z(psi) (x) q_y(theta) (x) q_x(phi)."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return (cp * ct * cf + sp * st * sf, cp * ct * sf - sp * st * cf,
            cp * st * cf + sp * ct * sf, sp * ct * cf - cp * st * sf)


def euler_from_quat(q: Quat) -> Vec3:
    q0, q1, q2, q3 = q
    phi = math.atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2))
    theta = math.asin(max(-1.0, min(1.0, 2.0 * (q0 * q2 - q3 * q1))))
    psi = math.atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3))
    return phi, theta, psi


class AhrsParams(PerceptionParams):
    roll_pitch_sigma_deg: PositiveFloat = Field(0.2, description="deg (1 sigma) of the IMU's phi and theta")
    heading_sigma_deg: PositiveFloat = Field(0.5, description="deg (1 sigma) of the IMU's psi")
    reference_floor_deg: PositiveFloat = Field(0.05, description="deg added on every body axis (keeps R regular "
                                               "at theta = 90 deg)")
    gyro_noise_rad_s: PositiveFloat = Field(0.005, description="rad/s (1 sigma) white noise per gyro sample")
    gyro_bias_walk: NonNegativeFloat = Field(1e-4, description="rad/s/sqrt(s), the bias random walk")
    gyro_bias_sigma: PositiveFloat = Field(0.01, description="rad/s (1 sigma) of the bias at the start")
    accel_sigma: PositiveFloat = Field(0.3, description="m/s^2, dynamic acceleration counted as gravity's noise")
    accel_gate: PositiveFloat = Field(0.5, description="m/s^2; ||f| - g| beyond it: gravity is not used")
    g: PositiveFloat = Field(G, description="m/s^2")
    gate_sigma: PositiveFloat = Field(5.0, description="the reference's chi-square gate, in sigma")
    max_rejections: PositiveInt = Field(50, description="consecutive rejected references before a restart")
    nis_window_s: PositiveFloat = Field(1.0, description="s, the averaging time of the NIS")
    nis_softness: PositiveFloat = Field(1.0, description="k in exp(-max(0, NISbar - m) / (2 k m))")
    attitude_sigma_scale_deg: PositiveFloat = Field(0.5, description="deg; the filter sigma that halves c_cov")
    max_pitch_deg: float = Field(80.0, gt=0.0, lt=90.0, description="deg; the heading's confidence falls to 0 "
                                 "from here to 90 deg")
    max_rate: PositiveFloat = Field(10.0, description="rad/s; the gyro's range (beyond: discarded)")
    max_specific_force: PositiveFloat = Field(160.0, description="m/s^2; the accelerometer's range")
    restart_gap_s: PositiveFloat = Field(1.0, description="s; a longer gap between samples restarts the filter")


class AttitudeFilter:
    """The MEKF of the module doc: pure arithmetic, no I/O, in the kernels of :mod:`.filter_kernels`.

    The state (q, b, the last gyro sample, P, the last reference NIS) is one float64 vector, ``state``;
    ``b``, ``gyro`` and ``P`` are views of it, ``q`` and ``nis`` copies.
    """

    def __init__(self, p: AhrsParams) -> None:
        self.p = p
        self.t: float | None = None
        self.euler_sigma2 = np.radians((p.roll_pitch_sigma_deg, p.roll_pitch_sigma_deg, p.heading_sigma_deg)) ** 2
        self.floor2 = math.radians(p.reference_floor_deg) ** 2
        self.gate = chi_square_gate(p.gate_sigma, MEASUREMENT_DOF)
        self.config = fk.ahrs_config(self.euler_sigma2, self.floor2, self.gate, p.gyro_noise_rad_s, p.gyro_bias_walk,
                                     p.gyro_bias_sigma, p.accel_sigma, p.accel_gate, p.g, p.nis_window_s,
                                     p.nis_softness, p.attitude_sigma_scale_deg, p.max_pitch_deg, p.max_rejections,
                                     NIS_CLIP_FACTOR * self.gate)
        self.state = np.zeros(fk.AHRS_STATE)
        self.state[fk.A_Q] = 1.0
        self.state[fk.A_P:fk.A_P + 36] = np.eye(6).reshape(36)
        self.work = np.zeros(fk.WORK)
        self.b = self.state[fk.A_B:fk.A_B + 3]
        self.gyro = self.state[fk.A_GYRO:fk.A_GYRO + 3]
        self.P = self.state[fk.A_P:fk.A_P + 36].reshape(6, 6)

    @property
    def q(self) -> Quat:
        q0, q1, q2, q3 = self.state[fk.A_Q:fk.A_Q + 4].tolist()
        return q0, q1, q2, q3

    @property
    def nis(self) -> float:
        """The last reference's NIS (inf when its S was not positive definite)."""
        return float(self.state[fk.A_NIS])

    def reference_noise(self, phi: float, theta: float) -> np.ndarray:
        out = np.empty((3, 3))
        fk.reference_noise(self.config, phi, theta, out)
        return out

    def start(self, t: float, attitude: Vec3, gyro: np.ndarray) -> None:
        self.t = t
        fk.ahrs_start(self.state, self.config, *map(float, attitude), *map(float, gyro))

    def propagate(self, t: float, gyro: np.ndarray) -> None:
        assert self.t is not None
        fk.ahrs_propagate(self.state, self.config, self.work, t - self.t, *map(float, gyro))
        self.t = t

    def reference(self, attitude: Vec3) -> bool:
        """Correct with the IMU's attitude; False when the gate rejects it."""
        return fk.ahrs_reference(self.state, self.config, self.work, *map(float, attitude))

    def gravity(self, specific_force: np.ndarray) -> bool:
        """Correct roll and pitch with the gravity direction when |f| is near g; True when used."""
        return fk.ahrs_gravity(self.state, self.config, self.work, *map(float, specific_force))

    @property
    def sigma_theta(self) -> float:
        P = self.P
        d0, d1, d2 = float(P[0, 0]), float(P[1, 1]), float(P[2, 2])
        top = math.nan if (d0 != d0 or d1 != d1 or d2 != d2) else max(d0, d1, d2)  # np.max: NaN wins
        return math.sqrt(max(0.0, top))


class Ahrs(PerceptionAgent[AhrsParams]):
    """Turns IMU samples into 'attitude' {phi, theta, psi, p, q, r} and 'heading' {heading} representations.

    Confidence, from how far the filter is inside its range of validity:

        NISbar  = the reference's NIS averaged over ``nis_window_s`` (m = 3 dof, mean 3 when consistent)
        c_nis   = exp(-max(0, NISbar - m) / (2 k m))          k = ``nis_softness``
        c_cov   = 1 / (1 + sigma_theta / s_c)                  sigma_theta = sqrt(max diag P_thetatheta), s_c =
                                                               ``attitude_sigma_scale_deg``
        attitude: c_nis c_cov;  heading: c_nis c_cov c_pitch,
        c_pitch = clip((90 deg - |theta|) / (90 deg - ``max_pitch_deg``), 0, 1)

    (the attitude stays a valid rotation at theta = +-90 deg; its heading does not).
    """

    Params = AhrsParams
    kinds = ("attitude", "heading")
    sensor = "imu"
    sample_model = ImuSample
    cost_s: ClassVar[float] = 4e-5  # measured in torpedo-survey, two publications included: 35-45 us (kernel: 3-5)

    async def prepare(self) -> None:
        self.filter = AttitudeFilter(self.params)
        self.nis_mean = float(MEASUREMENT_DOF)
        self.rejected = 0
        self.consecutive = 0

    def on_sample(self, sample: ImuSample) -> None:
        p = self.params
        ctx = self.ctx
        att, rate, force = sample.attitude, sample.angular_rate, sample.specific_force
        a_lim, w_lim, f_lim = 2.0 * math.pi, p.max_rate, p.max_specific_force
        if not (-a_lim <= att[0] <= a_lim and -a_lim <= att[1] <= a_lim and -a_lim <= att[2] <= a_lim
                and -w_lim <= rate[0] <= w_lim and -w_lim <= rate[1] <= w_lim and -w_lim <= rate[2] <= w_lim
                and -f_lim <= force[0] <= f_lim and -f_lim <= force[1] <= f_lim and -f_lim <= force[2] <= f_lim):
            # not plainly in range (a NaN fails every comparison): admit() decides, counts and reports
            checks = [("attitude", a, -2.0 * math.pi, 2.0 * math.pi) for a in att]
            checks += [("angular_rate", w, -p.max_rate, p.max_rate) for w in rate]
            checks += [("specific_force", f, -p.max_specific_force, p.max_specific_force) for f in force]
            if not self.admit(checks):
                return
        f = self.filter
        t = sample.t
        last = f.t
        if last is not None and t <= last:
            return
        restart = last is None or t - last > p.restart_gap_s
        if restart:
            self.nis_mean = float(MEASUREMENT_DOF)
            dt = 0.0
        else:
            dt = t - last
        # one kernel: propagate, gravity, the reference (and the restart after max_rejections), the confidences
        phi, theta, psi, wp, wq, wr, c_attitude, c_heading, self.nis_mean, status = fk.ahrs_sample(
            f.state, f.config, f.work, restart, dt, self.consecutive, att[0], att[1], att[2],
            rate[0], rate[1], rate[2], force[0], force[1], force[2], self.nis_mean)
        f.t = t
        if not restart:
            if status == 0:
                self.consecutive = 0
            else:
                self.rejected += 1
                self.consecutive += 1
                if status == 2:
                    ctx.event("perception.restarted", f"{ctx.name}: {self.consecutive} IMU attitudes in a row off "
                              f"the gyro's; restarting on the IMU attitude", "info", agent=ctx.name)
                    self.consecutive = 0
        attitude = (phi, theta, psi)
        context = acquisition_context(ctx.reps, t, attitude=attitude)
        ctx.represent("attitude", {"phi": phi, "theta": theta, "psi": psi, "p": wp, "q": wq, "r": wr},
                      c_attitude, context)
        ctx.represent("heading", {"heading": psi}, c_heading, context)
