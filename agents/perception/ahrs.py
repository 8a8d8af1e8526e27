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
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt

from eaauvs.perception import PerceptionAgent, PerceptionParams
from eaauvs.sensor_messages import ImuSample
from vehicles.environment import G

from .navigation import _inv, acquisition_context, chi_square_gate

__all__ = ["Ahrs", "AhrsParams", "AttitudeFilter", "quat_from_euler", "euler_from_quat", "quat_multiply"]

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]
MEASUREMENT_DOF = 3
NIS_CLIP_FACTOR = 10.0  # a rejected NIS enters the average capped at this many gates
_I3 = np.eye(3)
_I6 = np.eye(6)
_H_REFERENCE = np.hstack((_I3, np.zeros((3, 3))))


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


def _normalise(q: Quat) -> Quat:
    n = math.sqrt(sum(c * c for c in q))
    s = 1.0 / n if q[0] >= 0.0 else -1.0 / n
    return (q[0] * s, q[1] * s, q[2] * s, q[3] * s)


def _rotvec_quat(v: np.ndarray) -> Quat:
    angle = math.sqrt(float(v @ v))
    if angle < 1e-12:
        return (1.0, 0.5 * float(v[0]), 0.5 * float(v[1]), 0.5 * float(v[2]))
    s = math.sin(angle / 2) / angle
    return (math.cos(angle / 2), s * float(v[0]), s * float(v[1]), s * float(v[2]))


def _down_in_body(q: Quat) -> np.ndarray:
    """R(q)^T e_z: the NED down axis seen in the body frame (the third row of R)."""
    q0, q1, q2, q3 = q
    return np.array((2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2)))


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array(((0.0, -v[2], v[1]), (v[2], 0.0, -v[0]), (-v[1], v[0], 0.0)))


def _euler_to_body(phi: float, theta: float) -> np.ndarray:
    """T^-1(phi, theta): small Euler-angle errors to the body rotation they make."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return np.array(((1.0, 0.0, -st), (0.0, cf, ct * sf), (0.0, -sf, ct * cf)))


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
    """The MEKF of the module doc: pure arithmetic, no I/O."""

    def __init__(self, p: AhrsParams) -> None:
        self.p = p
        self.t: float | None = None
        self.q: Quat = (1.0, 0.0, 0.0, 0.0)
        self.b = np.zeros(3)
        self.P = np.eye(6)
        self.gyro = np.zeros(3)
        self.euler_sigma2 = np.radians((p.roll_pitch_sigma_deg, p.roll_pitch_sigma_deg, p.heading_sigma_deg)) ** 2
        self.floor2 = math.radians(p.reference_floor_deg) ** 2
        self._floor2_i3 = self.floor2 * _I3  # the same array every sample
        self.gate = chi_square_gate(p.gate_sigma, MEASUREMENT_DOF)
        self.nis = 0.0  # the last reference NIS

    def reference_noise(self, phi: float, theta: float) -> np.ndarray:
        tinv = _euler_to_body(phi, theta)
        return (tinv * self.euler_sigma2) @ tinv.T + self._floor2_i3

    def start(self, t: float, attitude: Vec3, gyro: np.ndarray) -> None:
        p = self.p
        self.t, self.q, self.b, self.gyro = t, quat_from_euler(*attitude), np.zeros(3), gyro
        self.P = np.zeros((6, 6))
        self.P[0:3, 0:3] = self.reference_noise(attitude[0], attitude[1])
        self.P[3:6, 3:6] = p.gyro_bias_sigma ** 2 * np.eye(3)
        self.nis = float(MEASUREMENT_DOF)

    def propagate(self, t: float, gyro: np.ndarray) -> None:
        assert self.t is not None
        dt = t - self.t
        p = self.p
        omega = 0.5 * (self.gyro + gyro) - self.b
        self.q = _normalise(quat_multiply(self.q, _rotvec_quat(omega * dt)))
        # Phi = [[I - [omega]x dt, -I dt], [0, I]], entry by entry as the array expression made it
        # (0.0 - w dt off the diagonal, 1.0 - 0.0 on it; -dt * 0.0 = -0.0 beside -dt)
        o0, o1, o2 = float(omega[0]), float(omega[1]), float(omega[2])
        nd, z = -dt * 1.0, -dt * 0.0
        phi = np.array(((1.0 - 0.0 * dt, 0.0 - (-o2) * dt, 0.0 - o1 * dt, nd, z, z),
                        (0.0 - o2 * dt, 1.0 - 0.0 * dt, 0.0 - (-o0) * dt, z, nd, z),
                        (0.0 - (-o1) * dt, 0.0 - o0 * dt, 1.0 - 0.0 * dt, z, z, nd),
                        (0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
                        (0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
                        (0.0, 0.0, 0.0, 0.0, 0.0, 1.0)))
        P = phi @ self.P @ phi.T
        diag = P.reshape(36)[::7]  # a view of the diagonal: the same in-place additions, without fancy indexing
        diag[0:3] += (p.gyro_noise_rad_s * dt) ** 2
        diag[3:6] += p.gyro_bias_walk ** 2 * dt
        self.P = P
        self.t, self.gyro = t, gyro

    def _update(self, y: np.ndarray, H: np.ndarray, R: np.ndarray, gate: float) -> tuple[bool, float]:
        PHt = self.P @ H.T
        S = H @ PHt + R
        S_inv = _inv(S)
        nis = float(y @ S_inv @ y)
        if not math.isfinite(nis):  # a singular S raises as np.linalg.inv does; otherwise the same values
            S_inv = np.linalg.inv(S)
            nis = float(y @ S_inv @ y)
        if nis > gate:
            return False, nis
        K = PHt @ S_inv
        dx = K @ y
        I_KH = _I6 - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T
        self.q = _normalise(quat_multiply(self.q, _rotvec_quat(dx[0:3])))
        self.b = self.b + dx[3:6]
        return True, nis

    def reference(self, attitude: Vec3) -> bool:
        """Correct with the IMU's attitude; False when the gate rejects it."""
        q_ref = quat_from_euler(*attitude)
        e = quat_multiply((self.q[0], -self.q[1], -self.q[2], -self.q[3]), q_ref)
        sign = 2.0 if e[0] >= 0.0 else -2.0
        y = np.array((sign * e[1], sign * e[2], sign * e[3]))
        ok, self.nis = self._update(y, _H_REFERENCE, self.reference_noise(attitude[0], attitude[1]), self.gate)
        return ok

    def gravity(self, specific_force: np.ndarray) -> bool:
        """Correct roll and pitch with the gravity direction when |f| is near g; True when used."""
        p = self.p
        norm = float(np.linalg.norm(specific_force))
        excess = abs(norm - p.g)
        if norm <= 0.0 or excess >= p.accel_gate:
            return False
        d_pred = _down_in_body(self.q)
        y = -specific_force / norm - d_pred
        d0, d1, d2 = float(d_pred[0]), float(d_pred[1]), float(d_pred[2])
        H = np.array(((0.0, -d2, d1, 0.0, 0.0, 0.0), (d2, 0.0, -d0, 0.0, 0.0, 0.0),
                      (-d1, d0, 0.0, 0.0, 0.0, 0.0)))  # [[d_pred]x, 0]
        sigma = (p.accel_sigma + excess) / p.g
        ok, _ = self._update(y, H, sigma * sigma * _I3, self.gate)
        return ok

    @property
    def sigma_theta(self) -> float:
        P = self.P
        d0, d1, d2 = float(P[0, 0]), float(P[1, 1]), float(P[2, 2])
        top = math.nan if (d0 != d0 or d1 != d1 or d2 != d2) else max(d0, d1, d2)  # np.max: NaN wins
        return math.sqrt(max(0.0, top))


class Ahrs(PerceptionAgent):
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
    cost_s: ClassVar[float] = 2e-4  # measured in a mission, two publications included: 200 us (filter: 70)

    async def prepare(self) -> None:
        self.filter = AttitudeFilter(self.params)  # type: ignore[arg-type]
        self.nis_mean = float(MEASUREMENT_DOF)
        self.rejected = 0
        self.consecutive = 0

    def on_sample(self, sample: ImuSample) -> None:
        p: AhrsParams = self.params  # type: ignore[assignment]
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
        gyro = np.array(rate)
        if f.t is not None and t <= f.t:
            return
        if f.t is None or t - f.t > p.restart_gap_s:
            f.start(t, att, gyro)
            self.nis_mean = float(MEASUREMENT_DOF)
            dt = 0.0
        else:
            dt = t - f.t
            f.propagate(t, gyro)
            f.gravity(np.array(force))
            if f.reference(att):
                self.consecutive = 0
            else:
                self.rejected += 1
                self.consecutive += 1
                if self.consecutive >= p.max_rejections:
                    ctx.event("perception.restarted", f"{ctx.name}: {self.consecutive} IMU attitudes in a row off "
                              f"the gyro's; restarting on the IMU attitude", "info", agent=ctx.name)
                    f.start(t, att, gyro)
                    self.consecutive = 0
        alpha = min(1.0, dt / p.nis_window_s)
        self.nis_mean += alpha * (min(f.nis, NIS_CLIP_FACTOR * f.gate) - self.nis_mean)
        m = MEASUREMENT_DOF
        c_nis = math.exp(-max(0.0, self.nis_mean - m) / (2.0 * p.nis_softness * m))
        c_cov = 1.0 / (1.0 + math.degrees(f.sigma_theta) / p.attitude_sigma_scale_deg)
        phi, theta, psi = euler_from_quat(f.q)
        c_pitch = min(1.0, max(0.0, (90.0 - math.degrees(abs(theta))) / (90.0 - p.max_pitch_deg)))
        b = f.b
        attitude = (phi, theta, psi)
        context = acquisition_context(ctx.reps, t, attitude=attitude)
        ctx.represent("attitude", {"phi": phi, "theta": theta, "psi": psi, "p": rate[0] - float(b[0]),
                                   "q": rate[1] - float(b[1]), "r": rate[2] - float(b[2])}, c_nis * c_cov, context)
        ctx.represent("heading", {"heading": psi}, c_nis * c_cov * c_pitch, context)
