"""Rigid-body kinematics and kinetics kernels (compiled with numba): a public submodule, ``eaauvs.kinematics``.

Not re-exported from ``eaauvs`` (importing this module loads numba): a vehicle
imports it where it needs the kernels, as the built-in plants and sensors do.
The hub's own kernels are at the end (:func:`hub_derivative`,
:func:`relative_velocity`, :func:`normalise_quaternion`, and :func:`rk4_for`,
the hub's Runge-Kutta step compiled for a vehicle's own derivative): what
:class:`eaauvs.RigidBody` calls, and what a vehicle that compiles its whole
tick in numba calls from its own kernel. C(nu) nu is one function,
:func:`coriolis_times`, which the hub and every vehicle kernel call.
:data:`njit` is numba's, exported for the built-in kernel modules: importing
this module first installs :mod:`eaauvs._numba_cache`'s cache locator, so a
kernel's cache is compiled again after an edit to a law it calls in another
file.

SNAME notation, NED inertial frame, body frame x forward, y starboard, z
down. The attitude is a unit quaternion q = (q0, q1, q2, q3) (scalar first)
rotating body vectors into NED, so the Euler-angle singularity at theta =
+-pi/2 never arises inside the plant; Euler angles (ZYX) are computed only
for output. Equation numbers refer to Fossen (2021), *Handbook of Marine
Craft Hydrodynamics and Motion Control*, 2nd ed.

Every function is pure: it never mutates its inputs.
"""

from __future__ import annotations

import math

import numpy as np

from ._numba_cache import njit  # numba's, with the project's cache locator installed first
from ._rigid_body import rk4_stages

__all__ = [
    "skew", "quat_to_rotation", "quat_to_euler", "quat_to_euler_floats", "euler_to_quat", "quat_derivative", "mass_matrix_rb",
    "coriolis_times", "coriolis_rb_times", "coriolis_added_times", "euler_rate_matrix", "hub_derivative",
    "relative_velocity", "normalise_quaternion", "rk4_for", "njit",
]


@njit(cache=True)
def skew(a: np.ndarray) -> np.ndarray:
    """S(a) with S(a) b = a x b (Fossen eq. 2.10)."""
    s = np.zeros((3, 3))
    s[0, 1] = -a[2]
    s[0, 2] = a[1]
    s[1, 0] = a[2]
    s[1, 2] = -a[0]
    s[2, 0] = -a[1]
    s[2, 1] = a[0]
    return s


@njit(cache=True)
def quat_to_rotation(q: np.ndarray) -> np.ndarray:
    """R(q), body to NED (Fossen eq. 2.72)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    r = np.empty((3, 3))
    r[0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    r[0, 1] = 2.0 * (q1 * q2 - q3 * q0)
    r[0, 2] = 2.0 * (q1 * q3 + q2 * q0)
    r[1, 0] = 2.0 * (q1 * q2 + q3 * q0)
    r[1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    r[1, 2] = 2.0 * (q2 * q3 - q1 * q0)
    r[2, 0] = 2.0 * (q1 * q3 - q2 * q0)
    r[2, 1] = 2.0 * (q2 * q3 + q1 * q0)
    r[2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    return r


@njit(cache=True)
def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """(phi, theta, psi), ZYX, from a unit quaternion (Fossen eq. 2.83-2.85)."""
    r = quat_to_rotation(q)
    phi = math.atan2(r[2, 1], r[2, 2])
    s = -r[2, 0]
    s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
    theta = math.asin(s)
    psi = math.atan2(r[1, 0], r[0, 0])
    return np.array((phi, theta, psi))


def quat_to_euler_floats(q0: float, q1: float, q2: float, q3: float) -> tuple[float, float, float]:
    """(phi, theta, psi) rad of the unit quaternion q, as :func:`quat_to_euler` computes them.

    The same operations in the same order (the entries of ``quat_to_rotation`` it reads, atan2, the clamp,
    asin; compiled code without fast-math neither fuses nor reorders them, and calls the same libm), so the
    same angles exactly, in floats and without the cost of a compiled call on an array slice.
    """
    r21 = 2.0 * (q2 * q3 + q1 * q0)
    r22 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    s = -(2.0 * (q1 * q3 - q2 * q0))  # -r20
    s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
    r10 = 2.0 * (q1 * q2 + q3 * q0)
    r00 = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    return math.atan2(r21, r22), math.asin(s), math.atan2(r10, r00)


@njit(cache=True)
def euler_to_quat(phi: float, theta: float, psi: float) -> np.ndarray:
    """The unit quaternion of the ZYX Euler angles (Fossen eq. 2.93)."""
    cp, sp = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array((cy * ct * cp + sy * st * sp, cy * ct * sp - sy * st * cp,
                     cy * st * cp + sy * ct * sp, sy * ct * cp - cy * st * sp))


@njit(cache=True)
def quat_derivative(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """q_dot = T(q) w (Fossen eq. 2.78), w = (p, q, r) in the body frame."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    p, qq, r = w[0], w[1], w[2]
    return 0.5 * np.array((-q1 * p - q2 * qq - q3 * r, q0 * p - q3 * qq + q2 * r,
                           q3 * p + q0 * qq - q1 * r, -q2 * p + q1 * qq + q0 * r))


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """T(Theta) of eta2_dot = T nu2 (seed 001 Jc2, Fossen eq. 2.41); singular at theta = +-pi/2."""
    if abs(math.cos(theta)) < 1e-9:
        raise ValueError("the Euler-rate transform is singular at theta = +-90 deg; use the quaternion")
    cf, sf, ct, tt = math.cos(phi), math.sin(phi), math.cos(theta), math.tan(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


@njit(cache=True)
def _mass_matrix_about_origin(m: float, r_g: np.ndarray, i_o: np.ndarray) -> np.ndarray:
    """[[m I, -m S(r_g)], [m S(r_g), I_o]] with I_o the inertia about the origin (Fossen eq. 3.44)."""
    s = skew(r_g)
    mrb = np.zeros((6, 6))
    for i in range(3):
        mrb[i, i] = m
    mrb[0:3, 3:6] = -m * s
    mrb[3:6, 0:3] = m * s
    mrb[3:6, 3:6] = i_o
    return mrb


@njit(cache=True)
def mass_matrix_rb(m: float, r_g: np.ndarray, i_g: np.ndarray) -> np.ndarray:
    """M_RB about the origin CO, with the CG at r_g and inertia i_g about the CG (Fossen eq. 3.44).

    M_RB = [[m I, -m S(r_g)], [m S(r_g), I_o]],  I_o = I_g - m S(r_g)^2 (parallel axes).
    """
    s = skew(r_g)
    return _mass_matrix_about_origin(m, r_g, i_g - m * (s @ s))


@njit(cache=True)
def coriolis_times(mm: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(nu) nu of a 6x6 mass matrix ``mm`` (M_RB, M_A or their sum: C is linear in it), Kirchhoff's form.

    With a = mm nu = (a1, a2): C(nu) nu = [w x a1, w x a2 + v x a1] (Fossen 2021, eq. 3.63 for M_RB,
    eq. 6.43 for M_A). Written out (no slicing of ``mm``, no BLAS call on a 6-vector).
    """
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    a = np.empty(6)
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += mm[i, j] * nu[j]
        a[i] = s
    out = np.empty(6)
    out[0] = q * a[2] - r * a[1]
    out[1] = r * a[0] - p * a[2]
    out[2] = p * a[1] - q * a[0]
    out[3] = (q * a[5] - r * a[4]) + (v * a[2] - w * a[1])
    out[4] = (r * a[3] - p * a[5]) + (w * a[0] - u * a[2])
    out[5] = (p * a[4] - q * a[3]) + (u * a[1] - v * a[0])
    return out


@njit(cache=True)
def coriolis_rb_times(m: float, r_g: np.ndarray, i_o: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C_RB(nu) nu of the rigid body (Fossen eq. 3.63): :func:`coriolis_times` of M_RB, ``i_o`` about the origin."""
    return coriolis_times(_mass_matrix_about_origin(m, r_g, i_o), nu)


@njit(cache=True)
def coriolis_added_times(ma: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C_A(nu) nu for a general symmetric added-mass matrix (Fossen eq. 6.43): :func:`coriolis_times` of M_A.

    C_A = [[0, -S(A11 v + A12 w)], [-S(A11 v + A12 w), -S(A21 v + A22 w)]].
    """
    return coriolis_times(np.ascontiguousarray(ma), nu)


# -- the rigid-body hub's kernels (eaauvs.RigidBody calls them; a fused vehicle kernel may too) --------

@njit(cache=True)
def hub_derivative(minv: np.ndarray, mm: np.ndarray, x: np.ndarray, r: np.ndarray, nu_r: np.ndarray,
                   tau: np.ndarray) -> np.ndarray:
    """x_dot of the 13-state x under the summed generalised force tau (eq. 10.137 and the kinematics).

    ``mm`` is M = M_RB + M_A and ``minv`` its inverse (:class:`eaauvs.RigidBody` ``M``, ``M_inv``); ``r``,
    ``nu_r`` are :func:`relative_velocity` of x. C_RB(nu_r) nu_r + C_A(nu_r) nu_r is
    :func:`coriolis_times` of M.
    """
    c = coriolis_times(mm, nu_r)
    for i in range(6):
        c[i] = tau[i] - c[i]
    dx = np.empty(13)
    for i in range(6):  # M^-1 (tau - C nu_r), summed left to right (no BLAS call: it costs more than the sum)
        s = 0.0
        for j in range(6):
            s += minv[i, j] * c[j]
        dx[7 + i] = s
    # nu_c_dot for a current constant in NED: d/dt (R^T v_c) = -S(w) R^T v_c = v_c,b x w
    wa, wb, wc = x[10], x[11], x[12]
    vc0, vc1, vc2 = x[7] - nu_r[0], x[8] - nu_r[1], x[9] - nu_r[2]
    dx[7] += vc1 * wc - vc2 * wb
    dx[8] += vc2 * wa - vc0 * wc
    dx[9] += vc0 * wb - vc1 * wa
    for i in range(3):
        dx[i] = r[i, 0] * x[7] + r[i, 1] * x[8] + r[i, 2] * x[9]
    q0, q1, q2, q3 = x[3], x[4], x[5], x[6]
    dx[3] = 0.5 * (-q1 * wa - q2 * wb - q3 * wc)
    dx[4] = 0.5 * (q0 * wa - q3 * wb + q2 * wc)
    dx[5] = 0.5 * (q3 * wa + q0 * wb - q1 * wc)
    dx[6] = 0.5 * (-q2 * wa + q1 * wb + q0 * wc)
    return dx


@njit(cache=True)
def relative_velocity(x: np.ndarray, current_ned: np.ndarray) -> tuple:
    """(R(q), nu_r) of the 13-state x: body to NED, and the velocity relative to the water (nu - R^T v_c)."""
    r = quat_to_rotation(x[3:7])
    nu_r = x[7:13].copy()
    c0, c1, c2 = current_ned[0], current_ned[1], current_ned[2]
    for i in range(3):  # R^T v_c
        nu_r[i] -= r[0, i] * c0 + r[1, i] * c1 + r[2, i] * c2
    return r, nu_r


@njit(cache=True)
def normalise_quaternion(x: np.ndarray) -> np.ndarray:
    """A copy of the 13-state x with its quaternion (x[3:7]) scaled to unit norm."""
    y = x.copy()
    n = math.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2 + y[6] ** 2)
    for i in range(3, 7):
        y[i] /= n
    return y


def rk4_for(derivative):
    """The hub's classical Runge-Kutta step (:func:`eaauvs.rk4_increment`'s), compiled for ``derivative``.

    ``derivative(x, stage, args)`` is a numba function giving x_dot at the stage's time: ``stage`` 0 at the
    step's start t, 1 at t + h/2, 2 at t + h (a vehicle passes, in ``args``, what it evaluated at those
    times: the currents, a disturbance). The step returned, ``step(x, h, args)``, is x after one step (no
    renormalisation). Build it once, at a module's top level, and call it from that module's own compiled
    kernels (``cache=True``): numba caches it inside them. It keeps no cache of its own (a closure's would
    gain an entry at every compilation, under a key no later run finds).
    """
    return njit(rk4_stages(derivative))
