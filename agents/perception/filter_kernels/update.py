"""The gated Joseph-form measurement update both filters correct with, and the inverse it takes.

The measurement is in the work vector (:data:`.layout.WORK_LAYOUT`): y (m), H (m x 6), R (m x m), m <= 3.
S = H P H^T + R, NIS = y^T S^-1 y, rejected when NIS > gate. S (1x1 or 3x3 here) is inverted explicitly by
its adjugate. S is positive definite whenever P is positive semi-definite and R positive definite; an S
that is not (Sylvester's criterion fails, or an entry is not finite: a covariance gone wrong) rejects the
measurement with NIS = inf, as a measurement beyond the gate.
"""

from __future__ import annotations

import math

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from .layout import W_A, W_DX, W_H, W_K, W_KR, W_M, W_PHT, W_R, W_S, W_SINV, W_Y, W_Z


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

