"""The navigation EKF as numba kernels: one navigation tick (:func:`nav_tick`) is one compiled call.

The equations are those of :mod:`agents.perception.navigation`'s module doc. The filter keeps its state in
one float64 vector (:data:`NAV_STATE_LAYOUT`: X = (x, y, z, u, v, w); P, 6x6), its constant parameters in a
second (:data:`NAV_CONFIG_LAYOUT`, filled by :func:`nav_config`) and its scratch space in the work vector of
:mod:`.layout`. Corrections are the gated update of :mod:`.update`.
"""

from __future__ import annotations

import math

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from .layout import W_DX, W_H, W_R, W_ROT, W_TOP, W_Y, W_Z, Layout
from .update import _clear_measurement, _joseph

__all__ = ["NAV_CONFIG", "NAV_CONFIG_LAYOUT", "NAV_STATE", "NAV_STATE_LAYOUT", "nav_config", "nav_predict",
           "nav_tick", "nav_update"]

# -- layouts ---------------------------------------------------------------------------------------

# the navigation filter's state
NAV_STATE_LAYOUT = Layout(
    ("N_X", 6),  # X = (x, y, z, u, v, w)
    ("N_P", 36),  # P (6x6)
)
N_X, N_P = NAV_STATE_LAYOUT.offsets
NAV_STATE = NAV_STATE_LAYOUT.size

# its parameters
NAV_CONFIG_LAYOUT = Layout(
    ("NC_ACCEL_VAR", 1),  # accel_std^2
    ("NC_HEADING_SIGMA", 1),  # rad
    ("NC_GATE_1", 1),  # the chi-square gates for 1 and 3 dof
    ("NC_GATE_3", 1),
    ("NC_DVL_VAR", 1),  # m^2/s^2 at confidence 1
    ("NC_ODOMETRY_VAR", 1),
    ("NC_CONSTRAINT_VAR", 1),
    ("NC_DEPTH_VAR", 1),  # m^2 at confidence 1
    ("NC_SIGMA_SCALE", 1),  # m
    ("NC_HAS_HULL", 1),  # 1.0 when a hull normal is given
    ("NC_HULL", 3),  # its NED unit normal
)
(NC_ACCEL_VAR, NC_HEADING_SIGMA, NC_GATE_1, NC_GATE_3, NC_DVL_VAR, NC_ODOMETRY_VAR, NC_CONSTRAINT_VAR, NC_DEPTH_VAR,
 NC_SIGMA_SCALE, NC_HAS_HULL, NC_HULL) = NAV_CONFIG_LAYOUT.offsets
NAV_CONFIG = NAV_CONFIG_LAYOUT.size

POSITION_NORM_MIN = 1e-6  # odometry: below it the chassis stands on its nose (no rolling direction)


# -- the filter ------------------------------------------------------------------------------------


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
