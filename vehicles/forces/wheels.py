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

Fused path. Each wheel keeps its spin, slip and contact state in one float
vector ``ws`` (the attributes ``angle``, ``speed``, ``slipping``, ``s_y``,
``r_cp0``, ... read and write it; the arrays are views) and its coefficients in
``wc`` (read once, by :meth:`WheelPair.fuse`). On a flat plate
(:class:`eaauvs.PlateHull`) the kernels :func:`pair_force`
and :func:`pair_advance` evaluate ``force`` and ``advance`` with the same
operations in one compiled call (scalars, and the same BLAS products), so that
:class:`vehicles.searazor.SearazorBody` runs a whole Runge-Kutta step in one
compiled call; ``tests/test_searazor_fused.py`` checks them against this
composed path.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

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
# The kernels' work vector: tau (6), diag (9), r_c (3), p_c (3), t and lat in NED (3 + 3), s_y, s_x, then
# scratch 3-vectors. The 3x3 products are the BLAS calls the composed path makes (so the two agree to the bit).
_E_TAU, _E_DIAG, _E_RC, _E_PC, _E_T, _E_L, _E_SY, _E_SX, _E_V = 0, 6, 15, 18, 21, 24, 27, 28, 29
WORK_SIZE = 32


@njit(cache=True)
def _mv(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """r @ v for a 3x3 r, each row summed left to right (no BLAS call: it costs more than the sum, and its
    kernel's fused multiply-adds would differ from the scalar code of the fused path)."""
    out = np.empty(3)
    v0, v1, v2 = v[0], v[1], v[2]
    for i in range(3):
        out[i] = r[i, 0] * v0 + r[i, 1] * v1 + r[i, 2] * v2
    return out


@njit(cache=True)
def _mtv(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """r.T @ v for a 3x3 r, summed left to right (see :func:`_mv`)."""
    out = np.empty(3)
    v0, v1, v2 = v[0], v[1], v[2]
    for i in range(3):
        out[i] = r[0, i] * v0 + r[1, i] * v1 + r[2, i] * v2
    return out


@njit(cache=True)
def _geometry(p: np.ndarray, r: np.ndarray, nu: np.ndarray, r_w: np.ndarray, n_out: np.ndarray,
              radius: float) -> tuple:
    """Contact point (body and NED), inward normal, rolling and lateral directions, contact velocity."""
    n_in = -_mtv(r, n_out)
    a, c = n_in[0], n_in[2]
    h = math.sqrt(a * a + c * c)  # |n_in projected on the wheel plane|
    if h < 1e-9:  # hull normal along the axle: no meaningful contact, keep the body-z point
        d = np.array((0.0, 0.0, 1.0))
        t = np.array((1.0, 0.0, 0.0))
    else:
        d = np.array((a / h, 0.0, c / h))
        t = np.array((c / h, 0.0, -a / h))  # e_y x n_in, normalised
    r_c = r_w + radius * d
    lat = np.cross(n_in, t)
    v_c = nu[0:3] + np.cross(nu[3:6], r_c)
    p_c = p + _mv(r, r_c)
    return r_c, p_c, n_in, t, lat, v_c


@njit(cache=True)
def _wheel(p: np.ndarray, r: np.ndarray, r_c: np.ndarray, n_in: np.ndarray, t: np.ndarray, lat: np.ndarray,
           v_c: np.ndarray, distance: float, radius: float, k_n: float, c_n: float, f_adh: float, gap_len: float,
           mu: float, k_t: float, c_t: float, brake: bool, slipping: bool, slip_sign: float, torque: float,
           b_bear: float, s_y0: float, s_x0: float, r_cp0: np.ndarray, p_cp0: np.ndarray, l0: np.ndarray,
           t0: np.ndarray) -> tuple:
    """Body-frame generalised force of one wheel, its shears and diagnostics (pure)."""
    delta = -distance
    diag = np.zeros(_DIAG)
    s_y = 0.0
    s_x = 0.0
    n_force = 0.0
    f_x = 0.0
    f_y = 0.0
    demanded = 0.0
    cap = 0.0
    v_x = v_c[0] * t[0] + v_c[1] * t[1] + v_c[2] * t[2]
    if delta > 0.0:
        rate = v_c[0] * n_in[0] + v_c[1] * n_in[1] + v_c[2] * n_in[2]
        n_force = max(0.0, k_n * delta + c_n * rate)
        f_m = f_adh
        cap = mu * n_force
        moved = p + _mv(r, r_cp0) - p_cp0  # NED motion of the step's contact point
        s_y = s_y0 + moved[0] * l0[0] + moved[1] * l0[1] + moved[2] * l0[2]
        v_y = v_c[0] * lat[0] + v_c[1] * lat[1] + v_c[2] * lat[2]
        f_y = -(k_t * s_y + c_t * v_y)
        if brake:  # both directions are shear springs: cap the shear force vector
            s_x = s_x0 + moved[0] * t0[0] + moved[1] * t0[1] + moved[2] * t0[2]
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
            demanded = (torque - b_bear * v_x / radius) / radius
            f_x = spare * slip_sign if slipping else min(spare, max(-spare, demanded))
        diag[8] = 1.0
    else:
        f_m = f_adh * math.exp(delta / gap_len)
    f = (f_m - n_force) * n_in + f_x * t + f_y * lat
    tau = np.empty(6)
    tau[0:3] = f
    tau[3:6] = np.cross(r_c, f)
    diag[0] = delta
    diag[1] = n_force
    diag[2] = f_m
    diag[3] = f_x
    diag[4] = f_y
    diag[5] = v_x
    diag[6] = demanded
    diag[7] = cap
    return tau, s_y, s_x, diag


@njit(cache=True)
def _contact(x: np.ndarray, r: np.ndarray, plate: np.ndarray, wc: np.ndarray, ws: np.ndarray, torque: float,
             e: np.ndarray) -> None:
    """``_geometry``, ``PlateHull.distance`` and ``_wheel`` in one: fills the work vector ``e`` (tau, diag,
    r_c, p_c, the rolling and lateral directions in the body frame, s_y, s_x) with the same operations in
    the same order, so the result is the composed path's to the bit."""
    n_out = plate[0:3]
    n0, n1, n2 = plate[0], plate[1], plate[2]
    a = -(r[0, 0] * n0 + r[1, 0] * n1 + r[2, 0] * n2)  # n_in = -(R^T n_out), as _mtv sums it
    b = -(r[0, 1] * n0 + r[1, 1] * n1 + r[2, 1] * n2)
    c = -(r[0, 2] * n0 + r[1, 2] * n1 + r[2, 2] * n2)
    h = math.sqrt(a * a + c * c)
    if h < 1e-9:
        d0, d2 = 0.0, 1.0
        t0, t2 = 1.0, 0.0
    else:
        d0, d2 = a / h, c / h
        t0, t2 = c / h, -a / h
    radius = wc[WC_RADIUS]
    rc0 = wc[WC_RW] + radius * d0
    rc1 = wc[WC_RW + 1] + radius * 0.0
    rc2 = wc[WC_RW + 2] + radius * d2
    # lat = n_in x t (t1 = 0)
    l0 = b * t2 - c * 0.0
    l1 = c * t0 - a * t2
    l2 = a * 0.0 - b * t0
    u, v, w, p, q, rr = x[7], x[8], x[9], x[10], x[11], x[12]
    vc0 = u + (q * rc2 - rr * rc1)
    vc1 = v + (rr * rc0 - p * rc2)
    vc2 = w + (p * rc1 - q * rc0)
    e[_E_RC], e[_E_RC + 1], e[_E_RC + 2] = rc0, rc1, rc2
    rr0 = r[0, 0] * rc0 + r[0, 1] * rc1 + r[0, 2] * rc2  # R r_c (_mv)
    rr1 = r[1, 0] * rc0 + r[1, 1] * rc1 + r[1, 2] * rc2
    rr2 = r[2, 0] * rc0 + r[2, 1] * rc1 + r[2, 2] * rc2
    pc0, pc1, pc2 = x[0] + rr0, x[1] + rr1, x[2] + rr2
    e[_E_PC], e[_E_PC + 1], e[_E_PC + 2] = pc0, pc1, pc2
    gap = e[_E_V:_E_V + 3]
    gap[0], gap[1], gap[2] = pc0 - plate[3], pc1 - plate[4], pc2 - plate[5]
    distance = np.dot(n_out, gap)  # PlateHull.distance
    if ws[WS_PRIMED] > 0.0:  # R r_cp0 (_mv)
        a0, a1, a2 = ws[WS_RCP0], ws[WS_RCP0 + 1], ws[WS_RCP0 + 2]
        ra0 = r[0, 0] * a0 + r[0, 1] * a1 + r[0, 2] * a2
        ra1 = r[1, 0] * a0 + r[1, 1] * a1 + r[1, 2] * a2
        ra2 = r[2, 0] * a0 + r[2, 1] * a1 + r[2, 2] * a2
        q0, q1, q2 = ws[WS_PCP0], ws[WS_PCP0 + 1], ws[WS_PCP0 + 2]
    else:  # not primed: the anchors are the contact point itself
        ra0, ra1, ra2 = rr0, rr1, rr2
        q0, q1, q2 = pc0, pc1, pc2
    # _wheel
    delta = -distance
    n_force = 0.0
    f_x = 0.0
    f_y = 0.0
    demanded = 0.0
    cap = 0.0
    contact = 0.0
    v_x = vc0 * t0 + vc1 * 0.0 + vc2 * t2
    if delta > 0.0:
        rate = vc0 * a + vc1 * b + vc2 * c
        n_force = max(0.0, wc[WC_KN] * delta + wc[WC_CN] * rate)
        f_m = wc[WC_ADH]
        cap = wc[WC_MU] * n_force
        m0 = x[0] + ra0 - q0
        m1 = x[1] + ra1 - q1
        m2 = x[2] + ra2 - q2
        s_y = ws[WS_SY] + m0 * ws[WS_L0] + m1 * ws[WS_L0 + 1] + m2 * ws[WS_L0 + 2]
        v_y = vc0 * l0 + vc1 * l1 + vc2 * l2
        k_t, c_t = wc[WC_KT], wc[WC_CT]
        f_y = -(k_t * s_y + c_t * v_y)
        if wc[WC_BRAKE] > 0.0:
            s_x = ws[WS_SX] + m0 * ws[WS_T0] + m1 * ws[WS_T0 + 1] + m2 * ws[WS_T0 + 2]
            f_x = -(k_t * s_x + c_t * v_x)
            demanded = f_x
            mag = math.sqrt(f_x * f_x + f_y * f_y)
            if mag > cap:
                scale = cap / mag if mag > 0.0 else 0.0
                f_x *= scale
                f_y *= scale
        else:
            f_y = min(cap, max(-cap, f_y))
            spare = math.sqrt(max(0.0, cap * cap - f_y * f_y))
            demanded = (torque - wc[WC_B] * v_x / radius) / radius
            f_x = spare * ws[WS_SLIP_SIGN] if ws[WS_SLIPPING] > 0.0 else min(spare, max(-spare, demanded))
        contact = 1.0
    else:
        s_y = 0.0
        s_x = 0.0
        f_m = wc[WC_ADH] * math.exp(delta / wc[WC_GAP])
    fn = f_m - n_force
    f0 = fn * a + f_x * t0 + f_y * l0
    f1 = fn * b + f_x * 0.0 + f_y * l1
    f2 = fn * c + f_x * t2 + f_y * l2
    e[0] = f0
    e[1] = f1
    e[2] = f2
    e[3] = rc1 * f2 - rc2 * f1
    e[4] = rc2 * f0 - rc0 * f2
    e[5] = rc0 * f1 - rc1 * f0
    e[6] = delta
    e[7] = n_force
    e[8] = f_m
    e[9] = f_x
    e[10] = f_y
    e[11] = v_x
    e[12] = demanded
    e[13] = cap
    e[14] = contact
    e[_E_T], e[_E_T + 1], e[_E_T + 2] = t0, 0.0, t2  # in the body frame here; advance turns them to NED
    e[_E_L], e[_E_L + 1], e[_E_L + 2] = l0, l1, l2
    e[_E_SY] = s_y  # the shears this evaluation measured (for advance)
    e[_E_SX] = s_x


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
def _advance_wheel(dt: float, x: np.ndarray, r: np.ndarray, plate: np.ndarray, wc: np.ndarray, ws: np.ndarray,
                   torque: float, e: np.ndarray) -> None:
    """:meth:`MagneticWheel.advance` on a plate hull, on the state vector ``ws``, line for line."""
    _contact(x, r, plate, wc, ws, torque, e)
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
    t0, t2 = e[_E_T], e[_E_T + 2]  # R t and R lat (_mv; t1 = 0 is summed too, as _mv does)
    l0, l1, l2 = e[_E_L], e[_E_L + 1], e[_E_L + 2]
    for i in range(3):
        ws[WS_RCP0 + i] = e[_E_RC + i]
        ws[WS_PCP0 + i] = e[_E_PC + i]
        ws[WS_T0 + i] = r[i, 0] * t0 + r[i, 1] * 0.0 + r[i, 2] * t2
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
    _advance_wheel(dt, x, r, plate, wc_l, ws_l, torque_l, e[0:WORK_SIZE])
    _advance_wheel(dt, x, r, plate, wc_r, ws_r, torque_r, e[WORK_SIZE:2 * WORK_SIZE])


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

    def _evaluate(self, state: PlantState, inputs: dict[str, float], env: Environment) -> tuple:
        hull = env.hull
        p = state.x[0:3]
        nu = state.x[7:13]
        if hull is None:  # free water: no surface to touch or to attract
            zero = np.zeros(3)
            return np.zeros(6), 0.0, 0.0, np.array((-math.inf, 0, 0, 0, 0, 0, 0, 0, 0.0)), self.r_cp0, zero, \
                np.array((1.0, 0, 0)), np.array((0.0, 1, 0))
        centre = p + state.R @ self.r_w
        n_out = np.asarray(hull.normal(centre), dtype=float)
        r_c, p_c, n_in, t, lat, v_c = _geometry(p, state.R, nu, self.r_w, n_out, self.radius)
        distance = float(hull.distance(p_c))
        p_cp0 = p_c if self.p_cp0 is None else self.p_cp0
        r_cp0 = r_c if self.p_cp0 is None else self.r_cp0
        tau, s_y, s_x, diag = _wheel(
            p, state.R, r_c, n_in, t, lat, v_c, distance, self.radius, self.k_n, self.c_n, self.adhesion,
            self.gap_length, self.mu, self.k_t, self.c_t, self.brake, self.slipping, self.slip_sign,
            self.torque(inputs), self.b, self.s_y, self.s_x, r_cp0, p_cp0, self.l0, self.t0)
        return tau, s_y, s_x, diag, r_c, p_c, _mv(state.R, t), _mv(state.R, lat)

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return self._evaluate(state, inputs, env)[0]

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        """Integrate the spin over ``dt`` and re-base the shears at the new state (dt = 0 only primes)."""
        tau_end, s_y, s_x, diag, r_c, p_c, t_ned, l_ned = self._evaluate(state, inputs, env)
        self.tau = tau_end
        contact = diag[8] > 0.0
        cap, v_x, demanded = diag[7], diag[5], diag[6]
        tau = self.torque(inputs)
        old = self.speed
        if self.brake:
            self.speed = 0.0
            self.slipping = False
        elif not contact:  # spins freely against its bearing (semi-implicit in the viscous term)
            self.speed = (old + dt * tau / self.inertia) / (1.0 + dt * self.b / self.inertia)
            self.slipping = True
            self.slip_sign = 0.0
        else:
            spare = math.sqrt(max(0.0, cap * cap - diag[4] * diag[4]))
            rolling = v_x / self.radius
            if self.slipping and self.slip_sign == 0.0:  # touching down: slipping if the rim speed differs
                rim = self.radius * old - v_x
                self.slipping = abs(rim) > 1e-3
                self.slip_sign = math.copysign(1.0, rim) if self.slipping else 0.0
            if not self.slipping and abs(demanded) > spare:
                self.slipping = True
                self.slip_sign = math.copysign(1.0, demanded)
                old = rolling
            if self.slipping:
                drive = tau - self.radius * spare * self.slip_sign
                self.speed = (old + dt * drive / self.inertia) / (1.0 + dt * self.b / self.inertia)
                if (self.radius * self.speed - v_x) * self.slip_sign <= 0.0 and abs(demanded) <= spare:
                    self.slipping = False
                    self.slip_sign = 0.0
                    self.speed = rolling
            else:
                self.speed = rolling
        self.angle += 0.5 * dt * (old + self.speed)
        # elasto-plastic shear: the anchor slides when the spring alone would pass the friction cap
        if contact:
            sx = s_x if self.brake else 0.0
            spring = self.k_t * math.hypot(sx, s_y)
            if spring > cap:
                scale = cap / spring
                sx *= scale
                s_y *= scale
            self.s_x, self.s_y = sx, s_y
        else:
            self.s_x = self.s_y = 0.0
        self.r_cp0 = r_c
        self.p_cp0 = p_c
        self.t0 = t_ned
        self.l0 = l_ned
        self.diag = diag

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
        self.wc_l, self.wc_r = self.left.coefficients(), self.right.coefficients()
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
