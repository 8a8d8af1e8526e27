"""The Searazor's magnetic wheels (seed 000, "Wheels", Figures 7-8).

One :class:`MagneticWheel` per side, its axle centre at body ``(0, +-W/2, z_axle)``,
the wheel plane normal to body y. The paper's bond graph: the motor torque
drives the wheel (MSe), a transformer of ratio r turns it into the tractive
force F_x; the rubber tyre is a spring-damper between chassis and terrain; the
lateral friction is Coulomb with the threshold set by the normal force F_z.

Contact geometry (every quantity from the state, pure):
    n_in   hull normal pointing into the hull, body frame (from ``env.hull.normal``)
    r_c    contact point: axle centre + r * (n_in projected on the wheel plane)
    delta  tyre deflection = -env.hull.distance(r_c in NED)  (> 0: in contact)
    t, l   rolling direction e_y x n_in and lateral direction n_in x t, in the hull plane

Forces at r_c, all into the hub (the wheel's mass is lumped with the chassis):
    N   = max(0, k_n delta + c_n delta_dot)              tyre, only while delta > 0
    F_m = F_adh                     if delta >= 0        magnetic adhesion, towards the hull;
          F_adh exp(delta / lambda) if delta < 0         ASSUMED law: exponential fall-off over
                                                         lambda (~1.5 mm) of extra air gap
    F_x = (tau_m - b omega_rel) / r                      traction of the massless wheel (TF r)
    F_y = -(k_t s_y + c_t v_y)                           stiff regularised Coulomb stick
    |(F_x, F_y)| <= mu N                                 friction circle (Coulomb threshold): a driven
                                                         wheel's lateral grip comes first, traction gets
                                                         sqrt((mu N)^2 - F_y^2); a braked wheel caps the
                                                         shear-force vector

The lateral stick is an elasto-plastic spring: s_y is the tyre's lateral shear,
integrated from the contact point's motion; once k_t |s_y| would exceed mu N the
anchor slides (s_y is clamped), so below the threshold there is no slip beyond
the shear mu N / k_t, above it the wheel slides at the Coulomb force. Traction's
moment about the axle, r F_x, is the motor's reaction torque on the chassis,
so driving forward pitches the chassis nose off the surface.

Wheel spin (internal state, ``advance``): positive when rolling the vehicle
forward (+x). While the tyre sticks, the massless wheel rolls without slip and
its speed relative to the chassis is omega_rel = v_x / r (v_x the chassis
contact-point velocity along t, so a chassis pitching about a still wheel reads
q). When the demanded traction exceeds the friction left over, the wheel
slips and spins up with I_w omega_dot = tau_m - r mu N sgn - b omega until its
rim speed meets the ground speed; off the hull it spins freely.

``brake=True`` holds the wheel to the chassis (a locked wheel): omega_rel = 0 and
the longitudinal shear s_x becomes a stick spring like the lateral one.

The shears and the slip flag are re-based once per step in ``advance``; within a
step, ``force`` measures the contact point's displacement since the step started
from the state itself, so every Runge-Kutta stage sees a consistent spring.

Kernels. Each law is one compiled function, which ``force`` and ``advance``
call and so does the fused path: :func:`_geometry` (the contact geometry at
the hull's normal), :func:`_wheel` (the forces, from the hull's distance) and
:func:`_advance_wheel` (the spin, the shears, the anchors). Each wheel keeps
its spin, slip and contact state in one float vector ``ws`` (the attributes
``angle``, ``speed``, ``slipping``, ``s_y``, ``r_cp0``, ... read and write it;
the arrays are views), its coefficients in ``wc`` (read once, at
construction) and its last contact evaluation in a work vector ``e``. The
composed path asks any hull for its normal and distance in Python; on a flat
plate (:class:`eaauvs.PlateHull`) :func:`_contact` computes them in the
kernel, and :func:`pair_force` and :func:`pair_advance` evaluate both wheels
in one compiled call, so that :class:`vehicles.searazor.SearazorBody` runs a
whole Runge-Kutta step in one compiled call; ``tests/test_searazor_fused.py``
checks the two paths against each other.
"""

from __future__ import annotations

import math

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from eaauvs import Contributor, Environment, PlantState, PlateHull

__all__ = ["MagneticWheel", "WheelPair", "surface_heading", "pair_force", "pair_advance", "WS_SIZE",
           "WC_SIZE"]

_DIAG = 9  # delta, N, F_m, F_x, F_y, v_x, F_x demanded (drive), friction cap, contact 0/1

# A wheel's state vector ``ws``: spin angle and speed, slip flag and sign, the shears, primed (anchors set),
# the step's contact anchors (body r_cp0, NED p_cp0, NED lateral l0 and rolling t0 directions), the last
# diagnostics and the last generalised force.
WS_ANGLE, WS_SPEED, WS_SLIPPING, WS_SLIP_SIGN, WS_SY, WS_SX, WS_PRIMED = range(7)
WS_RCP0, WS_PCP0, WS_L0, WS_T0, WS_DIAG, WS_TAU = 7, 10, 13, 16, 19, 28
WS_SIZE = WS_TAU + 6
# Its coefficients ``wc``: axle centre (body), r, k_n, c_n, F_adh, lambda, mu, k_t, c_t, brake 0/1, b, I_w.
WC_RW, WC_RADIUS, WC_KN, WC_CN, WC_ADH, WC_GAP, WC_MU, WC_KT, WC_CT, WC_BRAKE, WC_B, WC_INERTIA = (
    0, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13)
WC_SIZE = 14
# A plate hull for the kernels: outward normal (3) then the origin (3), NED.
# A wheel's work vector ``e``, what one evaluation of the contact gives: tau (6), diag (9), r_c (body), p_c
# (NED), the rolling and lateral directions t and lat (body), the shears s_y and s_x, the inward normal n_in
# (body), the contact point's velocity v_c (body) and R r_c.
_E_TAU, _E_DIAG, _E_RC, _E_PC, _E_T, _E_L, _E_SY, _E_SX, _E_N, _E_VC, _E_RRC = (
    0, 6, 15, 18, 21, 24, 27, 28, 29, 32, 35)
WORK_SIZE = 38


@njit(cache=True, inline="always")
def _geometry(x: np.ndarray, r: np.ndarray, n_out: np.ndarray, wc: np.ndarray, e: np.ndarray) -> None:
    """The contact geometry into ``e``: contact point (body and NED), inward normal, rolling and lateral
    directions, the contact point's velocity, for the hull's outward normal ``n_out`` (NED) at the wheel."""
    n0, n1, n2 = n_out[0], n_out[1], n_out[2]
    a = -(r[0, 0] * n0 + r[1, 0] * n1 + r[2, 0] * n2)  # n_in = -(R^T n_out)
    b = -(r[0, 1] * n0 + r[1, 1] * n1 + r[2, 1] * n2)
    c = -(r[0, 2] * n0 + r[1, 2] * n1 + r[2, 2] * n2)
    h = math.sqrt(a * a + c * c)  # |n_in projected on the wheel plane|
    if h < 1e-9:  # hull normal along the axle: no meaningful contact, keep the body-z point
        d0, d2 = 0.0, 1.0
        t0, t2 = 1.0, 0.0
    else:
        d0, d2 = a / h, c / h
        t0, t2 = c / h, -a / h  # t = e_y x n_in, normalised (t1 = 0)
    radius = wc[WC_RADIUS]
    rc0 = wc[WC_RW] + radius * d0  # r_c = r_w + r d
    rc1 = wc[WC_RW + 1]
    rc2 = wc[WC_RW + 2] + radius * d2
    u, v, w, p, q, rr = x[7], x[8], x[9], x[10], x[11], x[12]
    e[_E_RC], e[_E_RC + 1], e[_E_RC + 2] = rc0, rc1, rc2
    e[_E_N], e[_E_N + 1], e[_E_N + 2] = a, b, c
    e[_E_T], e[_E_T + 1], e[_E_T + 2] = t0, 0.0, t2
    e[_E_L], e[_E_L + 1], e[_E_L + 2] = b * t2, c * t0 - a * t2, -b * t0  # lat = n_in x t
    e[_E_VC] = u + (q * rc2 - rr * rc1)  # v_c = v + w x r_c
    e[_E_VC + 1] = v + (rr * rc0 - p * rc2)
    e[_E_VC + 2] = w + (p * rc1 - q * rc0)
    for i in range(3):  # R r_c, then p_c = p + R r_c
        s = r[i, 0] * rc0 + r[i, 1] * rc1 + r[i, 2] * rc2
        e[_E_RRC + i] = s
        e[_E_PC + i] = x[i] + s


@njit(cache=True, inline="always")
def _wheel(x: np.ndarray, r: np.ndarray, distance: float, wc: np.ndarray, ws: np.ndarray, torque: float,
           e: np.ndarray) -> None:
    """The wheel's body-frame generalised force, its shears and diagnostics into ``e``, from the geometry
    :func:`_geometry` left there, the hull's signed ``distance`` from the contact point, the coefficients
    ``wc`` and the wheel's state ``ws`` (read only)."""
    a, b, c = e[_E_N], e[_E_N + 1], e[_E_N + 2]
    t0, t2 = e[_E_T], e[_E_T + 2]
    l0, l1, l2 = e[_E_L], e[_E_L + 1], e[_E_L + 2]
    vc0, vc1, vc2 = e[_E_VC], e[_E_VC + 1], e[_E_VC + 2]
    rc0, rc1, rc2 = e[_E_RC], e[_E_RC + 1], e[_E_RC + 2]
    radius = wc[WC_RADIUS]
    delta = -distance
    n_force = 0.0
    f_x = 0.0
    f_y = 0.0
    s_y = 0.0
    s_x = 0.0
    demanded = 0.0
    cap = 0.0
    contact = 0.0
    v_x = vc0 * t0 + vc2 * t2
    if delta > 0.0:
        rate = vc0 * a + vc1 * b + vc2 * c
        n_force = max(0.0, wc[WC_KN] * delta + wc[WC_CN] * rate)
        f_m = wc[WC_ADH]
        cap = wc[WC_MU] * n_force
        if ws[WS_PRIMED] > 0.0:  # the step's contact point: R r_cp0 + p, against p_cp0
            a0, a1, a2 = ws[WS_RCP0], ws[WS_RCP0 + 1], ws[WS_RCP0 + 2]
            ra0 = r[0, 0] * a0 + r[0, 1] * a1 + r[0, 2] * a2
            ra1 = r[1, 0] * a0 + r[1, 1] * a1 + r[1, 2] * a2
            ra2 = r[2, 0] * a0 + r[2, 1] * a1 + r[2, 2] * a2
            q0, q1, q2 = ws[WS_PCP0], ws[WS_PCP0 + 1], ws[WS_PCP0 + 2]
        else:  # not primed: the anchors are the contact point itself
            ra0, ra1, ra2 = e[_E_RRC], e[_E_RRC + 1], e[_E_RRC + 2]
            q0, q1, q2 = e[_E_PC], e[_E_PC + 1], e[_E_PC + 2]
        m0 = x[0] + ra0 - q0  # NED motion of the step's contact point
        m1 = x[1] + ra1 - q1
        m2 = x[2] + ra2 - q2
        s_y = ws[WS_SY] + m0 * ws[WS_L0] + m1 * ws[WS_L0 + 1] + m2 * ws[WS_L0 + 2]
        v_y = vc0 * l0 + vc1 * l1 + vc2 * l2
        k_t, c_t = wc[WC_KT], wc[WC_CT]
        f_y = -(k_t * s_y + c_t * v_y)
        if wc[WC_BRAKE] > 0.0:  # both directions are shear springs: cap the shear force vector
            s_x = ws[WS_SX] + m0 * ws[WS_T0] + m1 * ws[WS_T0 + 1] + m2 * ws[WS_T0 + 2]
            f_x = -(k_t * s_x + c_t * v_x)
            demanded = f_x
            mag = math.sqrt(f_x * f_x + f_y * f_y)
            if mag > cap:
                scale = cap / mag if mag > 0.0 else 0.0
                f_x *= scale
                f_y *= scale
        else:  # lateral grip first, traction from what the friction circle leaves
            f_y = min(cap, max(-cap, f_y))
            spare = math.sqrt(max(0.0, cap * cap - f_y * f_y))
            demanded = (torque - wc[WC_B] * v_x / radius) / radius
            f_x = spare * ws[WS_SLIP_SIGN] if ws[WS_SLIPPING] > 0.0 else min(spare, max(-spare, demanded))
        contact = 1.0
    else:
        f_m = wc[WC_ADH] * math.exp(delta / wc[WC_GAP])
    fn = f_m - n_force
    f0 = fn * a + f_x * t0 + f_y * l0  # f = (F_m - N) n_in + F_x t + F_y lat
    f1 = fn * b + f_y * l1
    f2 = fn * c + f_x * t2 + f_y * l2
    e[0], e[1], e[2] = f0, f1, f2
    e[3] = rc1 * f2 - rc2 * f1  # r_c x f
    e[4] = rc2 * f0 - rc0 * f2
    e[5] = rc0 * f1 - rc1 * f0
    d = _E_DIAG
    e[d], e[d + 1], e[d + 2], e[d + 3], e[d + 4] = delta, n_force, f_m, f_x, f_y
    e[d + 5], e[d + 6], e[d + 7], e[d + 8] = v_x, demanded, cap, contact
    e[_E_SY] = s_y  # the shears this evaluation measured (for advance)
    e[_E_SX] = s_x


@njit(cache=True, inline="always")
def _contact(x: np.ndarray, r: np.ndarray, plate: np.ndarray, wc: np.ndarray, ws: np.ndarray, torque: float,
             e: np.ndarray) -> None:
    """One wheel on a plate hull: :func:`_geometry`, the plate's distance (:meth:`PlateHull.distance`), then
    :func:`_wheel`, into the work vector ``e``."""
    _geometry(x, r, plate[0:3], wc, e)
    p0, p1, p2 = e[_E_PC] - plate[3], e[_E_PC + 1] - plate[4], e[_E_PC + 2] - plate[5]
    _wheel(x, r, plate[0] * p0 + plate[1] * p1 + plate[2] * p2, wc, ws, torque, e)


@njit(cache=True)
def pair_force(x: np.ndarray, r: np.ndarray, plate: np.ndarray, wc_l: np.ndarray, ws_l: np.ndarray,
               torque_l: float, wc_r: np.ndarray, ws_r: np.ndarray, torque_r: float, e: np.ndarray,
               tau: np.ndarray) -> None:
    """The wheel pair's generalised force (left + right, body frame) into ``tau``; ``e``: a work vector of
    2 * WORK_SIZE."""
    _contact(x, r, plate, wc_l, ws_l, torque_l, e[0:WORK_SIZE])
    _contact(x, r, plate, wc_r, ws_r, torque_r, e[WORK_SIZE:2 * WORK_SIZE])
    for i in range(6):
        tau[i] = e[i] + e[WORK_SIZE + i]


@njit(cache=True)
def _advance_wheel(dt: float, r: np.ndarray, wc: np.ndarray, ws: np.ndarray, torque: float,
                   e: np.ndarray) -> None:
    """:meth:`MagneticWheel.advance` on the state vector ``ws``, from the contact ``e`` at the step's end (R
    ``r``): the spin over ``dt``, the shears re-based, the step's anchors and the reports."""
    contact = e[_E_DIAG + 8] > 0.0
    cap, v_x, demanded = e[_E_DIAG + 7], e[_E_DIAG + 5], e[_E_DIAG + 6]
    s_y, s_x = e[_E_SY], e[_E_SX]
    radius, inertia, b = wc[WC_RADIUS], wc[WC_INERTIA], wc[WC_B]
    brake = wc[WC_BRAKE] > 0.0
    slipping = ws[WS_SLIPPING] > 0.0
    slip_sign = ws[WS_SLIP_SIGN]
    old = ws[WS_SPEED]
    speed = old
    if brake:
        speed = 0.0
        slipping = False
    elif not contact:  # spins freely against its bearing (semi-implicit in the viscous term)
        speed = (old + dt * torque / inertia) / (1.0 + dt * b / inertia)
        slipping = True
        slip_sign = 0.0
    else:
        f_y = e[_E_DIAG + 4]
        spare = math.sqrt(max(0.0, cap * cap - f_y * f_y))
        rolling = v_x / radius
        if slipping and slip_sign == 0.0:  # touching down: slipping if the rim speed differs
            rim = radius * old - v_x
            slipping = abs(rim) > 1e-3
            slip_sign = math.copysign(1.0, rim) if slipping else 0.0
        if not slipping and abs(demanded) > spare:
            slipping = True
            slip_sign = math.copysign(1.0, demanded)
            old = rolling
        if slipping:
            drive = torque - radius * spare * slip_sign
            speed = (old + dt * drive / inertia) / (1.0 + dt * b / inertia)
            if (radius * speed - v_x) * slip_sign <= 0.0 and abs(demanded) <= spare:
                slipping = False
                slip_sign = 0.0
                speed = rolling
        else:
            speed = rolling
    ws[WS_ANGLE] += 0.5 * dt * (old + speed)
    ws[WS_SPEED] = speed
    ws[WS_SLIPPING] = 1.0 if slipping else 0.0
    ws[WS_SLIP_SIGN] = slip_sign
    if contact:  # elasto-plastic shear: the anchor slides when the spring alone would pass the friction cap
        sx = s_x if brake else 0.0
        spring = wc[WC_KT] * math.hypot(sx, s_y)
        if spring > cap:
            scale = cap / spring
            sx *= scale
            s_y *= scale
        ws[WS_SX] = sx
        ws[WS_SY] = s_y
    else:
        ws[WS_SX] = 0.0
        ws[WS_SY] = 0.0
    t0, t1, t2 = e[_E_T], e[_E_T + 1], e[_E_T + 2]  # the anchors' directions in NED: R t, R lat
    l0, l1, l2 = e[_E_L], e[_E_L + 1], e[_E_L + 2]
    for i in range(3):
        ws[WS_RCP0 + i] = e[_E_RC + i]
        ws[WS_PCP0 + i] = e[_E_PC + i]
        ws[WS_T0 + i] = r[i, 0] * t0 + r[i, 1] * t1 + r[i, 2] * t2
        ws[WS_L0 + i] = r[i, 0] * l0 + r[i, 1] * l1 + r[i, 2] * l2
    for i in range(_DIAG):
        ws[WS_DIAG + i] = e[_E_DIAG + i]
    for i in range(6):
        ws[WS_TAU + i] = e[_E_TAU + i]
    ws[WS_PRIMED] = 1.0


@njit(cache=True)
def pair_advance(dt: float, x: np.ndarray, r: np.ndarray, plate: np.ndarray, wc_l: np.ndarray, ws_l: np.ndarray,
                 torque_l: float, wc_r: np.ndarray, ws_r: np.ndarray, torque_r: float, e: np.ndarray) -> None:
    """Both wheels' ``advance`` on a plate hull, left then right, in place on their state vectors."""
    el, er = e[0:WORK_SIZE], e[WORK_SIZE:2 * WORK_SIZE]
    _contact(x, r, plate, wc_l, ws_l, torque_l, el)
    _advance_wheel(dt, r, wc_l, ws_l, torque_l, el)
    _contact(x, r, plate, wc_r, ws_r, torque_r, er)
    _advance_wheel(dt, r, wc_r, ws_r, torque_r, er)


def surface_heading(r: np.ndarray, n_out: np.ndarray) -> float:
    """The chassis' heading on the hull (rad): the angle about the inward normal from "up the slope"
    (north on a level floor or ceiling) to the chassis axis projected on the surface, positive
    turning right (towards body +y), in (-pi, pi]. Scalar arithmetic (3-vectors)."""
    n0, n1, n2 = (float(v) for v in n_out)
    k = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n0, n1, n2 = n0 / k, n1 / k, n2 / k
    up_n = -n2  # up = (0, 0, -1)
    u0, u1, u2 = -up_n * n0, -up_n * n1, -1.0 - up_n * n2
    if math.sqrt(u0 * u0 + u1 * u1 + u2 * u2) < 1e-6:  # a floor or a ceiling: north instead of up
        u0, u1, u2 = 1.0 - n0 * n0, -n0 * n1, -n0 * n2
    k = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    u0, u1, u2 = u0 / k, u1 / k, u2 / k
    right0, right1, right2 = n2 * u1 - n1 * u2, n0 * u2 - n2 * u0, n1 * u0 - n0 * u1  # (-n) x u
    x0, x1, x2 = float(r[0, 0]), float(r[1, 0]), float(r[2, 0])
    return math.atan2(x0 * right0 + x1 * right1 + x2 * right2, x0 * u0 + x1 * u1 + x2 * u2)


class _Scalar:
    """One float of a wheel's state vector ``ws``, as an attribute."""

    def __init__(self, i: int) -> None:
        self.i = i

    def __get__(self, obj, owner=None):
        return self if obj is None else float(obj.ws[self.i])

    def __set__(self, obj, value: float) -> None:
        obj.ws[self.i] = value


class _Flag(_Scalar):
    """A 0/1 entry of ``ws``, as a bool attribute."""

    def __get__(self, obj, owner=None):
        return self if obj is None else bool(obj.ws[self.i] > 0.0)

    def __set__(self, obj, value: bool) -> None:
        obj.ws[self.i] = 1.0 if value else 0.0


class _Vector:
    """A slice of ``ws``, as an array attribute (a view: copy it to keep it); assigning copies into it."""

    def __init__(self, i: int, n: int) -> None:
        self.s = slice(i, i + n)

    def __get__(self, obj, owner=None):
        return self if obj is None else obj.ws[self.s]

    def __set__(self, obj, value: np.ndarray) -> None:
        obj.ws[self.s] = value


class MagneticWheel(Contributor):
    """One magnetic wheel. ``side`` is ``"left"`` (port, -y) or ``"right"`` (starboard, +y).

    Parameters (SI): ``radius`` m; ``y``, ``z_axle`` the axle centre in the body
    frame; ``adhesion`` N (full magnetic pull in contact); ``gap_length`` m (the
    assumed exponential fall-off); ``k_normal`` N/m and ``c_normal`` N s/m (tyre);
    ``mu`` (-); ``k_shear`` N/m and ``c_shear`` N s/m (tyre shear, the stick
    regularisation); ``torque_limit`` N m; ``inertia`` kg m^2 (spin-up when
    slipping or off the hull); ``bearing_friction`` N m s/rad (viscous);
    ``brake``: wheel held to the chassis.
    """

    def __init__(self, side: str, *, radius: float, y: float, z_axle: float = 0.0, adhesion: float,
                 gap_length: float, k_normal: float, c_normal: float, mu: float, k_shear: float, c_shear: float,
                 torque_limit: float, inertia: float, bearing_friction: float, brake: bool = False) -> None:
        if side not in ("left", "right"):
            raise ValueError(f"a wheel's side is 'left' or 'right', not {side!r}")
        if min(radius, adhesion, gap_length, k_normal, k_shear, torque_limit, inertia) <= 0.0:
            raise ValueError(f"wheel {side}: radius, adhesion, gap length, stiffnesses, torque limit and inertia"
                             " must be positive")
        if min(c_normal, c_shear, mu, bearing_friction) < 0.0:
            raise ValueError(f"wheel {side}: damping, friction coefficient and bearing friction must be >= 0")
        self.side = side
        self.name = f"wheel_{side}"
        self.input = f"wheel_{side}_torque_nm"
        self.radius = float(radius)
        self.r_w = np.array((0.0, float(y), float(z_axle)))
        self.adhesion = float(adhesion)
        self.gap_length = float(gap_length)
        self.k_n, self.c_n = float(k_normal), float(c_normal)
        self.mu = float(mu)
        self.k_t, self.c_t = float(k_shear), float(c_shear)
        self.torque_limit = float(torque_limit)
        self.inertia = float(inertia)
        self.b = float(bearing_friction)
        self.brake = bool(brake)
        # spin and contact state, re-based in advance(): one vector (see WS_*), read through the attributes below
        self.ws = np.zeros(WS_SIZE)
        self.r_cp0 = self.r_w + np.array((0.0, 0.0, self.radius))
        self.l0 = np.array((0.0, 1.0, 0.0))
        self.t0 = np.array((1.0, 0.0, 0.0))
        self.ws[WS_DIAG + 2] = self.adhesion
        self.wc = self.coefficients()  # the coefficients as the kernels take them, read once
        self.e = np.zeros(WORK_SIZE)  # the last contact evaluation (a work vector, see _E_*)

    # -- the state vector, by name (arrays are views of ``ws``) ------------------------------

    def coefficients(self) -> np.ndarray:
        """``wc``, the coefficients as the kernels read them (see WC_*)."""
        wc = np.zeros(WC_SIZE)
        wc[WC_RW:WC_RW + 3] = self.r_w
        wc[WC_RADIUS], wc[WC_KN], wc[WC_CN], wc[WC_ADH] = self.radius, self.k_n, self.c_n, self.adhesion
        wc[WC_GAP], wc[WC_MU], wc[WC_KT], wc[WC_CT] = self.gap_length, self.mu, self.k_t, self.c_t
        wc[WC_BRAKE], wc[WC_B], wc[WC_INERTIA] = float(self.brake), self.b, self.inertia
        return wc

    angle = _Scalar(WS_ANGLE)
    speed = _Scalar(WS_SPEED)
    slipping = _Flag(WS_SLIPPING)
    slip_sign = _Scalar(WS_SLIP_SIGN)
    s_y = _Scalar(WS_SY)
    s_x = _Scalar(WS_SX)
    r_cp0 = _Vector(WS_RCP0, 3)
    l0 = _Vector(WS_L0, 3)
    t0 = _Vector(WS_T0, 3)
    diag = _Vector(WS_DIAG, _DIAG)
    tau = _Vector(WS_TAU, 6)  # the last generalised force at a step's end (reporting only)

    @property
    def p_cp0(self) -> np.ndarray | None:
        """The step's contact point in NED; None until the first ``advance`` (priming)."""
        return self.ws[WS_PCP0:WS_PCP0 + 3] if self.ws[WS_PRIMED] > 0.0 else None

    @p_cp0.setter
    def p_cp0(self, v: np.ndarray | None) -> None:
        if v is None:
            self.ws[WS_PRIMED] = 0.0
        else:
            self.ws[WS_PCP0:WS_PCP0 + 3] = v
            self.ws[WS_PRIMED] = 1.0

    # -- the model -------------------------------------------------------------

    def torque(self, inputs: dict[str, float]) -> float:
        tau = float(inputs.get(self.input, 0.0))
        return min(self.torque_limit, max(-self.torque_limit, tau))

    def _evaluate(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        """The contact at ``state`` in the work vector ``e`` (see _E_*): :func:`_geometry` at the hull's normal,
        the hull's distance from the contact point, :func:`_wheel`; the same kernels as the fused path's
        :func:`_contact`, with any hull."""
        e = self.e
        hull = env.hull
        if hull is None:  # free water: no surface to touch or to attract, the anchors kept
            e[:] = 0.0
            e[_E_DIAG] = -math.inf
            e[_E_RC:_E_RC + 3] = self.r_cp0
            e[_E_T:_E_T + 3] = state.R[0]  # R^T e_x and R^T e_y: the anchors' directions become north and east
            e[_E_L:_E_L + 3] = state.R[1]
            return e
        n_out = np.asarray(hull.normal(state.x[0:3] + state.R @ self.r_w), dtype=float)  # at the axle centre
        _geometry(state.x, state.R, n_out, self.wc, e)
        _wheel(state.x, state.R, float(hull.distance(e[_E_PC:_E_PC + 3])), self.wc, self.ws, self.torque(inputs), e)
        return e

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return self._evaluate(state, inputs, env)[_E_TAU:_E_TAU + 6].copy()

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        """Integrate the spin over ``dt`` and re-base the shears at the new state (dt = 0 only primes):
        :func:`_advance_wheel` on the contact there."""
        e = self._evaluate(state, inputs, env)
        _advance_wheel(dt, state.R, self.wc, self.ws, self.torque(inputs), e)

    # -- reporting ---------------------------------------------------------------

    @property
    def attached(self) -> bool:
        return bool(self.diag[8] > 0.0)

    @property
    def normal_force(self) -> float:
        return float(self.diag[1])

    @property
    def gap(self) -> float:
        return max(0.0, -float(self.diag[0]))

    @property
    def adhesion_margin(self) -> float:
        """Adhesion minus the normal pull: N in contact (the pull that may still be added); off the
        hull, minus the adhesion lost to the gap. Continuous through lift-off."""
        return float(self.diag[1] + self.diag[2] - self.adhesion)

    def internal(self) -> dict[str, float]:
        s = f"wheel_{self.side}"
        w = self.ws.tolist()  # Python floats, read once
        d = WS_DIAG
        attached = w[d + 8] > 0.0
        return {
            f"{s}_angle_rad": w[WS_ANGLE],
            f"{s}_speed_rad_s": w[WS_SPEED],
            f"{s}_traction_n": w[d + 3],
            f"{s}_lateral_force_n": w[d + 4],
            f"{s}_normal_force_n": w[d + 1],
            f"{s}_adhesion_n": w[d + 2],
            f"{s}_deflection_m": max(0.0, w[d]),
            f"{s}_gap_m": max(0.0, -w[d]),
            f"{s}_slipping": 1.0 if w[WS_SLIPPING] > 0.0 and attached else 0.0,
            f"{s}_attached": 1.0 if attached else 0.0,
            f"{s}_moment_nm": w[WS_TAU + 4],
        }


class WheelPair(Contributor):
    """The two wheels on the hub, with the vehicle-level contact report.

    ``internal`` adds ``contact_normal_force_n`` (sum), ``attached`` (1.0 when both
    wheels touch), ``adhesion_margin_n`` (the smaller wheel's margin),
    ``wheels_moment_nm`` (M_y of both wheels about the wheel axis: traction's
    reaction, the wheels' share of the balancing moment in seed 000's Figure 16)
    and ``heading_surface_rad`` (the rolling direction on the hull, see
    :func:`surface_heading`).
    """

    name = "wheels"

    def __init__(self, left: MagneticWheel, right: MagneticWheel) -> None:
        if left.side != "left" or right.side != "right":
            raise ValueError("WheelPair takes the left wheel, then the right wheel")
        self.left = left
        self.right = right
        self.fused = False
        self._heading = 0.0
        self._heading_at: tuple[np.ndarray, np.ndarray] | None = None  # (R, n_out) of the last advance
        self._plate_of: tuple[object, np.ndarray] | None = None

    def fuse(self) -> None:
        """Advance both wheels with :func:`pair_advance` when the hull is a plate (the coefficients are
        read here, once)."""
        self.wc_l, self.wc_r = self.left.wc, self.right.wc
        self.work = np.zeros(2 * WORK_SIZE)
        self.fused = True

    def plate(self, hull: object) -> np.ndarray | None:
        """A :class:`PlateHull` as the kernels take it (normal, origin), or None for any other hull."""
        cached = self._plate_of
        if cached is not None and cached[0] is hull:
            return cached[1]
        plate = None
        if type(hull) is PlateHull:
            plate = np.concatenate((np.asarray(hull.normal(), dtype=float), np.asarray(hull.origin, dtype=float)))
        self._plate_of = (hull, plate)
        return plate

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return self.left.force(state, inputs, env) + self.right.force(state, inputs, env)

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        hull = env.hull
        plate = self.plate(hull) if self.fused else None
        if plate is not None:
            pair_advance(dt, state.x, state.R, plate, self.wc_l, self.left.ws, self.left.torque(inputs),
                         self.wc_r, self.right.ws, self.right.torque(inputs), self.work)
            self._heading_at = (state.R, plate[0:3])
            return
        self.left.advance(dt, state, inputs, env)
        self.right.advance(dt, state, inputs, env)
        if hull is not None:  # the heading is computed when reported
            self._heading_at = (state.R, np.asarray(hull.normal(state.x[0:3]), dtype=float))

    def seen_at(self, r: np.ndarray, n_out: np.ndarray) -> None:
        """Keep the attitude of the last step (R, the hull's outward normal) for ``heading``: what
        ``advance`` keeps, for a whole tick advanced by :func:`pair_advance` in a compiled loop."""
        self._heading_at = (r, n_out)

    @property
    def heading(self) -> float:
        """The rolling direction on the hull at the last ``advance`` (:func:`surface_heading`)."""
        if self._heading_at is not None:
            self._heading = surface_heading(*self._heading_at)
            self._heading_at = None
        return self._heading

    def internal(self) -> dict[str, float]:
        out = self.left.internal()
        out.update(self.right.internal())
        left, right = out["wheel_left_normal_force_n"], out["wheel_right_normal_force_n"]
        out["contact_normal_force_n"] = left + right
        out["attached"] = 1.0 if out["wheel_left_attached"] == 1.0 and out["wheel_right_attached"] == 1.0 else 0.0
        # each wheel's adhesion_margin: N + F_m - F_adh
        out["adhesion_margin_n"] = min(left + out["wheel_left_adhesion_n"] - self.left.adhesion,
                                       right + out["wheel_right_adhesion_n"] - self.right.adhesion)
        out["wheels_moment_nm"] = out["wheel_left_moment_nm"] + out["wheel_right_moment_nm"]
        out["heading_surface_rad"] = self.heading
        return out
