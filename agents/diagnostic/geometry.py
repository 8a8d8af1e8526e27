"""The rotations the diagnostic agent's checks need: quaternions of Euler angles, the rotation between two
attitudes, the noise of a rotation from noisy Euler angles, rotation matrices of quaternions, and a camera's
mount from its optical axis."""

from __future__ import annotations

import math
from typing import Iterable

__all__ = ["Vec3", "quat_zyx", "rotation_between", "body_attitude_noise", "rotation_from_quaternion", "unit",
           "quaternion_of_axis"]

Vec3 = tuple[float, float, float]


def quat_zyx(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """The body-to-NED quaternion (w, x, y, z) of ZYX Euler angles: q_z(psi) q_y(theta) q_x(phi)."""
    cf, sf = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (cp * ct * cf + sp * st * sf, cp * ct * sf - sp * st * cf,
            cp * st * cf + sp * ct * sf, sp * ct * cf - cp * st * sf)


def rotation_between(q0: tuple[float, float, float, float], q1: tuple[float, float, float, float]) -> Vec3:
    """The rotation vector (body frame of q0, rad) that takes attitude q0 to q1: 2 atan2(|v|, w) v / |v| of
    q0^-1 q1."""
    w0, x0, y0, z0 = q0
    w1, x1, y1, z1 = q1
    w = w0 * w1 + x0 * x1 + y0 * y1 + z0 * z1
    x = w0 * x1 - x0 * w1 - y0 * z1 + z0 * y1
    y = w0 * y1 + x0 * z1 - y0 * w1 - z0 * x1
    z = w0 * z1 - x0 * y1 + y0 * x1 - z0 * w1
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    scale = 2.0 * math.atan2(n, w) / n
    return (scale * x, scale * y, scale * z)


def body_attitude_noise(phi: float, theta: float, s_att: float, s_head: float) -> Vec3:
    """Per body axis, the sigma of the rotation that white Euler-angle noise (s_att on phi and theta, s_head on
    psi) makes: the inverse of Fossen's T(Theta), omega_b = (dphi - s_theta dpsi, c_phi dtheta + c_theta s_phi
    dpsi, -s_phi dtheta + c_theta c_phi dpsi)."""
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return (math.hypot(s_att, st * s_head), math.hypot(cf * s_att, ct * sf * s_head),
            math.hypot(sf * s_att, ct * cf * s_head))



def rotation_from_quaternion(q: Iterable[float]) -> tuple[tuple[float, float, float], ...]:
    """The rotation matrix (rows) of a unit quaternion (w, x, y, z), scalar first."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / n, x / n, y / n, z / n
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def unit(v: Vec3) -> Vec3:
    n = math.sqrt(sum(c * c for c in v))
    return (v[0] / n, v[1] / n, v[2] / n)


def quaternion_of_axis(axis: Vec3) -> tuple[float, float, float, float]:
    """A camera-to-body quaternion with its optical axis (camera z) along ``axis``: the rotation taking z to it."""
    a = unit(axis)
    dot = a[2]
    if dot < -1.0 + 1e-9:
        return (0.0, 1.0, 0.0, 0.0)
    w, x, y = 1.0 + dot, -a[1], a[0]  # q = (1 + z.a, z x a), normalised by rotation_from_quaternion
    return (w, x, y, 0.0)


