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
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..environment import Environment
from ..rigid_body import Contributor, PlantState

__all__ = ["MagneticWheel", "WheelPair", "surface_heading"]

_DIAG = 9  # delta, N, F_m, F_x, F_y, v_x, F_x demanded (drive), friction cap, contact 0/1


@njit(cache=True)
def _geometry(p: np.ndarray, r: np.ndarray, nu: np.ndarray, r_w: np.ndarray, n_out: np.ndarray,
              radius: float) -> tuple:
    """Contact point (body and NED), inward normal, rolling and lateral directions, contact velocity."""
    n_in = -(r.T @ n_out)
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
    p_c = p + r @ r_c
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
        moved = p + r @ r_cp0 - p_cp0  # NED motion of the step's contact point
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


def surface_heading(r: np.ndarray, n_out: np.ndarray) -> float:
    """The chassis' heading on the hull (rad): the angle about the inward normal from "up the slope"
    (north on a level floor or ceiling) to the chassis axis projected on the surface, positive
    turning right (towards body +y), in (-pi, pi]."""
    n = n_out / np.linalg.norm(n_out)
    up = np.array((0.0, 0.0, -1.0))
    u = up - (up @ n) * n
    if np.linalg.norm(u) < 1e-6:
        north = np.array((1.0, 0.0, 0.0))
        u = north - (north @ n) * n
    u = u / np.linalg.norm(u)
    right = np.cross(-n, u)
    xb = r[:, 0]
    return math.atan2(float(xb @ right), float(xb @ u))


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
        # spin and contact state, re-based in advance()
        self.angle = 0.0
        self.speed = 0.0
        self.slipping = False
        self.slip_sign = 0.0
        self.s_y = 0.0
        self.s_x = 0.0
        self.r_cp0 = self.r_w + np.array((0.0, 0.0, self.radius))
        self.p_cp0: np.ndarray | None = None
        self.l0 = np.array((0.0, 1.0, 0.0))
        self.t0 = np.array((1.0, 0.0, 0.0))
        self.diag = np.zeros(_DIAG)
        self.diag[2] = self.adhesion
        self.tau = np.zeros(6)  # the last generalised force at a step's end (reporting only)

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
        return tau, s_y, s_x, diag, r_c, p_c, state.R @ t, state.R @ lat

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
        d = self.diag
        return {
            f"{s}_angle_rad": self.angle,
            f"{s}_speed_rad_s": self.speed,
            f"{s}_traction_n": float(d[3]),
            f"{s}_lateral_force_n": float(d[4]),
            f"{s}_normal_force_n": float(d[1]),
            f"{s}_adhesion_n": float(d[2]),
            f"{s}_deflection_m": max(0.0, float(d[0])),
            f"{s}_gap_m": self.gap,
            f"{s}_slipping": 1.0 if self.slipping and self.attached else 0.0,
            f"{s}_attached": 1.0 if self.attached else 0.0,
            f"{s}_moment_nm": float(self.tau[4]),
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
    heading = 0.0

    def __init__(self, left: MagneticWheel, right: MagneticWheel) -> None:
        if left.side != "left" or right.side != "right":
            raise ValueError("WheelPair takes the left wheel, then the right wheel")
        self.left = left
        self.right = right

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return self.left.force(state, inputs, env) + self.right.force(state, inputs, env)

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        self.left.advance(dt, state, inputs, env)
        self.right.advance(dt, state, inputs, env)
        if env.hull is not None:
            self.heading = surface_heading(state.R, np.asarray(env.hull.normal(state.x[0:3]), dtype=float))

    def internal(self) -> dict[str, float]:
        out = self.left.internal()
        out.update(self.right.internal())
        out["contact_normal_force_n"] = self.left.normal_force + self.right.normal_force
        out["attached"] = 1.0 if self.left.attached and self.right.attached else 0.0
        out["adhesion_margin_n"] = min(self.left.adhesion_margin, self.right.adhesion_margin)
        out["wheels_moment_nm"] = float(self.left.tau[4] + self.right.tau[4])
        out["heading_surface_rad"] = self.heading
        return out
