"""The arithmetic of the two estimation filters as numba kernels: the AHRS's MEKF and the navigation EKF.

The equations are those of the agents' module docs (:mod:`agents.perception.ahrs`,
:mod:`agents.perception.navigation`), written out in float64 scalars and small
fixed-size loops on preallocated arrays, so that one IMU sample
(:func:`ahrs_sample`) or one navigation tick (:func:`nav_tick`) is one compiled
call taking plain floats and returning a tuple of floats.

Each filter keeps its state in one float64 vector (the ``A_*`` and ``N_*``
offsets below; the 6x6 covariance is stored row by row), its constant
parameters in a second vector (``AC_*``, ``NC_*``, filled by
:func:`ahrs_config` and :func:`nav_config`) and its scratch space in a third
(``WORK``). Nothing is allocated per call.

Every correction is the Joseph-form update of :func:`_joseph`: S = H P H^T + R,
NIS = y^T S^-1 y, rejected when NIS > gate. S (1x1 or 3x3 here) is inverted
explicitly by its adjugate. S is positive definite whenever P is positive
semi-definite and R positive definite; an S that is not (Sylvester's criterion
fails, or an entry is not finite: a covariance gone wrong) rejects the
measurement with NIS = inf, as a measurement beyond the gate. The numpy
filters before these raised np.linalg's LinAlgError on a singular S and let a
NaN through.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["AHRS_CONFIG", "AHRS_STATE", "NAV_CONFIG", "NAV_STATE", "WORK", "ahrs_config", "ahrs_gravity",
           "ahrs_propagate", "ahrs_reference", "ahrs_sample", "ahrs_start", "nav_config", "nav_predict",
           "nav_tick", "nav_update", "reference_noise"]

# -- layouts ---------------------------------------------------------------------------------------

# the AHRS's state: q (body to NED, scalar first), the gyro bias b, the last gyro sample, P (6x6), the last NIS
A_Q, A_B, A_GYRO, A_P, A_NIS = 0, 4, 7, 10, 46
AHRS_STATE = 47
# the AHRS's parameters
AC_EULER_SIGMA2 = 0  # 3: the IMU's (phi, theta, psi) variances, rad^2
AC_FLOOR2 = 3  # rad^2 on every body axis
AC_GATE = 4  # the chi-square gate, 3 dof
AC_GYRO_NOISE = 5  # rad/s per sample
AC_BIAS_WALK = 6  # rad/s/sqrt(s)
AC_BIAS_SIGMA = 7  # rad/s at the start
AC_ACCEL_SIGMA = 8  # m/s^2
AC_ACCEL_GATE = 9  # m/s^2
AC_G = 10  # m/s^2
AC_NIS_WINDOW = 11  # s
AC_NIS_SOFTNESS = 12
AC_SIGMA_SCALE_DEG = 13  # deg
AC_MAX_PITCH_DEG = 14  # deg
AC_MAX_REJECTIONS = 15
AC_NIS_CLIP = 16  # a rejected NIS enters the average capped here
AHRS_CONFIG = 17
AHRS_DOF = 3.0  # the reference's dimension: the NIS's mean when the filter is consistent

# the navigation filter's state: X = (x, y, z, u, v, w), P (6x6)
N_X, N_P = 0, 6
NAV_STATE = 42
# its parameters
NC_ACCEL_VAR = 0  # accel_std^2
NC_HEADING_SIGMA = 1  # rad
NC_GATE_1 = 2  # the chi-square gates for 1 and 3 dof
NC_GATE_3 = 3
NC_DVL_VAR = 4  # m^2/s^2 at confidence 1
NC_ODOMETRY_VAR = 5
NC_CONSTRAINT_VAR = 6
NC_DEPTH_VAR = 7  # m^2 at confidence 1
NC_SIGMA_SCALE = 8  # m
NC_HAS_HULL = 9  # 1.0 when a hull normal is given
NC_HULL = 10  # 3: its NED unit normal
NAV_CONFIG = 13

# scratch: a measurement (H, R, y, z) for _joseph, and its intermediate products
W_H, W_R, W_Y, W_Z = 0, 18, 27, 30  # H (3x6), R (3x3), y (3), z (3)
W_PHT, W_S, W_SINV, W_K, W_DX = 33, 51, 60, 69, 87  # P H^T (6x3), S, S^-1 (3x3), K (6x3), dx (6)
W_A, W_M, W_KR = 93, 129, 165  # I - K H (6x6), (I - K H) P (6x6), K R (6x3)
W_ROT, W_TOP = 183, 192  # the navigation's R_zyx (3x3); the top rows of Phi P or F P (3x6)
WORK = 210

RAD_TO_DEG = 180.0 / math.pi
POSITION_NORM_MIN = 1e-6  # odometry: below it the chassis stands on its nose (no rolling direction)


# -- small pieces ----------------------------------------------------------------------------------


@njit(cache=True)
def _inv_pd(S: np.ndarray, m: int, out: np.ndarray) -> bool:
    """out[:m, :m] = S^-1 (m = 1, 2, 3), by the adjugate; False (out untouched) unless S is positive definite
    (Sylvester: the leading minors positive) with finite entries."""
    if m == 1:
        a = S[0, 0]
        if not (a > 0.0 and math.isfinite(a)):
            return False
        out[0, 0] = 1.0 / a
        return True
    if m == 2:
        a, b, c, d = S[0, 0], S[0, 1], S[1, 0], S[1, 1]
        det = a * d - b * c
        if not (a > 0.0 and det > 0.0 and math.isfinite(det)):
            return False
        k = 1.0 / det
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = d * k, -b * k, -c * k, a * k
        return True
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 0], S[1, 1], S[1, 2]
    g, h, i = S[2, 0], S[2, 1], S[2, 2]
    c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g  # cofactors of the first row
    minor2 = a * e - b * d
    det = a * c00 + b * c01 + c * c02
    if not (a > 0.0 and minor2 > 0.0 and det > 0.0 and math.isfinite(det)):
        return False
    k = 1.0 / det
    out[0, 0], out[0, 1], out[0, 2] = c00 * k, (c * h - b * i) * k, (b * f - c * e) * k
    out[1, 0], out[1, 1], out[1, 2] = c01 * k, (a * i - c * g) * k, (c * d - a * f) * k
    out[2, 0], out[2, 1], out[2, 2] = c02 * k, (b * g - a * h) * k, minor2 * k
    return True


@njit(cache=True)
def _joseph(P: np.ndarray, m: int, gate: float, w: np.ndarray) -> float:
    """The gated Joseph-form update of P (6x6, in place) with the measurement in w: y (m), H (m x 6), R (m x m).

    Returns the NIS; accepted when it is finite and within ``gate``, and then dx = K y is in w[W_DX:] and P is
    (I - K H) P (I - K H)^T + K R K^T. Rejected (NIS = inf) when S is not positive definite.
    """
    H = w[W_H:W_H + 18].reshape((3, 6))
    R = w[W_R:W_R + 9].reshape((3, 3))
    y = w[W_Y:W_Y + 3]
    PHt = w[W_PHT:W_PHT + 18].reshape((6, 3))
    S = w[W_S:W_S + 9].reshape((3, 3))
    Si = w[W_SINV:W_SINV + 9].reshape((3, 3))
    K = w[W_K:W_K + 18].reshape((6, 3))
    dx = w[W_DX:W_DX + 6]
    A = w[W_A:W_A + 36].reshape((6, 6))
    M = w[W_M:W_M + 36].reshape((6, 6))
    KR = w[W_KR:W_KR + 18].reshape((6, 3))
    for i in range(6):  # P H^T
        for j in range(m):
            acc = 0.0
            for k in range(6):
                acc += P[i, k] * H[j, k]
            PHt[i, j] = acc
    for i in range(m):  # S = H P H^T + R
        for j in range(m):
            acc = 0.0
            for k in range(6):
                acc += H[i, k] * PHt[k, j]
            S[i, j] = acc + R[i, j]
    if not _inv_pd(S, m, Si):
        return math.inf
    nis = 0.0  # y^T S^-1 y
    for i in range(m):
        acc = 0.0
        for j in range(m):
            acc += Si[i, j] * y[j]
        nis += y[i] * acc
    if not (nis <= gate):  # a NaN is rejected too
        return nis if math.isfinite(nis) else math.inf
    for i in range(6):  # K = P H^T S^-1, dx = K y
        acc_dx = 0.0
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += PHt[i, k] * Si[k, j]
            K[i, j] = acc
            acc_dx += acc * y[j]
        dx[i] = acc_dx
    for i in range(6):  # A = I - K H
        for j in range(6):
            acc = 0.0
            for k in range(m):
                acc += K[i, k] * H[k, j]
            A[i, j] = (1.0 if i == j else 0.0) - acc
    for i in range(6):  # M = A P
        for j in range(6):
            acc = 0.0
            for k in range(6):
                acc += A[i, k] * P[k, j]
            M[i, j] = acc
    for i in range(6):  # K R
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += K[i, k] * R[k, j]
            KR[i, j] = acc
    for i in range(6):  # P = M A^T + K R K^T
        for j in range(6):
            acc = 0.0
            for k in range(6):
                acc += M[i, k] * A[j, k]
            acc2 = 0.0
            for k in range(m):
                acc2 += KR[i, k] * K[j, k]
            P[i, j] = acc + acc2
    return nis


@njit(cache=True)
def _clear_measurement(w: np.ndarray) -> None:
    for i in range(W_H, W_Z + 3):
        w[i] = 0.0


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


# -- the AHRS --------------------------------------------------------------------------------------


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


# -- the navigation filter -------------------------------------------------------------------------


def nav_config(accel_std: float, heading_sigma_rad: float, gate_1: float, gate_3: float, dvl_sigma: float,
               odometry_sigma: float, constraint_sigma: float, depth_sigma: float, sigma_scale: float,
               hull_normal: np.ndarray | None) -> np.ndarray:
    c = np.zeros(NAV_CONFIG)
    c[NC_ACCEL_VAR], c[NC_HEADING_SIGMA] = accel_std * accel_std, heading_sigma_rad
    c[NC_GATE_1], c[NC_GATE_3] = gate_1, gate_3
    c[NC_DVL_VAR], c[NC_ODOMETRY_VAR] = dvl_sigma ** 2, odometry_sigma ** 2
    c[NC_CONSTRAINT_VAR], c[NC_DEPTH_VAR], c[NC_SIGMA_SCALE] = constraint_sigma ** 2, depth_sigma ** 2, sigma_scale
    if hull_normal is not None:
        c[NC_HAS_HULL] = 1.0
        c[NC_HULL:NC_HULL + 3] = hull_normal
    return c


@njit(cache=True)
def _rotation(phi: float, theta: float, psi: float, r: np.ndarray) -> None:
    """r (3x3) = R_zyx(phi, theta, psi), body to NED."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    r[0, 0], r[0, 1], r[0, 2] = cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st
    r[1, 0], r[1, 1], r[1, 2] = sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf
    r[2, 0], r[2, 1], r[2, 2] = -st, ct * sf, ct * cf


@njit(cache=True)
def _predict(s: np.ndarray, c: np.ndarray, w: np.ndarray, dt: float, r: np.ndarray) -> None:
    """p += R v dt; P <- F P F^T + Q, F = [[I, R dt], [0, I]], Q of the module doc of navigation.py."""
    P = s[N_P:N_P + 36].reshape((6, 6))
    v0, v1, v2 = s[N_X + 3], s[N_X + 4], s[N_X + 5]
    for i in range(3):
        s[N_X + i] += (r[i, 0] * v0 + r[i, 1] * v1 + r[i, 2] * v2) * dt
    # F P: the top rows P_top + G P_bottom, G = R dt
    fp = w[W_TOP:W_TOP + 18].reshape((3, 6))
    for i in range(3):
        g0, g1, g2 = r[i, 0] * dt, r[i, 1] * dt, r[i, 2] * dt
        for j in range(6):
            fp[i, j] = P[i, j] + g0 * P[3, j] + g1 * P[4, j] + g2 * P[5, j]
    # (F P) F^T: column j < 3 gains G's row j against the right half
    for i in range(6):
        if i < 3:
            m0, m1, m2, m3, m4, m5 = fp[i, 0], fp[i, 1], fp[i, 2], fp[i, 3], fp[i, 4], fp[i, 5]
        else:
            m0, m1, m2, m3, m4, m5 = P[i, 0], P[i, 1], P[i, 2], P[i, 3], P[i, 4], P[i, 5]
        P[i, 0] = m0 + (r[0, 0] * dt) * m3 + (r[0, 1] * dt) * m4 + (r[0, 2] * dt) * m5
        P[i, 1] = m1 + (r[1, 0] * dt) * m3 + (r[1, 1] * dt) * m4 + (r[1, 2] * dt) * m5
        P[i, 2] = m2 + (r[2, 0] * dt) * m3 + (r[2, 1] * dt) * m4 + (r[2, 2] * dt) * m5
        P[i, 3], P[i, 4], P[i, 5] = m3, m4, m5
    qa = c[NC_ACCEL_VAR]
    c3, c2, c1 = qa * dt ** 3 / 3.0, qa * dt * dt / 2.0, qa * dt
    k = c[NC_HEADING_SIGMA] * dt  # j = dR/dpsi v s_psi dt, dR/dpsi = S(e_z) R: rows -R_1, R_0, 0
    j0 = -(r[1, 0] * v0 + r[1, 1] * v1 + r[1, 2] * v2) * k
    j1 = (r[0, 0] * v0 + r[0, 1] * v1 + r[0, 2] * v2) * k
    P[0, 0] += c3 + j0 * j0
    P[0, 1] += j0 * j1
    P[1, 0] += j1 * j0
    P[1, 1] += c3 + j1 * j1
    P[2, 2] += c3
    for i in range(3):
        for j in range(3):
            q = c2 * r[i, j]
            P[i, 3 + j] += q
            P[3 + j, i] += q
    P[3, 3] += c1
    P[4, 4] += c1
    P[5, 5] += c1


@njit(cache=True)
def nav_predict(s: np.ndarray, c: np.ndarray, w: np.ndarray, dt: float, phi: float, theta: float,
                psi: float) -> None:
    """The prediction over dt (nothing when dt <= 0) at the attitude (phi, theta, psi)."""
    if dt <= 0.0:
        return
    r = w[W_ROT:W_ROT + 9].reshape((3, 3))
    _rotation(phi, theta, psi, r)
    _predict(s, c, w, dt, r)


@njit(cache=True)
def _nav_correct(s: np.ndarray, w: np.ndarray, m: int, gate: float) -> bool:
    """The gated update with z, H, R in w: y = z - H X; on acceptance X += K y."""
    for i in range(m):
        acc = 0.0
        for k in range(6):
            acc += w[W_H + 6 * i + k] * s[N_X + k]
        w[W_Y + i] = w[W_Z + i] - acc
    nis = _joseph(s[N_P:N_P + 36].reshape((6, 6)), m, gate, w)
    if not (nis <= gate):
        return False
    for i in range(6):
        s[N_X + i] += w[W_DX + i]
    return True


@njit(cache=True)
def nav_update(s: np.ndarray, w: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray, gate: float) -> bool:
    """A measurement z = H X + noise(R) of m <= 3 dimensions; False when the gate rejects it."""
    m = z.shape[0]
    _clear_measurement(w)
    for i in range(m):
        w[W_Z + i] = z[i]
        for k in range(6):
            w[W_H + 6 * i + k] = H[i, k]
        for k in range(m):
            w[W_R + 3 * i + k] = R[i, k]
    return _nav_correct(s, w, m, gate)


@njit(cache=True)
def nav_tick(s: np.ndarray, c: np.ndarray, w: np.ndarray, dt: float, phi: float, theta: float, psi: float,
             has_velocity: bool, u: float, v: float, wz: float, c_velocity: float,
             has_odometry: bool, speed: float, c_odometry: float,
             has_depth: bool, depth: float, latency: float, c_depth: float):
    """One tick of the Navigation agent: predict over dt (when > 0), then the velocity, odometry and depth
    given (each with its producer's confidence; the depth moved over its ``latency`` along the predicted
    vertical speed). Returns (x, y, z, u, v, w, sigma_x, sigma_y, sigma_z, confidence, rejected)."""
    r = w[W_ROT:W_ROT + 9].reshape((3, 3))
    _rotation(phi, theta, psi, r)
    if dt > 0.0:
        _predict(s, c, w, dt, r)
    rejected = 0
    gate1, gate3 = c[NC_GATE_1], c[NC_GATE_3]
    if has_velocity:  # (u, v, w), H = [0, I], R = s_dvl^2 / c I
        _clear_measurement(w)
        w[W_Z], w[W_Z + 1], w[W_Z + 2] = u, v, wz
        w[W_H + 3], w[W_H + 10], w[W_H + 17] = 1.0, 1.0, 1.0
        var = c[NC_DVL_VAR] / c_velocity
        w[W_R], w[W_R + 4], w[W_R + 8] = var, var, var
        if not _nav_correct(s, w, 3, gate3):
            rejected += 1
    if has_odometry:  # speed t_b, H = [0, I], R = t t^T s_o^2 / c + (I - t t^T) s_c^2
        t0, t1, t2 = 1.0, 0.0, 0.0
        if c[NC_HAS_HULL] != 0.0:
            n0, n1, n2 = c[NC_HULL], c[NC_HULL + 1], c[NC_HULL + 2]
            x0, x1, x2 = r[0, 0], r[1, 0], r[2, 0]
            d = x0 * n0 + x1 * n1 + x2 * n2
            a0, a1, a2 = x0 - d * n0, x1 - d * n1, x2 - d * n2
            norm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            if norm >= POSITION_NORM_MIN:
                a0, a1, a2 = a0 / norm, a1 / norm, a2 / norm
                t0 = r[0, 0] * a0 + r[1, 0] * a1 + r[2, 0] * a2
                t1 = r[0, 1] * a0 + r[1, 1] * a1 + r[2, 1] * a2
                t2 = r[0, 2] * a0 + r[1, 2] * a1 + r[2, 2] * a2
        _clear_measurement(w)
        w[W_Z], w[W_Z + 1], w[W_Z + 2] = speed * t0, speed * t1, speed * t2
        w[W_H + 3], w[W_H + 10], w[W_H + 17] = 1.0, 1.0, 1.0
        along, across = c[NC_ODOMETRY_VAR] / c_odometry, c[NC_CONSTRAINT_VAR]
        t = (t0, t1, t2)
        for i in range(3):
            for j in range(3):
                tt = t[i] * t[j]
                w[W_R + 3 * i + j] = tt * along + ((1.0 if i == j else 0.0) - tt) * across
        if not _nav_correct(s, w, 3, gate3):
            rejected += 1
    if has_depth:  # z + latency z_dot, H = (0, 0, 1, 0, 0, 0)
        z_dot = r[2, 0] * s[N_X + 3] + r[2, 1] * s[N_X + 4] + r[2, 2] * s[N_X + 5]
        _clear_measurement(w)
        w[W_Z] = depth + (latency if latency > 0.0 else 0.0) * z_dot
        w[W_H + 2] = 1.0
        w[W_R] = c[NC_DEPTH_VAR] / c_depth
        if not _nav_correct(s, w, 1, gate1):
            rejected += 1
    pxx, pyy, pzz = s[N_P], s[N_P + 7], s[N_P + 14]
    sx = math.sqrt(pxx) if pxx > 0.0 else 0.0
    sy = math.sqrt(pyy) if pyy > 0.0 else 0.0
    sz = math.sqrt(pzz) if pzz > 0.0 else 0.0
    confidence = 1.0 / (1.0 + math.hypot(sx, sy) / c[NC_SIGMA_SCALE])
    return (s[N_X], s[N_X + 1], s[N_X + 2], s[N_X + 3], s[N_X + 4], s[N_X + 5], sx, sy, sz, confidence,
            rejected)
