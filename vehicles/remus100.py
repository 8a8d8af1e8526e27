"""REMUS 100 as modelled by Fossen, on the rigid-body hub (vehicle ``remus100``).

A reproduction of the REMUS 100 of Fossen's PythonVehicleSimulator
(``vehicles/remus100.py``, ``lib/gnc.py``, MIT licence; Fossen 2021,
*Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed.),
written from the facts in ``shared/reference/remus100-fossen.md``: it
integrates the same continuous-time equations

    nu_dot = Dnu_c + M^-1 (tau + tau_liftdrag + tau_crossflow - (C_RB + C_A + D) nu_r - g(eta)),

with M = M_RB + M_A of a prolate spheroid (Lamb's k-factors), C_A with the
Munk entries zeroed, D with exp(-3 U_r) on D11 and D22, hull lift/drag,
cross-flow drag strips, fins, a propeller linear in J (roll torque K/10,
thrust deduction) and first-order actuator lags (0.1 s fins, 1.0 s rpm,
|delta| <= 15 deg, |n| <= 1525 rpm, the lag *state* saturated before use and
before integration). Composition on the hub:

- shared: :class:`eaauvs.RigidBody` (M, C_RB, C_A, kinematics),
  :class:`~vehicles.forces.Restoring` (W = B = m g, CG 2 cm below the CO;
  ``buoyancy_n`` for a buoyant vehicle), with a free surface: near the
  surface B follows the submerged fraction of the hull's circular section
  (the 19 cm diameter, centred on the CO), so a buoyant REMUS floats; a
  neutral one released at z = 0, half out of the water, drops in and, with
  Fossen's light heave damping, comes to rest at 2.1 m
  (:mod:`vehicles.forces.restoring`);
- :mod:`vehicles.forces.remus_hydro`: fading linear damping, hull lift/drag,
  cross-flow drag, and :class:`~vehicles.forces.remus_hydro.ZeroedMunkTerms`
  which turns the hub's general C_A into the reference's (see its docstring);
- :mod:`vehicles.forces.remus_actuators`: fins and propeller, whose lag states
  :class:`Remus100Body` appends to the hub's state (x[13:16] = rudder_rad,
  stern_plane_rad, n_rpm) so that RK4 integrates them in every stage.

Inputs (actuators): ``rudder_rad``, ``stern_plane_rad``, ``n_rpm``.

**Current.** Fossen takes a speed V_c and direction beta_c and uses
u_c = V_c cos(beta_c - psi), v_c = V_c sin(beta_c - psi), w_c = 0, with
Dnu_c = [r v_c, -r u_c, 0, 0, 0, 0]. That is the NED current
(V_c cos beta_c, V_c sin beta_c, 0) flowing *towards* beta_c, as in our
:class:`eaauvs.Environment` (``current_direction = beta_c``):
his standard case beta_c = 170 deg is ``direction_deg: 170`` in a mission. The projection uses the yaw
only (roll and pitch ignored); ``current_model="fossen"`` (the default)
keeps that, ``"hub"`` uses the hub's exact R^T v_c and v_c x omega instead.

**Fossen's model has no free surface**: his vehicle is fully buoyant at any
depth, and his runs start from rest at z = 0. Below z = diam/2 the two
models are the same equations (the submerged fraction is exactly 1 there,
and B * 1.0 is B); from his initial state, compare with ``free_surface=False`` (as
``Remus100Params(free_surface=False)``), or start both deeper than the
radius.

**How to compare with PythonVehicleSimulator**: :mod:`vehicles.remus100_fossen`
(:func:`~vehicles.remus100_fossen.simulate`, fixed commands from rest, with
no agent, runtime or bus).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Mapping, Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies
from pydantic import Field, PositiveFloat, PositiveInt

from eaauvs import (STATE_SIZE, ActuatorSpec, Environment, ForceContributor, Plant, PlantParams, PlantState, RigidBody,
                    rk4_increment)
from eaauvs.kinematics import coriolis_times, euler_to_quat, normalise_quaternion, quat_derivative, quat_to_rotation
from eaauvs.kinematics import rk4_for

from .forces.remus_actuators import LaggedContributor, RemusFins, RemusPropeller, lag_rates, saturate
from .forces.remus_actuators import fin_forces, propeller_force
from .forces.remus_hydro import CrossFlowDrag, FadingLinearDamping, HullLiftDrag, ZeroedMunkTerms
from .forces.remus_hydro import cross_flow_drag, fading_linear_damping, hull_lift_drag, zeroed_munk_terms
from .forces.restoring import FreeSurface, Restoring, restoring_force
from .sensors import Dvl, Imu, PressureSensor, Sensor, Sonar, power_sensors

__all__ = ["Remus100", "Remus100Params", "Remus100Body", "build_remus100", "fossen_environment", "spheroid_mass"]

FOSSEN = "PythonVehicleSimulator vehicles/remus100.py"


class Remus100Params(PlantParams):
    """Defaults are Fossen's REMUS 100 (facts file ``shared/reference/remus100-fossen.md``)."""

    integration_step: PositiveFloat = Field(0.02, le=0.1, description=f"s; Fossen's sampleTime ({FOSSEN})")
    rho_kg_m3: PositiveFloat = Field(1026.0, description=f"design density for the mass and added mass ({FOSSEN}); "
                                     "the forces use the environment's density")
    length_m: PositiveFloat = Field(1.6, description=f"L, hull length ({FOSSEN})")
    diameter_m: PositiveFloat = Field(0.19, description=f"hull diameter ({FOSSEN})")
    cg_m: tuple[float, float, float] = Field((0.0, 0.0, 0.02), description=f"r_bg from the CO ({FOSSEN})")
    cb_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description=f"r_bb from the CO ({FOSSEN})")
    buoyancy_n: PositiveFloat | None = Field(
        None, description=f"B, N, fully submerged; None: neutral, B = W = m g ({FOSSEN})")
    free_surface: bool = Field(
        True, description="B follows the submerged fraction of the hull's circular section (diameter_m, centred on "
                          "the CO) near the surface; false: fully buoyant at any depth, as Fossen's model")
    roll_added_inertia_ratio: float = Field(0.3, ge=0.0, description=f"MA44 = ratio * Ix ({FOSSEN})")
    surge_time_constant_s: PositiveFloat = Field(20.0, description=f"D11 = M11 / T ({FOSSEN})")
    sway_time_constant_s: PositiveFloat = Field(20.0, description=f"D22 = M22 / T, and heave D33 = M33 / T ({FOSSEN})")
    roll_damping_ratio: float = Field(0.3, ge=0.0, description=f"D44 = M44 2 zeta w_roll ({FOSSEN})")
    pitch_damping_ratio: float = Field(0.8, ge=0.0, description=f"D55 = M55 2 zeta w_pitch ({FOSSEN})")
    yaw_time_constant_s: PositiveFloat = Field(1.0, description=f"D66 = M66 / T ({FOSSEN})")
    damping_fade_s_per_m: float = Field(3.0, ge=0.0, description=f"D11, D22 times exp(-k U_r) ({FOSSEN})")
    hull_drag_coefficient: PositiveFloat = Field(
        0.42, description=f"Cd on the frontal area: CD_0 = Cd pi b^2 / S ({FOSSEN})")
    wetted_area_ratio: PositiveFloat = Field(0.7, description=f"S = ratio L diam ({FOSSEN})")
    oswald_efficiency: PositiveFloat = Field(0.7, description="e of CD = CD_0 + CL^2 / (pi e AR) (Fossen gnc.py)")
    cross_flow_cd_2d: PositiveFloat = Field(
        1.197729, description="Hoerner's 2-D cross-flow drag at B/2T = 0.5 (Fossen gnc.py Hoerner(B, T))")
    cross_flow_strips: PositiveInt = Field(20, description="L/n strips, n + 1 stations (Fossen gnc.py crossFlowDrag)")
    fin_area_m2: PositiveFloat = Field(0.00665, description=f"per fin; A_r = A_s = 2 fins ({FOSSEN})")
    cl_delta_rudder: PositiveFloat = Field(0.5, description=f"rudder lift slope, 1/rad ({FOSSEN})")
    cl_delta_stern: PositiveFloat = Field(0.7, description=f"stern-plane lift slope, 1/rad ({FOSSEN})")
    fin_x_m: float | None = Field(None, description=f"x_r = x_s of the fins; None: -L/2 ({FOSSEN})")
    fin_max_deg: PositiveFloat = Field(15.0, le=90.0, description=f"|delta_r|, |delta_s| limit ({FOSSEN})")
    fin_time_constant_s: PositiveFloat = Field(0.1, description=f"both fins' lag ({FOSSEN})")
    n_max_rpm: PositiveFloat = Field(1525.0, description=f"|n| limit ({FOSSEN})")
    rpm_time_constant_s: PositiveFloat = Field(1.0, description="propeller-speed lag (facts file)")
    propeller_diameter_m: PositiveFloat = Field(0.14, description=f"D, 5.5 in ({FOSSEN})")
    thrust_deduction: float = Field(0.1, ge=0.0, lt=1.0, description=f"t ({FOSSEN})")
    propeller_va_over_u: PositiveFloat = Field(0.944, description=f"Va = ratio U, i.e. 1 - w ({FOSSEN})")
    kt_0: float = Field(0.4566, description=f"KT at J = 0, Wageningen B-series fit ({FOSSEN})")
    kq_0: float = Field(0.0700, description=f"KQ at J = 0 ({FOSSEN})")
    kt_max: float = Field(0.1798, description=f"KT at J_max ({FOSSEN})")
    kq_max: float = Field(0.0312, description=f"KQ at J_max ({FOSSEN})")
    j_max: PositiveFloat = Field(0.6632, description=f"J_max = 0.944 2.5 / (0.14 1525/60) ({FOSSEN})")
    propeller_roll_torque_scale: float = Field(0.1, ge=0.0, description=f"K = scale K_prop, a calibration ({FOSSEN})")
    current_model: Literal["fossen", "hub"] = Field(
        "fossen", description="fossen: yaw-only projection, Dnu_c = [r v_c, -r u_c, 0..]; hub: R^T v_c, v_c x w")
    keep_munk_terms: bool = Field(False, description="True: the hub's full C_A (Fossen zeroes the Munk entries)")
    fused: bool = Field(True, description="one numba kernel per step; False: the contributor composition")


@dataclass(frozen=True)
class SpheroidMass:
    m: float  # kg
    r_g: np.ndarray  # m
    r_b: np.ndarray  # m
    i_g: np.ndarray  # kg m^2 about the CG, 3x3
    ma: np.ndarray  # 6x6 added mass


def spheroid_mass(p: Remus100Params) -> SpheroidMass:
    """Mass, inertia and Lamb's added mass of the prolate spheroid a = L/2, b = diam/2 (facts, "Mass")."""
    a, b = p.length_m / 2.0, p.diameter_m / 2.0
    if b >= a:
        raise ValueError(f"a prolate spheroid needs the length ({p.length_m} m) above the diameter ({p.diameter_m} m)")
    m = 4.0 / 3.0 * math.pi * p.rho_kg_m3 * a * b * b
    ix = 2.0 / 5.0 * m * b * b
    iy = 1.0 / 5.0 * m * (a * a + b * b)
    e = math.sqrt(1.0 - (b / a) ** 2)
    log = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e * e) / e ** 3 * (0.5 * log - e)
    beta0 = 1.0 / e ** 2 - (1.0 - e * e) / (2.0 * e ** 3) * log
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    k_prime = e ** 4 * (beta0 - alpha0) / ((2.0 - e * e) * (2.0 * e * e - (2.0 - e * e) * (beta0 - alpha0)))
    ma = np.diag([m * k1, m * k2, m * k2, p.roll_added_inertia_ratio * ix, k_prime * iy, k_prime * iy])
    return SpheroidMass(m, np.array(p.cg_m, dtype=float), np.array(p.cb_m, dtype=float), np.diag([ix, iy, iy]), ma)


# -- kernels shared by the contributor composition and the fused path ------------------------------------------


@njit(cache=True)
def _relative(x: np.ndarray, current_ned: np.ndarray, fossen: bool) -> tuple:
    """R(q), nu_r and Dnu_c (the current's rate in the body frame) for the chosen current model."""
    r = quat_to_rotation(x[3:7])
    nu_r = x[7:13].copy()
    dnu_c = np.zeros(6)
    if fossen:  # u_c = V_c cos(beta_c - psi), v_c = V_c sin(beta_c - psi), w_c = 0
        psi = math.atan2(r[1, 0], r[0, 0])
        c, s = math.cos(psi), math.sin(psi)
        u_c = c * current_ned[0] + s * current_ned[1]
        v_c = -s * current_ned[0] + c * current_ned[1]
        nu_r[0] -= u_c
        nu_r[1] -= v_c
        dnu_c[0] = x[12] * v_c
        dnu_c[1] = -x[12] * u_c
    else:  # the hub's: v_c,b = R^T v_c, d/dt v_c,b = v_c,b x omega
        vc = r.T @ current_ned
        nu_r[0:3] -= vc
        p, q, rr = x[10], x[11], x[12]
        dnu_c[0] = vc[1] * rr - vc[2] * q
        dnu_c[1] = vc[2] * p - vc[0] * rr
        dnu_c[2] = vc[0] * q - vc[1] * p
    return r, nu_r, dnu_c


@njit(cache=True)
def _accel(minv: np.ndarray, mm: np.ndarray, nu_r: np.ndarray, tau: np.ndarray, dnu_c: np.ndarray) -> np.ndarray:
    """nu_dot = Dnu_c + M^-1 (tau - C_RB(nu_r) nu_r - C_A(nu_r) nu_r), C from the hub's ``coriolis_times``."""
    f = tau - coriolis_times(mm, nu_r)
    acc = dnu_c.copy()
    for i in range(6):
        for j in range(6):
            acc[i] += minv[i, j] * f[j]
    return acc


@njit(cache=True)
def _assemble(x: np.ndarray, r: np.ndarray, nu_dot: np.ndarray, lag_dot: np.ndarray) -> np.ndarray:
    dx = np.empty(x.shape[0])
    for i in range(3):  # p_dot = R v, written out (a BLAS call costs more than the product)
        dx[i] = r[i, 0] * x[7] + r[i, 1] * x[8] + r[i, 2] * x[9]
    dx[3:7] = quat_derivative(x[3:7], x[10:13])
    dx[7:13] = nu_dot
    dx[13:] = lag_dot
    return dx


@njit(cache=True)
def _with_saturated_lags(x: np.ndarray, limit: np.ndarray) -> np.ndarray:
    y = x.copy()
    y[STATE_SIZE:] = saturate(x[STATE_SIZE:], limit)
    return y


# The fused path's parameters, packed in one float array ``k`` (indices below).
# K_VOL: the displaced volume (m^3; 0: neutral, B = m g); K_SURF: the hull's height (m) and its section's code.
K_M, K_RG, K_RB, K_D, K_FADE, K_HULL, K_CF, K_MUNK, K_FIN, K_PROP, K_LIM, K_TAU, K_FOSSEN, K_VOL, K_SURF, K_SIZE = (
    0, 1, 4, 7, 13, 14, 19, 23, 24, 32, 42, 45, 48, 49, 50, 52)


@njit(cache=True)
def _derivative(x: np.ndarray, stage: int, args: tuple) -> np.ndarray:
    """x_dot with the contributors of :func:`build_remus100`: each one's own kernel, summed in the list's
    order, as :meth:`Remus100Body.composed_derivative` sums them. ``args`` = (cmd, cur, rho, g, M^-1, M_A,
    M, k); ``cur[stage]`` is the current at the stage's time."""
    cmd, cur, rho, g, minv, ma, mm, k = args
    r, nu_r, dnu_c = _relative(x, cur[stage], k[K_FOSSEN] != 0.0)
    weight = k[K_M] * g
    buoyancy = weight if k[K_VOL] == 0.0 else rho * g * k[K_VOL]  # Restoring.buoyancy
    tau = restoring_force(r, x[2], weight, buoyancy, k[K_RG:K_RG + 3], k[K_RB:K_RB + 3], k[K_SURF],
                          k[K_SURF + 1])
    tau += fading_linear_damping(nu_r, k[K_D:K_D + 6], k[K_FADE])
    tau += hull_lift_drag(nu_r, rho, k[K_HULL], k[K_HULL + 1], k[K_HULL + 2], k[K_HULL + 3], k[K_HULL + 4])
    tau += cross_flow_drag(nu_r, rho, k[K_CF], k[K_CF + 1], k[K_CF + 2], int(k[K_CF + 3]))
    if k[K_MUNK] != 0.0:
        tau += zeroed_munk_terms(nu_r, ma)
    f = K_FIN
    tau += fin_forces(nu_r, rho, x[13], x[14], k[f], k[f + 1], k[f + 2], k[f + 3], k[f + 4], k[f + 5], k[f + 6],
                      k[f + 7])
    f = K_PROP
    tau += propeller_force(x[7:10], rho, x[15], k[f], k[f + 1], k[f + 2], k[f + 3], k[f + 4], k[f + 5], k[f + 6],
                           k[f + 7], k[f + 8], k[f + 9])
    nu_dot = _accel(minv, mm, nu_r, tau, dnu_c)
    return _assemble(x, r, nu_dot, lag_rates(x[13:16], cmd, k[K_LIM:K_LIM + 3], k[K_TAU:K_TAU + 3]))


_rk4 = rk4_for(_derivative)  # the hub's RK4 on this derivative


@njit(cache=True)
def _fused_rk4(x: np.ndarray, h: float, cmd: np.ndarray, cur: np.ndarray, rho: float, g: float, minv: np.ndarray,
               ma: np.ndarray, mm: np.ndarray, k: np.ndarray) -> np.ndarray:
    """:meth:`Remus100Body.rk4` on the fused derivative: the lags saturated, one RK4 step, the quaternion
    renormalised."""
    args = (cmd, cur, rho, g, minv, ma, mm, k)
    return normalise_quaternion(_rk4(_with_saturated_lags(x, k[K_LIM:K_LIM + 3]), h, args))


@njit(cache=True)
def _semi_implicit(x: np.ndarray, dx: np.ndarray, h: float) -> np.ndarray:
    """nu and the lags forward with the old state's rates, then the pose with the new nu (Fossen's order)."""
    y = x.copy()
    y[7:] = x[7:] + h * dx[7:]
    r = quat_to_rotation(x[3:7])
    for i in range(3):
        y[i] = x[i] + h * (r[i, 0] * y[7] + r[i, 1] * y[8] + r[i, 2] * y[9])
    y[3:7] = x[3:7] + h * quat_derivative(x[3:7], y[10:13])
    return normalise_quaternion(y)


@njit(cache=True)
def _fused_semi_implicit(x: np.ndarray, h: float, cmd: np.ndarray, cur: np.ndarray, rho: float, g: float,
                         minv: np.ndarray, ma: np.ndarray, mm: np.ndarray, k: np.ndarray) -> np.ndarray:
    x = _with_saturated_lags(x, k[K_LIM:K_LIM + 3])
    return _semi_implicit(x, _derivative(x, 0, (cmd, cur, rho, g, minv, ma, mm, k)), h)


# -- the body --------------------------------------------------------------------------------------------------


class Remus100Body(RigidBody):
    """The hub with the actuator-lag states appended, and Fossen's current model.

    State: the hub's 13 values, then the lag states of ``lagged`` in order
    (x[13:16] = rudder_rad, stern_plane_rad, n_rpm for :func:`build_remus100`).
    Each step first saturates the lag states ("before integration"); the
    contributors saturate them again before use, which matters only inside
    RK4 stages when a command lies outside the limits. ``fuse`` enables the
    hub's RK4 compiled for the fused derivative (each contributor's own
    kernel) for the exact contributor list it was given; any other list (e.g.
    with a disturbance added) takes the composition, and a contributor the
    kernel does not know is said once (:meth:`RigidBody.fast_path_declined`).

    The acceleration is the hub's equation with the hub's C_RB + C_A
    (``eaauvs.kinematics.coriolis_times`` of M), with the current's rate
    Dnu_c of the chosen current model.
    """

    def __init__(self, mass: float, r_g: Sequence[float], i_g: np.ndarray, added_mass: np.ndarray,
                 lagged: Sequence[LaggedContributor], current_model: str = "fossen") -> None:
        super().__init__(mass, r_g, i_g, added_mass)
        if current_model not in ("fossen", "hub"):
            raise ValueError(f"current_model must be 'fossen' or 'hub', not {current_model!r}")
        self.fossen_current = current_model == "fossen"
        offset = STATE_SIZE
        names: list[str] = []
        time_constants: list[float] = []
        limits: list[float] = []
        for c in lagged:
            c.bind(offset)
            offset += len(c.lags)
            for lag in c.lags:
                names.append(lag.name)
                time_constants.append(lag.time_constant_s)
                limits.append(lag.limit)
        self.size = offset
        self.lag_names = tuple(names)
        self.lag_time_constants = np.array(time_constants, dtype=float)
        self.lag_limits = np.array(limits, dtype=float)
        self._own: tuple[ForceContributor, ...] | None = None
        self._k = np.zeros(K_SIZE)
        self._cur = np.zeros((3, 3))
        self._cur_of: np.ndarray | None = None  # the constant current _cur holds in every row, if any
        self._cmd, self._cmd_of = np.zeros(0), None  # the fused kernels' commands, and the values they hold

    # -- state ------------------------------------------------------------------------------------------------

    def initial_state(self, position: Sequence[float] = (0, 0, 0), euler: Sequence[float] = (0, 0, 0),
                      nu: Sequence[float] = (0, 0, 0, 0, 0, 0), lags: Sequence[float] | None = None) -> np.ndarray:
        x = np.zeros(self.size)
        x[0:3] = position
        x[3:7] = euler_to_quat(float(euler[0]), float(euler[1]), float(euler[2]))
        x[7:13] = nu
        if lags is not None:
            x[STATE_SIZE:] = lags
        return x

    def commands(self, inputs: Mapping[str, float]) -> np.ndarray:
        """The lag commands from the inputs by name (absent: 0)."""
        get = inputs.get
        return np.array([get(name, 0.0) for name in self.lag_names], dtype=float)

    def actuator_states(self, x: np.ndarray) -> dict[str, float]:
        """The lag states as used (saturated), by name."""
        a = saturate(x[STATE_SIZE:self.size], self.lag_limits)
        return {name: float(v) for name, v in zip(self.lag_names, a)}

    def state(self, t: float, x: np.ndarray, env: Environment, internal: dict[str, float]) -> PlantState:
        current = env.current_ned(t)
        r, nu_r, _ = _relative(x, current, self.fossen_current)
        return PlantState(t, x, r, nu_r, current, internal)

    # -- derivatives ---------------------------------------------------------------------------------------------

    def composed_derivative(self, t: float, x: np.ndarray, inputs: Mapping[str, float], env: Environment,
                            contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        """x_dot from the contributors summed on the hub (the reference for the fused path)."""
        current = env.current_ned(t)
        r, nu_r, dnu_c = _relative(x, current, self.fossen_current)
        s = PlantState(t, x, r, nu_r, current, internal)
        tau = np.zeros(6)
        for c in contributors:
            tau += c.force(s, inputs, env)  # type: ignore[arg-type]
        nu_dot = _accel(self.M_inv, self.M, nu_r, tau, dnu_c)
        lag_dot = lag_rates(x[STATE_SIZE:self.size], self.commands(inputs), self.lag_limits, self.lag_time_constants)
        return _assemble(x, r, nu_dot, lag_dot)

    def _args(self, inputs: Mapping[str, float], env: Environment, t: float, h: float) -> tuple:
        """The fused kernels' arguments: the commands, the currents at t, t + h/2, t + h, the constants."""
        cur = self._cur
        constant = env.constant_current
        if constant is None:
            cur[0], cur[1], cur[2] = env.current_ned(t), env.current_ned(t + 0.5 * h), env.current_ned(t + h)
            self._cur_of = None
        elif constant is not self._cur_of:  # a current that does not vary: the same rows every step
            cur[:] = constant
            self._cur_of = constant
        get = inputs.get
        values = [get(name, 0.0) for name in self.lag_names]
        if values != self._cmd_of:  # the commands change at the control ticks, not at every step
            self._cmd, self._cmd_of = np.array(values, dtype=float), values
        return self._cmd, cur, env.rho, env.g, self.M_inv, self.m_a, self.M, self._k

    def fused_derivative(self, t: float, x: np.ndarray, inputs: Mapping[str, float], env: Environment) -> np.ndarray:
        if self._own is None:
            raise RuntimeError("the fused path is not enabled: call fuse(contributors) first")
        return _derivative(x, 0, self._args(inputs, env, t, 0.0))

    def derivative(self, t: float, x: np.ndarray, inputs: dict[str, float], env: Environment,
                   contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        if self._fusable(contributors):
            return self.fused_derivative(t, x, inputs, env)
        return self.composed_derivative(t, x, inputs, env, contributors, internal)

    # -- steppers -----------------------------------------------------------------------------------------------

    def rk4(self, t: float, x: np.ndarray, h: float, inputs: dict[str, float], env: Environment,
            contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        """One classical Runge-Kutta step of the 16 states; lags saturated first, quaternion renormalised after."""
        if self._fusable(contributors):
            return _fused_rk4(x, h, *self._args(inputs, env, t, h))
        x = _with_saturated_lags(x, self.lag_limits)
        return normalise_quaternion(rk4_increment(self.composed_derivative, t, x, h, inputs, env, contributors,
                                                  internal))

    def semi_implicit_euler(self, t: float, x: np.ndarray, h: float, inputs: dict[str, float], env: Environment,
                            contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        """Fossen's scheme: nu and the (saturated) lags forward, then the pose with the new nu."""
        if self._fusable(contributors):
            return _fused_semi_implicit(x, h, *self._args(inputs, env, t, 0.0))
        x = _with_saturated_lags(x, self.lag_limits)
        return _semi_implicit(x, self.composed_derivative(t, x, inputs, env, contributors, internal), h)

    # -- the fused path -----------------------------------------------------------------------------------------

    def fuse(self, contributors: list[ForceContributor]) -> bool:
        """Enable the fused kernel for exactly this list, as :func:`build_remus100` composes it; True if it is.

        The contributors' coefficients are read here, once: to change one, build again. A list the kernel
        cannot take (a contributor it does not know, another order, other constants) leaves the composed
        path on, and says why once (:meth:`RigidBody.fast_path_declined`).
        """
        self._own = None
        why = self._unfusable(contributors)
        if why is not None:
            if isinstance(why, str):
                self.fast_path_declined("remus100", why=why)
            else:
                self.fast_path_declined("remus100", why)
            return False
        munk = any(type(c) is ZeroedMunkTerms for c in contributors)
        rest, damp, hull, cross = contributors[0:4]
        fins, prop = contributors[-2:]
        assert isinstance(rest, Restoring) and isinstance(damp, FadingLinearDamping)
        assert isinstance(hull, HullLiftDrag) and isinstance(cross, CrossFlowDrag)
        assert isinstance(fins, RemusFins) and isinstance(prop, RemusPropeller)
        k = np.zeros(K_SIZE)
        k[K_M] = self.m
        k[K_RG:K_RG + 3] = rest.r_g
        k[K_RB:K_RB + 3] = rest.r_b
        k[K_D:K_D + 6] = damp.d
        k[K_FADE] = damp.fade
        k[K_HULL:K_HULL + 5] = hull.coefficients()
        k[K_CF:K_CF + 4] = (cross.length, cross.diameter, cross.cd_2d, cross.n_strips)
        k[K_MUNK] = float(munk)
        k[K_FIN:K_FIN + 8] = fins.coefficients()
        k[K_PROP:K_PROP + 10] = prop.coefficients()
        k[K_LIM:K_LIM + 3] = self.lag_limits
        k[K_TAU:K_TAU + 3] = self.lag_time_constants
        k[K_FOSSEN] = float(self.fossen_current)
        k[K_VOL] = 0.0 if rest.volume is None else rest.volume
        k[K_SURF], k[K_SURF + 1] = rest.hull_height, rest.section
        self._k = k
        self._own = tuple(contributors)
        return True

    def _unfusable(self, contributors: Sequence[ForceContributor]) -> ForceContributor | str | None:
        """Why the fused kernel cannot take ``contributors``: the first contributor it does not know, or a
        sentence; None when it can."""
        known = (Restoring, FadingLinearDamping, HullLiftDrag, CrossFlowDrag, ZeroedMunkTerms, RemusFins,
                 RemusPropeller)
        unknown = next((c for c in contributors if type(c) not in known), None)
        if unknown is not None:
            return unknown
        kinds = [type(c) for c in contributors]
        munk = ZeroedMunkTerms in kinds
        expected = [Restoring, FadingLinearDamping, HullLiftDrag, CrossFlowDrag] + [ZeroedMunkTerms] * munk + [
            RemusFins, RemusPropeller]
        if kinds != expected or self.size != STATE_SIZE + 3:
            return "its fused kernel takes the contributors of build_remus100, each once, in its order"
        rest, fins, prop = contributors[0], contributors[-2], contributors[-1]
        assert isinstance(rest, Restoring) and isinstance(fins, RemusFins) and isinstance(prop, RemusPropeller)
        if rest.pressure_dependent or rest.mass != self.m or fins.offset != STATE_SIZE or \
                prop.offset != STATE_SIZE + 2:
            return ("its fused kernel takes a restoring of the body's mass whose buoyancy does not vary with depth, "
                    "and the lags of the fins then the propeller")
        if rest.volume is not None and not rest.volume > 0.0:
            return "its fused kernel takes a positive displaced volume (or none: neutral)"
        if munk and not np.array_equal(contributors[4].ma, self.m_a):  # type: ignore[attr-defined]
            return "its fused kernel takes a Munk correction with the body's added mass"
        if not np.array_equal(rest.r_g, self.r_g):
            return "its fused kernel takes the restoring's CG at the body's CG"
        return None

    def _fusable(self, contributors: Sequence[ForceContributor]) -> bool:
        """Whether the fused kernel takes ``contributors``: the list it was fused for (else the composed path,
        and a contributor it does not know is said once)."""
        own = self._own
        if own is None:
            return False
        if tuple(contributors) == own:
            return True
        ids = set(map(id, own))
        unknown = next((c for c in contributors if id(c) not in ids), None)
        if unknown is not None:
            self.fast_path_declined("remus100", unknown)
        return False


# -- composition ------------------------------------------------------------------------------------------------


def linear_damping_terms(p: Remus100Params, body: RigidBody, g: float) -> np.ndarray:
    """D = diag(M11/T_surge, M22/T_sway, M33/T_sway, M44 2 zeta_roll w_roll, M55 2 zeta_pitch w_pitch, M66/T_yaw)."""
    lever = p.cg_m[2] - p.cb_m[2]
    if lever <= 0.0:
        raise ValueError("the REMUS 100 damping needs the CG below the CB (cg_m[2] > cb_m[2])")
    weight = body.m * g
    w_roll = math.sqrt(weight * lever / body.M[3, 3])
    w_pitch = math.sqrt(weight * lever / body.M[4, 4])
    mm = body.M
    return np.array([mm[0, 0] / p.surge_time_constant_s, mm[1, 1] / p.sway_time_constant_s,
                     mm[2, 2] / p.sway_time_constant_s, mm[3, 3] * 2.0 * p.roll_damping_ratio * w_roll,
                     mm[4, 4] * 2.0 * p.pitch_damping_ratio * w_pitch, mm[5, 5] / p.yaw_time_constant_s])


def build_remus100(p: Remus100Params | None = None,
                   env: Environment | None = None) -> tuple[Remus100Body, list[ForceContributor]]:
    """The body and contributors: restoring, damping, hull lift/drag, cross flow, Munk correction, fins, propeller."""
    p = p or Remus100Params()
    env = env or fossen_environment(rho=p.rho_kg_m3)
    mp = spheroid_mass(p)
    fin_x = -p.length_m / 2.0 if p.fin_x_m is None else p.fin_x_m
    fin_area = 2.0 * p.fin_area_m2
    fins = RemusFins(fin_area, fin_area, p.cl_delta_rudder, p.cl_delta_stern, fin_x, fin_x,
                     math.radians(p.fin_max_deg), p.fin_time_constant_s)
    prop = RemusPropeller(p.propeller_diameter_m, p.thrust_deduction, p.propeller_va_over_u, p.kt_0, p.kq_0,
                          p.kt_max, p.kq_max, p.j_max, p.propeller_roll_torque_scale, p.n_max_rpm,
                          p.rpm_time_constant_s)
    body = Remus100Body(mp.m, mp.r_g, mp.i_g, mp.ma, lagged=(fins, prop), current_model=p.current_model)
    area = p.wetted_area_ratio * p.length_m * p.diameter_m
    b = p.diameter_m / 2.0
    aspect_ratio = p.diameter_m ** 2 / area
    cl_alpha = math.pi * aspect_ratio / (1.0 + math.sqrt(1.0 + (aspect_ratio / 2.0) ** 2))
    volume = None if p.buoyancy_n is None else p.buoyancy_n / (env.rho * env.g)
    surface = FreeSurface(p.diameter_m, "circle") if p.free_surface else None
    contributors: list[ForceContributor] = [
        Restoring(mp.m, mp.r_g, mp.r_b, volume=volume, surface=surface),
        FadingLinearDamping(linear_damping_terms(p, body, env.g), p.damping_fade_s_per_m),
        HullLiftDrag(area, p.hull_drag_coefficient * math.pi * b * b / area, cl_alpha, aspect_ratio,
                     p.oswald_efficiency),
        CrossFlowDrag(p.length_m, p.diameter_m, p.cross_flow_cd_2d, p.cross_flow_strips),
    ]
    if not p.keep_munk_terms:
        contributors.append(ZeroedMunkTerms(mp.ma))
    contributors += [fins, prop]
    if p.fused:
        body.fuse(contributors)
    return body, contributors


def fossen_environment(current_speed: float = 0.0, current_direction_rad: float = 0.0,
                       rho: float = 1026.0) -> Environment:
    """An environment with Fossen's fixed density (instead of EOS-80) and his current (towards the direction)."""
    env = Environment(current_speed=current_speed, current_direction=current_direction_rad)
    env.rho = rho
    return env


# -- the plant --------------------------------------------------------------------------------------------------


class Remus100(Plant):
    """Fossen's REMUS 100: rudder, stern planes and propeller with first-order lags (inputs in SI and rpm)."""

    Params = Remus100Params
    loop = 50.0  # Hz: Fossen's sampleTime of 0.02 s
    # The envelope's hold and surface keep way on: the fins steer and hold depth only through the water. At
    # 1.5 m/s (896 rpm on remus-speed-autopilot) it holds within 0.1 m of the hold depth
    # (tests/test_action_envelope.py). No station: it cannot hover over a point.
    safety_defaults = {"hold_speed_m_s": 1.5, "surface_speed_m_s": 1.5, "hold_position": False}

    def build(self, env: Environment) -> tuple[RigidBody, list[ForceContributor]]:
        return build_remus100(self.params, env)  # type: ignore[arg-type]

    def actuators(self) -> list[ActuatorSpec]:
        p: Remus100Params = self.params  # type: ignore[assignment]
        fin = math.radians(p.fin_max_deg)
        return [ActuatorSpec("rudder_rad", "rad", -fin, fin), ActuatorSpec("stern_plane_rad", "rad", -fin, fin),
                ActuatorSpec("n_rpm", "rpm", -p.n_max_rpm, p.n_max_rpm)]

    def sensor_models(self) -> list[Sensor]:
        """IMU, depth, DVL, altimeter, battery, leak and housing pressure, as on the torpedo."""
        return [Imu(), PressureSensor(), Dvl(), Sonar(), *power_sensors()]

    def initial_state(self) -> np.ndarray:
        x13 = super().initial_state()
        return np.concatenate((x13, np.zeros(self.body.size - STATE_SIZE)))  # type: ignore[attr-defined]

    def collect_internal(self) -> None:
        super().collect_internal()
        self.internal.update(self.body.actuator_states(self.x))  # type: ignore[attr-defined]
