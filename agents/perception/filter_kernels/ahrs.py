"""The AHRS's MEKF as numba kernels: one IMU sample (:func:`ahrs_sample`) is one compiled call.

The equations are those of :mod:`agents.perception.ahrs`'s module doc. The filter keeps its state in one
float64 vector (:data:`AHRS_STATE_LAYOUT`: q, body to NED, scalar first; the gyro bias b; the last gyro
sample; P, 6x6; the last NIS), its constant parameters in a second (:data:`AHRS_CONFIG_LAYOUT`, filled by
:func:`ahrs_config`) and its scratch space in the work vector of :mod:`.layout`. Corrections are the gated
update of :mod:`.update`.
"""

from __future__ import annotations

import math

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from .layout import W_DX, W_H, W_R, W_TOP, W_Y, Layout
from .update import _clear_measurement, _joseph

__all__ = ["AHRS_CONFIG", "AHRS_CONFIG_LAYOUT", "AHRS_STATE", "AHRS_STATE_LAYOUT", "ahrs_config", "ahrs_gravity",
           "ahrs_propagate", "ahrs_reference", "ahrs_sample", "ahrs_start", "reference_noise"]

# -- layouts ---------------------------------------------------------------------------------------

# the AHRS's state
AHRS_STATE_LAYOUT = Layout(
    ("A_Q", 4),  # q, body to NED, scalar first
    ("A_B", 3),  # the gyro bias, rad/s
    ("A_GYRO", 3),  # the last gyro sample, rad/s
    ("A_P", 36),  # P (6x6)
    ("A_NIS", 1),  # the last NIS
)
A_Q, A_B, A_GYRO, A_P, A_NIS = AHRS_STATE_LAYOUT.offsets
AHRS_STATE = AHRS_STATE_LAYOUT.size

# the AHRS's parameters
AHRS_CONFIG_LAYOUT = Layout(
    ("AC_EULER_SIGMA2", 3),  # the IMU's (phi, theta, psi) variances, rad^2
    ("AC_FLOOR2", 1),  # rad^2 on every body axis
    ("AC_GATE", 1),  # the chi-square gate, 3 dof
    ("AC_GYRO_NOISE", 1),  # rad/s per sample
    ("AC_BIAS_WALK", 1),  # rad/s/sqrt(s)
    ("AC_BIAS_SIGMA", 1),  # rad/s at the start
    ("AC_ACCEL_SIGMA", 1),  # m/s^2
    ("AC_ACCEL_GATE", 1),  # m/s^2
    ("AC_G", 1),  # m/s^2
    ("AC_NIS_WINDOW", 1),  # s
    ("AC_NIS_SOFTNESS", 1),
    ("AC_SIGMA_SCALE_DEG", 1),  # deg
    ("AC_MAX_PITCH_DEG", 1),  # deg
    ("AC_MAX_REJECTIONS", 1),
    ("AC_NIS_CLIP", 1),  # a rejected NIS enters the average capped here
)
(AC_EULER_SIGMA2, AC_FLOOR2, AC_GATE, AC_GYRO_NOISE, AC_BIAS_WALK, AC_BIAS_SIGMA, AC_ACCEL_SIGMA, AC_ACCEL_GATE,
 AC_G, AC_NIS_WINDOW, AC_NIS_SOFTNESS, AC_SIGMA_SCALE_DEG, AC_MAX_PITCH_DEG, AC_MAX_REJECTIONS,
 AC_NIS_CLIP) = AHRS_CONFIG_LAYOUT.offsets
AHRS_CONFIG = AHRS_CONFIG_LAYOUT.size
AHRS_DOF = 3.0  # the reference's dimension: the NIS's mean when the filter is consistent

RAD_TO_DEG = 180.0 / math.pi


# -- quaternions and the reference's noise ---------------------------------------------------------


@njit(cache=True)
def _quat_multiply(a0, a1, a2, a3, b0, b1, b2, b3):
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True)
def _quat_from_euler(phi, theta, psi):
    """ZYX: q = q_z(psi) (x) q_y(theta) (x) q_x(phi)."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return (cp * ct * cf + sp * st * sf, cp * ct * sf - sp * st * cf,
            cp * st * cf + sp * ct * sf, sp * ct * cf - cp * st * sf)


@njit(cache=True)
def _rotate_q(s: np.ndarray, v0: float, v1: float, v2: float) -> None:
    """q <- normalise(q (x) exp(v / 2)), v a rotation vector in the body frame; the scalar kept >= 0."""
    angle = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if angle < 1e-12:
        e0, e1, e2, e3 = 1.0, 0.5 * v0, 0.5 * v1, 0.5 * v2
    else:
        k = math.sin(angle / 2) / angle
        e0, e1, e2, e3 = math.cos(angle / 2), k * v0, k * v1, k * v2
    q0, q1, q2, q3 = _quat_multiply(s[A_Q], s[A_Q + 1], s[A_Q + 2], s[A_Q + 3], e0, e1, e2, e3)
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    k = 1.0 / n if q0 >= 0.0 else -1.0 / n
    s[A_Q], s[A_Q + 1], s[A_Q + 2], s[A_Q + 3] = q0 * k, q1 * k, q2 * k, q3 * k


@njit(cache=True)
def reference_noise(c: np.ndarray, phi: float, theta: float, out: np.ndarray) -> None:
    """out (3x3) = T^-1 diag(s_phi^2, s_theta^2, s_psi^2) T^-T + s_floor^2 I, T^-1(phi, theta) the map from
    small Euler-angle errors to the body rotation they make."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    t00, t01, t02 = 1.0, 0.0, -st
    t10, t11, t12 = 0.0, cf, ct * sf
    t20, t21, t22 = 0.0, -sf, ct * cf
    e0, e1, e2 = c[AC_EULER_SIGMA2], c[AC_EULER_SIGMA2 + 1], c[AC_EULER_SIGMA2 + 2]
    a00, a01, a02 = t00 * e0, t01 * e1, t02 * e2
    a10, a11, a12 = t10 * e0, t11 * e1, t12 * e2
    a20, a21, a22 = t20 * e0, t21 * e1, t22 * e2
    f2 = c[AC_FLOOR2]
    out[0, 0] = a00 * t00 + a01 * t01 + a02 * t02 + f2
    out[0, 1] = a00 * t10 + a01 * t11 + a02 * t12
    out[0, 2] = a00 * t20 + a01 * t21 + a02 * t22
    out[1, 0] = a10 * t00 + a11 * t01 + a12 * t02
    out[1, 1] = a10 * t10 + a11 * t11 + a12 * t12 + f2
    out[1, 2] = a10 * t20 + a11 * t21 + a12 * t22
    out[2, 0] = a20 * t00 + a21 * t01 + a22 * t02
    out[2, 1] = a20 * t10 + a21 * t11 + a22 * t12
    out[2, 2] = a20 * t20 + a21 * t21 + a22 * t22 + f2


# -- the filter ------------------------------------------------------------------------------------


def ahrs_config(euler_sigma2: np.ndarray, floor2: float, gate: float, gyro_noise: float, bias_walk: float,
                bias_sigma: float, accel_sigma: float, accel_gate: float, g: float, nis_window: float,
                nis_softness: float, sigma_scale_deg: float, max_pitch_deg: float, max_rejections: int,
                nis_clip: float) -> np.ndarray:
    c = np.zeros(AHRS_CONFIG)
    c[AC_EULER_SIGMA2:AC_EULER_SIGMA2 + 3] = euler_sigma2
    c[AC_FLOOR2], c[AC_GATE], c[AC_GYRO_NOISE], c[AC_BIAS_WALK] = floor2, gate, gyro_noise, bias_walk
    c[AC_BIAS_SIGMA], c[AC_ACCEL_SIGMA], c[AC_ACCEL_GATE], c[AC_G] = bias_sigma, accel_sigma, accel_gate, g
    c[AC_NIS_WINDOW], c[AC_NIS_SOFTNESS], c[AC_SIGMA_SCALE_DEG] = nis_window, nis_softness, sigma_scale_deg
    c[AC_MAX_PITCH_DEG], c[AC_MAX_REJECTIONS], c[AC_NIS_CLIP] = max_pitch_deg, max_rejections, nis_clip
    return c


@njit(cache=True)
def ahrs_start(s: np.ndarray, c: np.ndarray, phi: float, theta: float, psi: float,
               g0: float, g1: float, g2: float) -> None:
    """Start on the IMU's attitude: b = 0, P = diag(R_reference, s_b0^2 I), NIS = its mean."""
    s[A_Q], s[A_Q + 1], s[A_Q + 2], s[A_Q + 3] = _quat_from_euler(phi, theta, psi)
    s[A_B], s[A_B + 1], s[A_B + 2] = 0.0, 0.0, 0.0
    s[A_GYRO], s[A_GYRO + 1], s[A_GYRO + 2] = g0, g1, g2
    P = s[A_P:A_P + 36].reshape((6, 6))
    P[:, :] = 0.0
    reference_noise(c, phi, theta, P[0:3, 0:3])
    b2 = c[AC_BIAS_SIGMA] * c[AC_BIAS_SIGMA]
    P[3, 3], P[4, 4], P[5, 5] = b2, b2, b2
    s[A_NIS] = AHRS_DOF


@njit(cache=True)
def ahrs_propagate(s: np.ndarray, c: np.ndarray, w: np.ndarray, dt: float, g0: float, g1: float,
                   g2: float) -> None:
    """q <- q (x) exp(omega dt / 2), omega the mean of the two gyro samples less b; P <- Phi P Phi^T + Q."""
    o0 = 0.5 * (s[A_GYRO] + g0) - s[A_B]
    o1 = 0.5 * (s[A_GYRO + 1] + g1) - s[A_B + 1]
    o2 = 0.5 * (s[A_GYRO + 2] + g2) - s[A_B + 2]
    _rotate_q(s, o0 * dt, o1 * dt, o2 * dt)
    s[A_GYRO], s[A_GYRO + 1], s[A_GYRO + 2] = g0, g1, g2
    P = s[A_P:A_P + 36].reshape((6, 6))
    # Phi = [[A, -dt I], [0, I]], A = I - [omega]x dt
    a01, a02, a12 = o2 * dt, -o1 * dt, o0 * dt
    a10, a20, a21 = -a01, -a02, -a12
    # the top rows of Phi P (the bottom ones are P's)
    top = w[W_TOP:W_TOP + 18].reshape((3, 6))
    for j in range(6):
        p0, p1, p2 = P[0, j], P[1, j], P[2, j]
        top[0, j] = p0 + a01 * p1 + a02 * p2 - dt * P[3, j]
        top[1, j] = a10 * p0 + p1 + a12 * p2 - dt * P[4, j]
        top[2, j] = a20 * p0 + a21 * p1 + p2 - dt * P[5, j]
    for i in range(6):  # (Phi P) Phi^T, row i
        if i < 3:
            m0, m1, m2, m3, m4, m5 = top[i, 0], top[i, 1], top[i, 2], top[i, 3], top[i, 4], top[i, 5]
        else:
            m0, m1, m2, m3, m4, m5 = P[i, 0], P[i, 1], P[i, 2], P[i, 3], P[i, 4], P[i, 5]
        P[i, 0] = m0 + a01 * m1 + a02 * m2 - dt * m3
        P[i, 1] = a10 * m0 + m1 + a12 * m2 - dt * m4
        P[i, 2] = a20 * m0 + a21 * m1 + m2 - dt * m5
        P[i, 3], P[i, 4], P[i, 5] = m3, m4, m5
    qg = (c[AC_GYRO_NOISE] * dt) ** 2
    qb = c[AC_BIAS_WALK] ** 2 * dt
    P[0, 0] += qg
    P[1, 1] += qg
    P[2, 2] += qg
    P[3, 3] += qb
    P[4, 4] += qb
    P[5, 5] += qb


@njit(cache=True)
def _ahrs_correct(s: np.ndarray, c: np.ndarray, w: np.ndarray) -> tuple[bool, float]:
    """The gated update with the measurement in w; on acceptance dx reset into q and b."""
    P = s[A_P:A_P + 36].reshape((6, 6))
    gate = c[AC_GATE]
    nis = _joseph(P, 3, gate, w)
    if not (nis <= gate):
        return False, nis
    _rotate_q(s, w[W_DX], w[W_DX + 1], w[W_DX + 2])
    s[A_B] += w[W_DX + 3]
    s[A_B + 1] += w[W_DX + 4]
    s[A_B + 2] += w[W_DX + 5]
    return True, nis


@njit(cache=True)
def ahrs_reference(s: np.ndarray, c: np.ndarray, w: np.ndarray, phi: float, theta: float, psi: float) -> bool:
    """The IMU's attitude: y = 2 vec(q^-1 (x) q_ref) (the short way round), H = [I, 0]; the NIS kept in s."""
    r0, r1, r2, r3 = _quat_from_euler(phi, theta, psi)
    e0, e1, e2, e3 = _quat_multiply(s[A_Q], -s[A_Q + 1], -s[A_Q + 2], -s[A_Q + 3], r0, r1, r2, r3)
    sign = 2.0 if e0 >= 0.0 else -2.0
    _clear_measurement(w)
    w[W_Y], w[W_Y + 1], w[W_Y + 2] = sign * e1, sign * e2, sign * e3
    w[W_H], w[W_H + 7], w[W_H + 14] = 1.0, 1.0, 1.0
    reference_noise(c, phi, theta, w[W_R:W_R + 9].reshape((3, 3)))
    ok, nis = _ahrs_correct(s, c, w)
    s[A_NIS] = nis
    return ok


@njit(cache=True)
def ahrs_gravity(s: np.ndarray, c: np.ndarray, w: np.ndarray, f0: float, f1: float, f2: float) -> bool:
    """Roll and pitch from the down direction -f/|f| when ||f| - g| < accel_gate; True when used."""
    norm = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    g = c[AC_G]
    excess = abs(norm - g)
    if norm <= 0.0 or excess >= c[AC_ACCEL_GATE]:
        return False
    q0, q1, q2, q3 = s[A_Q], s[A_Q + 1], s[A_Q + 2], s[A_Q + 3]
    d0 = 2.0 * (q1 * q3 - q0 * q2)  # R(q)^T e_z: NED down in the body frame
    d1 = 2.0 * (q2 * q3 + q0 * q1)
    d2 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    _clear_measurement(w)
    w[W_Y], w[W_Y + 1], w[W_Y + 2] = -f0 / norm - d0, -f1 / norm - d1, -f2 / norm - d2
    w[W_H + 1], w[W_H + 2] = -d2, d1  # H = [[d]x, 0]
    w[W_H + 6], w[W_H + 8] = d2, -d0
    w[W_H + 12], w[W_H + 13] = -d1, d0
    sigma = (c[AC_ACCEL_SIGMA] + excess) / g
    v = sigma * sigma
    w[W_R], w[W_R + 4], w[W_R + 8] = v, v, v
    ok, _ = _ahrs_correct(s, c, w)
    return ok


@njit(cache=True)
def ahrs_sample(s: np.ndarray, c: np.ndarray, w: np.ndarray, start: bool, dt: float, consecutive: int,
                phi: float, theta: float, psi: float, g0: float, g1: float, g2: float,
                f0: float, f1: float, f2: float, nis_mean: float):
    """One IMU sample through the filter and the Ahrs agent's confidence.

    ``start``: (re)start on this sample; else propagate over ``dt``, gravity, then the reference, restarting
    on it when this rejection is the ``max_rejections``-th in a row (``consecutive`` before it).
    Returns (phi, theta, psi, p, q, r, c_attitude, c_heading, nis_mean, status), status 0: the reference was
    used (or the filter started), 1: rejected, 2: rejected and the filter restarted.
    """
    status = 0
    if start:
        ahrs_start(s, c, phi, theta, psi, g0, g1, g2)
    else:
        ahrs_propagate(s, c, w, dt, g0, g1, g2)
        ahrs_gravity(s, c, w, f0, f1, f2)
        if not ahrs_reference(s, c, w, phi, theta, psi):
            status = 1
            if consecutive + 1 >= c[AC_MAX_REJECTIONS]:
                ahrs_start(s, c, phi, theta, psi, g0, g1, g2)
                status = 2
    alpha = min(1.0, dt / c[AC_NIS_WINDOW])
    nis = s[A_NIS]
    clip = c[AC_NIS_CLIP]
    nis_mean += alpha * ((nis if nis < clip else clip) - nis_mean)
    excess = nis_mean - AHRS_DOF
    c_nis = math.exp(-(excess if excess > 0.0 else 0.0) / (2.0 * c[AC_NIS_SOFTNESS] * AHRS_DOF))
    d0, d1, d2 = s[A_P], s[A_P + 7], s[A_P + 14]
    top = d0
    if d1 > top:
        top = d1
    if d2 > top:
        top = d2
    if d0 != d0 or d1 != d1 or d2 != d2:
        top = math.nan
    sigma_theta = math.sqrt(top) if top > 0.0 else 0.0  # the agent's max(0.0, .): a NaN gives 0
    c_cov = 1.0 / (1.0 + sigma_theta * RAD_TO_DEG / c[AC_SIGMA_SCALE_DEG])
    q0, q1, q2, q3 = s[A_Q], s[A_Q + 1], s[A_Q + 2], s[A_Q + 3]
    e_phi = math.atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2))
    e_theta = math.asin(max(-1.0, min(1.0, 2.0 * (q0 * q2 - q3 * q1))))
    e_psi = math.atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3))
    c_pitch = (90.0 - abs(e_theta) * RAD_TO_DEG) / (90.0 - c[AC_MAX_PITCH_DEG])
    c_pitch = min(1.0, max(0.0, c_pitch))
    c_att = c_nis * c_cov
    return (e_phi, e_theta, e_psi, g0 - s[A_B], g1 - s[A_B + 1], g2 - s[A_B + 2], c_att, c_att * c_pitch,
            nis_mean, status)

