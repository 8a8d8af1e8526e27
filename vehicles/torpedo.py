"""A REMUS-100-class torpedo AUV: propeller, upper/lower rudders, a pair of stern planes.

Coefficients are Prestero's, T. Prestero (2001), "Verification of a six-degree
of freedom simulation model for the REMUS autonomous underwater vehicle",
MS thesis, MIT/WHOI: the vehicle data of Appendix A and the hydrodynamic
coefficients of Appendix C (Tables C.1 to C.10), with the body origin CO at
the centre of buoyancy, x forward, z down. The propeller and fin laws are
seed 001's (section 5.2) in :mod:`vehicles.forces.propeller` and
:mod:`vehicles.forces.fins`.

Model (Fossen 2021, eq. 10.137, on the hub of :class:`eaauvs.RigidBody`):

    (M_RB + M_A) nu_r_dot + C_RB(nu_r) nu_r + C_A(nu_r) nu_r = tau_restoring + tau_damping + tau_prop + tau_fins

- M_A is Prestero's Table C.5 (X_udot, Y_vdot, Y_rdot = N_vdot, Z_wdot,
  Z_qdot = M_wdot, K_pdot, M_qdot, N_rdot). The hub forms C_A(nu_r) from it
  (Fossen eq. 6.43), which reproduces the added-mass cross terms of Prestero's
  Tables C.6 to C.8 (X_wq = Z_wdot, Y_ur,a = X_udot, the Munk moments M_uw,a
  = -(Z_wdot - X_udot), N_uv,a, ...), so they are not listed again here.
- Damping is diagonal: Prestero's axial drag X_uu (App. C), crossflow drag
  Y_vv, Z_ww, M_qq, N_rr (Table C.2) and rolling resistance K_pp (Table C.3).
  Assumed simplifications, each a parameter:
    * Table C.2 prints Y_vv = -1.31e3 kg/m beside Z_ww = -1.31e2 kg/m; the
      hull is axisymmetric and Prestero's crossflow integral gives -1.31e2 for
      both, so Y_vv = Z_ww = -131 kg/m (the 1e3 is a typo).
    * the off-diagonal crossflow terms Y_rr, Z_qq, M_ww, N_vv (Table C.2)
      are left out: in a 15 deg rudder turn they are below 3 % of the
      diagonal ones;
    * Prestero's body lift (Table C.4: Y_uv = Z_uw = -28.6 kg/m,
      M_uw,b = -N_uv,b = -4.47 kg) is not modelled as lift; the fin lift
      (from the incidence at the fins) is the seed's law, not Table C.10;
    * linear damping Y_v = Z_w = -25 kg/s, M_q = N_r = -25 kg m^2/(s rad),
      K_p = -0.5, X_u = 0 (assumed). With the Munk moments of M_A and the
      fins alone the straight course is unstable in yaw and in pitch-heave
      (the largest eigenvalue is +0.67 1/s at 1.5 m/s); so is the linear
      sway-yaw model of Prestero's combined coefficients (Table B.1:
      Y_v N_r + (m u - Y_r) N_v < 0), which would make a zero-rudder torpedo
      settle into a turn. The linear terms stand for the body lift and the
      viscous damping left out above; they make the straight course stable
      from rest to 2 m/s (all eigenvalues of the linearisation have real
      parts below -0.05 1/s; tests/test_torpedo.py), unstable again from
      2.3 m/s, beyond the 1.55 m/s the propeller reaches at 1525 rpm. Set
      them to 0 for the bare model.
- Restoring: W = m g at r_g, B at the origin (Table A.3/A.4: z_g = 1.96 cm
  below the CB); the measured B = 308 N > W = 299 N (App. A) by default,
  ``buoyancy=None`` for a neutral vehicle. With the free surface (the
  default), B follows the submerged fraction of the hull's circular section
  (the 19.1 cm diameter, centred on the origin) as the hull rises through the
  surface (:mod:`vehicles.forces.restoring`), so the buoyant vehicle floats
  where B(z) = W: with its centre 8.3 cm below the surface, 1.3 cm of the
  hull above it.
- Propeller: seed 001's K_T/K_Q table. It is not REMUS's propeller; its
  diameter is chosen so that the table reproduces Prestero's cruise, X_prop
  = 3.86 N at 1500 rpm and u = 1.5 m/s (Table C.9): D = 0.067 m, with the
  wake fraction w = 0.2 (seed: 0.1 to 0.4; assumed). The torque of that law,
  0.06 N m at cruise, is a tenth of Prestero's measured K_prop = -0.543 N m;
  it is the seed's law and is kept. Shaft lag 1 s (Fossen 2021, remus100).
- Fins: Prestero's fin area 6.65e-3 m^2, span 8.57e-2 m and post at
  x = -0.638 m (App. A; also N_uudr / Y_uudr of Table C.10); NACA 0012
  section (e/c = 0.12), unswept; +-15 deg and a 0.2 s servo are assumed.

Length: Prestero's REMUS is 1.33 m long (the REMUS 100 of Fossen's
``remus100.py`` is 1.6 m); the coefficients are for the 1.33 m hull, so its
geometry is used (nose at x = +0.611 m, tail at x = -0.72 m).

Fast path: :class:`TorpedoBody` integrates the same contributors with the
hub's Runge-Kutta step compiled (``eaauvs.kinematics.rk4_for``) for a
derivative that calls the contributors' own kernels (``restoring_force``,
``damping_add``, ``propeller_kernel``, ``fin_kernel``) and the hub's
(``relative_velocity``, ``hub_derivative``, ``normalise_quaternion``), and
advances the actuators with their own ``lag_step``. It is used only when the
contributor list is the one it was built with; for any other, the body says
once which contributor its kernel does not know and runs the composed
:meth:`RigidBody.rk4`, which a test checks it against to 1e-12.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies
from pydantic import Field, PositiveFloat

from eaauvs import ActuatorSpec, Environment, ForceContributor, Plant, PlantParams, RigidBody, Sensor, initial_state
from eaauvs.kinematics import hub_derivative, normalise_quaternion, relative_velocity, rk4_for

from .forces.damping import Damping, damping_add
from .forces.fins import Fin, fin_kernel
from .forces.lag import lag_step
from .forces.propeller import RPM_TO_RPS, Propeller, propeller_kernel
from .forces.restoring import FreeSurface, Restoring, restoring_force
from .sensors import Dvl, Imu, PressureSensor, Sonar, power_sensors

__all__ = ["Torpedo", "TorpedoParams", "TorpedoBody", "build_torpedo", "simulate", "added_mass_matrix"]


class TorpedoParams(PlantParams):
    """REMUS (Prestero 2001) by default. Hydrodynamic derivatives are SNAME-signed, as in the thesis."""

    # -- mass, geometry (Prestero 2001, App. A) -------------------------------
    mass: PositiveFloat = Field(30.48, description="kg (W = m g = 299 N, App. A)")
    buoyancy: PositiveFloat | None = Field(
        308.0, description="N, measured B = 3.08e2 N (App. A); None: neutrally buoyant in the surface water")
    diameter: PositiveFloat = Field(0.191, description="m, hull diameter (App. A, Myring d = 19.1 cm)")
    free_surface: bool = Field(
        True, description="the buoyancy follows the submerged fraction of the hull's circular section (diameter, "
                          "centred on the origin) near the surface, so a buoyant hull floats; false: fully buoyant "
                          "at any depth")
    r_g: tuple[float, float, float] = Field((0.0, 0.0, 1.96e-2), description="m, CG from the CB (Table A.4)")
    r_b: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="m, CB: the origin (Table A.3)")
    I_xx: PositiveFloat = Field(1.77e-1, description="kg m^2, about the CB (App. A)")
    I_yy: PositiveFloat = Field(3.45, description="kg m^2, about the CB (App. A)")
    I_zz: PositiveFloat = Field(3.45, description="kg m^2, about the CB (App. A)")
    # -- added mass (Table C.5) ----------------------------------------------
    X_udot: float = Field(-9.30e-1, le=0.0, description="kg")
    Y_vdot: float = Field(-3.55e1, le=0.0, description="kg")
    Z_wdot: float = Field(-3.55e1, le=0.0, description="kg")
    K_pdot: float = Field(-7.04e-2, le=0.0, description="kg m^2/rad")
    M_qdot: float = Field(-4.88, le=0.0, description="kg m^2/rad")
    N_rdot: float = Field(-4.88, le=0.0, description="kg m^2/rad")
    Y_rdot: float = Field(1.93, description="kg m/rad (= N_vdot)")
    Z_qdot: float = Field(-1.93, description="kg m/rad (= M_wdot)")
    # -- quadratic damping (App. C, Tables C.2 and C.3) ------------------------
    X_uu: float = Field(-1.62, le=0.0, description="kg/m, axial drag (App. C)")
    Y_vv: float = Field(-1.31e2, le=0.0, description="kg/m, crossflow (Table C.2, = Z_ww; 1.31e3 there is a typo)")
    Z_ww: float = Field(-1.31e2, le=0.0, description="kg/m, crossflow (Table C.2)")
    K_pp: float = Field(-1.30e-1, le=0.0, description="kg m^2/rad^2, rolling resistance (Table C.3)")
    M_qq: float = Field(-1.88e2, le=0.0, description="kg m^2/rad^2, crossflow (Table C.2)")
    N_rr: float = Field(-9.40e1, le=0.0, description="kg m^2/rad^2, crossflow (Table C.2)")
    # -- linear damping (assumed, for stability: see the module docstring) ----
    X_u: float = Field(0.0, le=0.0, description="kg/s")
    Y_v: float = Field(-25.0, le=0.0, description="kg/s")
    Z_w: float = Field(-25.0, le=0.0, description="kg/s")
    K_p: float = Field(-0.5, le=0.0, description="kg m^2/(s rad)")
    M_q: float = Field(-25.0, le=0.0, description="kg m^2/(s rad)")
    N_r: float = Field(-25.0, le=0.0, description="kg m^2/(s rad)")
    # -- propeller (seed 001 law) ------------------------------------------------
    propeller_diameter: PositiveFloat = Field(0.067, description="m, fitted to Table C.9's cruise thrust")
    wake_fraction: float = Field(0.2, ge=0.0, lt=1.0, description="w, Va = (1 - w) u_r (seed: 0.1 to 0.4)")
    propeller_x: float = Field(-0.72, description="m, at the tail (1.33 m - 0.611 m behind the CB)")
    propeller_time_constant: float = Field(1.0, ge=0.0, description="s, shaft lag")
    propeller_roll_reaction: bool = Field(True, description="apply K = -Q to the hull")
    max_rpm: PositiveFloat = Field(1525.0, description="rpm")
    # -- fins (App. A; servo assumed) ---------------------------------------------
    fin_x: float = Field(-0.638, description="m, fin post from the CB")
    fin_area: PositiveFloat = Field(6.65e-3, description="m^2, each of the four fins")
    fin_span: PositiveFloat = Field(8.57e-2, description="m, each fin")
    fin_thickness_ratio: float = Field(0.12, ge=0.0, lt=0.5, description="e/c, NACA 0012")
    fin_max_deg: PositiveFloat = Field(15.0, le=45.0, description="deg, deflection limit")
    fin_time_constant: float = Field(0.2, ge=0.0, description="s, servo lag")


def added_mass_matrix(p: TorpedoParams) -> np.ndarray:
    """M_A, positive definite: minus Prestero's derivatives (Table C.5), symmetric (Y_rdot = N_vdot, ...)."""
    ma = -np.diag([p.X_udot, p.Y_vdot, p.Z_wdot, p.K_pdot, p.M_qdot, p.N_rdot])
    ma[1, 5] = ma[5, 1] = -p.Y_rdot
    ma[2, 4] = ma[4, 2] = -p.Z_qdot
    return ma


@njit(cache=True)
def _derivative(x: np.ndarray, stage: int, args: tuple) -> np.ndarray:
    """x_dot with the torpedo's contributors (:meth:`RigidBody.derivative`): each one's own kernel, summed in
    the list's order, then the hub's. ``args``: see :meth:`TorpedoBody._args`; ``cur[stage]`` is the current
    at the stage's time.

    sc = (m, W, B, rho, n_rps, D, w, J_max, roll_sign, hull height, section); the f_ arrays hold every fin's
    surfaces (fin j's are rows ``fin_start[j]:fin_start[j + 1]``), deflected by f_delta: ``fin_kernel`` sums
    them in one call (the fins' sum, in the order of their surfaces).
    """
    cur, minv, mm, sc, r_g, r_b, d_lin, d_quad, ct, cq, p_pos, f_delta, f_hinge, f_normal, f_coef, fin_start = args
    r, nu_r = relative_velocity(x, cur[stage])
    rho = sc[3]
    tau = restoring_force(r, x[2], sc[1], sc[2], r_g, r_b, sc[9], sc[10])  # Restoring
    damping_add(d_lin, d_quad, nu_r, tau)  # Damping: each contributor added in the list's order
    b = propeller_kernel(nu_r, sc[4], rho, sc[5], sc[6], sc[7], ct, cq, p_pos, sc[8])  # Propeller
    c = fin_kernel(nu_r, rho, f_delta, f_hinge, f_normal, f_coef)  # the Fins
    for i in range(6):
        tau[i] += b[i]
        tau[i] += c[i]
    return hub_derivative(minv, mm, x, r, nu_r, tau)


_rk4 = rk4_for(_derivative)  # the hub's RK4 on this derivative


@njit(cache=True)
def _step(x, h, cur, minv, mm, sc, r_g, r_b, d_lin, d_quad, ct, cq, p_pos, f_delta, f_hinge, f_normal, f_coef,
          fin_start):
    """:meth:`RigidBody.rk4` with the torpedo's contributors: one RK4 step, the quaternion renormalised."""
    args = (cur, minv, mm, sc, r_g, r_b, d_lin, d_quad, ct, cq, p_pos, f_delta, f_hinge, f_normal, f_coef, fin_start)
    return normalise_quaternion(_rk4(x, h, args))


@njit(cache=True)
def _tick(x, h, steps, cur, minv, mm, sc, r_g, r_b, d_lin, d_quad, ct, cq, p_pos, f_delta, f_hinge, f_normal,
          f_coef, fin_start, fins, fin_cmd, fin_lag, prop, prop_cmd, prop_lag):
    """``steps`` of :func:`_step`, each followed by the actuators' ``advance`` (:func:`lag_step`), as the step
    loop does.

    cur[2k], cur[2k + 1], cur[2k + 2]: the currents at t_k, t_k + h/2, t_k + h. ``fins``/``prop`` hold the
    deflections (rad) and the rpm and are updated in place; a lag factor NO_LAG means no lag. f_delta (the
    deflection of each fin's surfaces) and sc[4] (the propeller's rev/s) are set here before each step.
    """
    for k in range(steps):
        sc[4] = prop[0] * RPM_TO_RPS
        for j in range(fins.shape[0]):
            for i in range(fin_start[j], fin_start[j + 1]):
                f_delta[i] = fins[j]
        args = (cur[2 * k:2 * k + 3], minv, mm, sc, r_g, r_b, d_lin, d_quad, ct, cq, p_pos, f_delta, f_hinge,
                f_normal, f_coef, fin_start)
        x = normalise_quaternion(_rk4(x, h, args))
        # Propeller.advance, then each Fin.advance (the contributors' order; restoring and damping have none)
        prop[0] = lag_step(prop[0], prop_cmd, prop_lag)
        for j in range(fins.shape[0]):
            fins[j] = lag_step(fins[j], fin_cmd[j], fin_lag[j])
    return x


class TorpedoBody(RigidBody):
    """The hub with a compiled RK4 step for exactly these contributors (any other list: the composed path)."""

    def __init__(self, mass: float, r_g: Sequence[float], i_g: np.ndarray, added_mass: np.ndarray,
                 restoring: Restoring, damping: Damping, propeller: Propeller, fins: Sequence[Fin]) -> None:
        super().__init__(mass, r_g, i_g, added_mass)
        self.restoring, self.damping, self.propeller, self.fins = restoring, damping, propeller, tuple(fins)
        self.contributors: list[ForceContributor] = [restoring, damping, propeller, *fins]
        self._parts = tuple(self.contributors)
        self._f_hinge = np.ascontiguousarray(np.vstack([f.hinge for f in fins]))
        self._f_normal = np.ascontiguousarray(np.vstack([f.normal for f in fins]))
        self._f_coef = np.ascontiguousarray(np.vstack([f.coef for f in fins]))
        self._f_delta = np.zeros(self._f_hinge.shape[0])
        self._fin_start = np.cumsum([0] + [f.surfaces for f in fins]).astype(np.int64)
        self._fin_rows = [(f, slice(int(a), int(b))) for f, a, b in zip(fins, self._fin_start, self._fin_start[1:])]
        self._sc = np.zeros(11)
        self._sc[0] = self.m
        self._fins = np.zeros(len(self.fins))
        self._fin_cmd = np.zeros(len(self.fins))
        self._fin_lag = np.zeros(len(self.fins))
        self._prop = np.zeros(1)
        self._cur = np.empty((0, 3))
        self._cur3 = np.empty((3, 3))
        self._cur3_of: np.ndarray | None = None  # the constant current _cur3 holds in every row, if any
        self._loaded_for: tuple[Any, ...] | None = None  # what _constants were computed for
        self._cur_of: np.ndarray | None = None  # the constant current _cur holds in every row, if any

    def fused(self, contributors: Sequence[ForceContributor]) -> bool:
        """True when ``contributors`` is this body's own list (and the water's density does not vary with depth:
        the free surface's fraction is in the kernel). Otherwise the composed path runs, and a contributor the
        kernel does not know is said once (:meth:`RigidBody.fast_path_declined`)."""
        if tuple(contributors) == self._parts and not self.restoring.pressure_dependent:
            return True
        own = set(map(id, self._parts))
        unknown = next((c for c in contributors if id(c) not in own), None)
        if unknown is not None:
            self.fast_path_declined("torpedo", unknown)
        elif self.restoring.pressure_dependent:
            self.fast_path_declined("torpedo", why="its fused kernel takes a buoyancy that does not vary with depth")
        return False

    def _args(self, cur: np.ndarray, sc: np.ndarray) -> tuple:
        r, d, p = self.restoring, self.damping, self.propeller
        return (cur, self.M_inv, self.M, sc, r.r_g, r.r_b, d.d_lin, d.d_quad, p.ct, p.cq, p.position, self._f_delta,
                self._f_hinge, self._f_normal, self._f_coef, self._fin_start)

    def _constants(self, env: Environment) -> np.ndarray:
        """sc = (m, W, B, rho, -, D, w, J_max, roll_sign, hull height, section), computed again only when the
        water, gravity or those parameters change (a tick would otherwise spend a microsecond on them); B is
        the fully submerged buoyancy, which the kernel multiplies by the free surface's fraction."""
        r, pr = self.restoring, self.propeller
        key = (env, env.g, env.rho, r.mass, r.volume, r.hull_height, r.section, pr.diameter, pr.wake, pr.j_max,
               pr.roll_sign)
        sc = self._sc
        if key != self._loaded_for:
            sc[1] = r.mass * env.g
            sc[2] = r.buoyancy(env, 0.0)
            sc[3] = env.rho
            sc[5], sc[6], sc[7], sc[8] = pr.diameter, pr.wake, pr.j_max, pr.roll_sign
            sc[9], sc[10] = r.hull_height, r.section
            self._loaded_for = key
        return sc

    def integrate_tick(self, t: float, x: np.ndarray, h: float, steps: int, inputs: dict[str, float],
                       env: Environment, contributors: Sequence[ForceContributor],
                       internal: dict[str, float]) -> np.ndarray | None:
        """``steps`` RK4 steps, each followed by the contributors' ``advance``, as :meth:`Plant.step` does.

        The same kernels in the same order as ``rk4`` then ``advance`` step by step, in one compiled call
        (``_tick``): what does not change within a tick (gravity, the fully submerged buoyancy, density,
        the propeller's constants, the commands, the currents at the step times) is loaded once, and no
        :class:`PlantState` is built between steps: none of these contributors reads it in ``advance``. None
        when the contributors are not this body's own (the plant then runs its generic loop).
        """
        if not self.fused(contributors):
            return None
        sc = self._constants(env)  # the kernel sets the rev/s and the deflections before each step
        pr, fins = self.propeller, self.fins
        r, d = self.restoring, self.damping
        # the currents at t_k, t_k + h/2 and t_k + h, with t_k accumulated as the step loop does (t += h)
        cur = self._cur
        if cur.shape[0] != 2 * steps + 1:
            cur = self._cur = np.empty((2 * steps + 1, 3))
            self._cur_of = None
        constant = env.constant_current
        if constant is None:
            self._cur_of = None
            current = env.current_ned
            half = 0.5 * h
            tk = t
            cur[0] = current(tk)
            for k in range(steps):
                cur[2 * k + 1] = current(tk + half)
                cur[2 * k + 2] = current(tk + h)
                tk += h
        elif self._cur_of is not constant:  # a current that does not vary: the same rows every tick
            cur[:] = constant
            self._cur_of = constant
        prop, fstate, fcmd, flag = self._prop, self._fins, self._fin_cmd, self._fin_lag
        prop[0] = pr.n_rpm
        for j, f in enumerate(fins):
            lim = f.max_deflection
            fstate[j] = f.delta
            fcmd[j] = min(lim, max(-lim, float(inputs.get(f.input_name, 0.0))))
            flag[j] = f.lag_factor(h)
        x = _tick(x, h, steps, cur, self.M_inv, self.M, sc, r.r_g, r.r_b, d.d_lin, d.d_quad, pr.ct, pr.cq,
                  pr.position, self._f_delta, self._f_hinge, self._f_normal, self._f_coef, self._fin_start, fstate,
                  fcmd, flag, prop, float(inputs.get(pr.input_name, 0.0)), pr.lag_factor(h))
        pr.n_rpm = float(prop[0])
        for j, f in enumerate(fins):
            f.delta = float(fstate[j])
            f._delta.fill(f.delta)
        return x

    def rk4(self, t: float, x: np.ndarray, h: float, inputs: dict[str, float], env: Environment,
            contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        if not self.fused(contributors):
            return super().rk4(t, x, h, inputs, env, contributors, internal)
        sc = self._constants(env)
        sc[4] = self.propeller.n_rpm * RPM_TO_RPS
        for f, rows in self._fin_rows:
            self._f_delta[rows] = f.delta
        cur = self._cur3
        constant = env.constant_current
        if constant is None:
            cur[0], cur[1], cur[2] = env.current_ned(t), env.current_ned(t + 0.5 * h), env.current_ned(t + h)
            self._cur3_of = None
        elif constant is not self._cur3_of:  # a current that does not vary: the same rows every step
            cur[:] = constant
            self._cur3_of = constant
        return _step(x, h, *self._args(cur, sc))


def build_torpedo(params: TorpedoParams | None = None,
                  env: Environment | None = None) -> tuple[TorpedoBody, list[ForceContributor], Environment]:
    """The body, its contributors (restoring, damping, propeller, rudder, stern_plane) and the environment.

    No agent context needed: for tests, benchmarks and :func:`simulate`.
    """
    p = params if params is not None else TorpedoParams()
    env = env if env is not None else Environment()
    r_g = np.asarray(p.r_g, dtype=float)
    # Prestero's inertia is about the CB (the origin); the hub wants it about the CG: I_g = I_o + m S(r_g)^2
    s = np.array([[0.0, -r_g[2], r_g[1]], [r_g[2], 0.0, -r_g[0]], [-r_g[1], r_g[0], 0.0]])
    i_g = np.diag([p.I_xx, p.I_yy, p.I_zz]) + p.mass * (s @ s)
    volume = None if p.buoyancy is None else p.buoyancy / (env.rho * env.g)
    surface = FreeSurface(p.diameter, "circle") if p.free_surface else None
    restoring = Restoring(p.mass, r_g, p.r_b, volume=volume, surface=surface)
    damping = Damping(linear=[-p.X_u, -p.Y_v, -p.Z_w, -p.K_p, -p.M_q, -p.N_r],
                      quadratic=[-p.X_uu, -p.Y_vv, -p.Z_ww, -p.K_pp, -p.M_qq, -p.N_rr])
    propeller = Propeller(p.propeller_diameter, p.wake_fraction, (p.propeller_x, 0.0, 0.0),
                          p.propeller_time_constant, p.propeller_roll_reaction)
    arm = 0.5 * p.diameter + 0.5 * p.fin_span  # mid-span of each fin from the hull axis
    fin = dict(area=p.fin_area, span=p.fin_span, thickness_ratio=p.fin_thickness_ratio,
               max_deflection=math.radians(p.fin_max_deg), time_constant=p.fin_time_constant)
    rudder = Fin("rudder", "rudder_rad", [(p.fin_x, 0.0, -arm), (p.fin_x, 0.0, arm)], (0.0, 1.0, 0.0), **fin)
    stern = Fin("stern_plane", "stern_plane_rad", [(p.fin_x, arm, 0.0), (p.fin_x, -arm, 0.0)], (0.0, 0.0, -1.0),
                **fin)
    body = TorpedoBody(p.mass, r_g, i_g, added_mass_matrix(p), restoring, damping, propeller, (rudder, stern))
    return body, body.contributors, env


def simulate(params: TorpedoParams | None, inputs: Mapping[str, float], duration: float, dt: float | None = None,
             *, x0: np.ndarray | None = None, env: Environment | None = None, only: Sequence[str] | None = None,
             every: int = 1, settled: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Integrate with ``inputs`` held, as :meth:`Plant.step` does (RK4, then each contributor's ``advance``).

    ``only``: keep the contributors of these names; ``settled``: start the
    actuators at their commands. Returns (t, X) sampled every ``every`` steps,
    X of shape (n, 13). Pure: nothing outside is mutated.
    """
    p = params if params is not None else TorpedoParams()
    body, contributors, env = build_torpedo(p, env)
    if only is not None:
        contributors = [c for c in contributors if c.name in only]
    u = {"n_rpm": 0.0, "rudder_rad": 0.0, "stern_plane_rad": 0.0, **inputs}
    if settled:
        body.propeller.n_rpm = u["n_rpm"]
        for f in body.fins:
            f.set_deflection(u[f.input_name])
    h = p.integration_step if dt is None else dt
    x = initial_state() if x0 is None else np.array(x0, dtype=float)
    n = int(round(duration / h))
    ts, xs = [0.0], [x]
    internal: dict[str, float] = {}
    t = 0.0
    for k in range(1, n + 1):
        x = body.rk4(t, x, h, u, env, contributors, internal)
        t = k * h
        s = body.state(t, x, env, internal)
        for c in contributors:
            c.advance(h, s, u, env)
        if k % every == 0:
            ts.append(t)
            xs.append(x)
    return np.array(ts), np.array(xs)


class Torpedo(Plant):
    """REMUS-class torpedo (Prestero 2001): propeller (n_rpm), rudders (rudder_rad), stern planes (stern_plane_rad)."""

    Params = TorpedoParams
    # The envelope's hold and surface keep way on: the planes steer and hold depth only through the water.
    # Holding 10 m on torpedo-autopilot with Prestero's 9 N of buoyancy, from 1.2 m/s: at a 0.5 m/s setpoint
    # it rises (the planes saturate; at 1.8 m after 100 s, still rising), at 0.7 m/s it rises 0.5 m before it
    # holds, at 1.0 m/s it holds within 0.15 m (0.92 m/s reached, the planes at -11 deg). No station: a
    # torpedo cannot hover over a point.
    safety_defaults = {"hold_speed_m_s": 1.0, "surface_speed_m_s": 1.0, "hold_position": False}

    def build(self, env: Environment) -> tuple[RigidBody, list[ForceContributor]]:
        body, contributors, _ = build_torpedo(self.params, env)  # type: ignore[arg-type]
        return body, contributors

    def actuators(self) -> list[ActuatorSpec]:
        p: TorpedoParams = self.params  # type: ignore[assignment]
        d = math.radians(p.fin_max_deg)
        return [ActuatorSpec("n_rpm", "rpm", -p.max_rpm, p.max_rpm, 0.0),
                ActuatorSpec("rudder_rad", "rad", -d, d, 0.0),
                ActuatorSpec("stern_plane_rad", "rad", -d, d, 0.0)]

    def sensor_models(self) -> list[Sensor]:
        """IMU, depth, DVL, altimeter (sonar looking down), battery, leak, housing pressure, the
        forward-looking obstacle sonar ``sonar_forward`` in the nose, and the INS ``ins`` (off unless a mission
        enables it); each added one is last, so the others keep their seeds."""
        from .sensors import forward_sonar  # here, so that only this list changes
        from .sensors.ins import Ins

        return [Imu(), PressureSensor(), Dvl(), Sonar(), *power_sensors(), forward_sonar((0.6, 0.0, 0.0)), Ins()]
