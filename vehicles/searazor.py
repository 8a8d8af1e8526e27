"""The Searazor: a magnetic-wheeled hull crawler with a vectored thruster (seed 000).

Liu, Pedersen, Aesoy, Hildre, Zhang, "Dynamic modelling of the Searazor",
ECMS 2013. The chassis is the hub (Figure 6): a rigid body whose origin is the
centre point between the two wheels (Figure 4), on which act

- two magnetic wheels (``vehicles.forces.wheels``: tyre spring-damper, magnetic
  adhesion, traction from the motor torque, Coulomb lateral friction);
- the vectored thruster at the chassis' upper end (``vehicles.forces.vectored_thruster``,
  equations 8-9);
- damping (the 6x6 R-field), the restoring moment of the CG/CB offset
  (Figure 5) and the disturbance F_dis at the lever arm l_dis (Figure 11).

Body frame: x along the chassis, from the wheel axis towards the thruster
("forward", up the wall when climbing); y along the wheel axis to starboard
(the right wheel); z completing it, into the hull when the chassis lies on it.

On the hull. The default initial state puts the vehicle on ``env.hull`` (a
vertical plate through the origin if the mission gives none), both tyres at
their static deflection, the body z axis into the plate and the body x axis up
the slope. On the vertical wall (inclination 90 deg, normal -x NED) that is the
rotation R_y(+90 deg): Euler (ZYX) phi = 0, theta = +90 deg, psi = 0 -- the
Euler singularity, which the quaternion state never meets; read the attitude
on the hull from ``theta_surface_rad`` instead. On a plate of inclination
beta it is theta = beta (ZYX), a floor being the level attitude.

theta_surface_rad (internal) is the paper's angle theta between chassis and
surface, asin(x_b . n_out): zero with the chassis on the surface, positive with
its nose lifted off it (a rotation about the wheel axis, +y, SNAME pitch). The
paper counts it the other way round; its theta = -23 deg hold is
theta_surface = +23 deg here (see ``vectored_thruster``).

Integration. The tyre is stiff: k_n = 3.6e5 N/m a wheel (0.5 mm under the
180 N pull), damped critically for heave, with shear springs of 2e5 N/m. The
linearisation at rest on the wall (``tests/test_searazor.py``) has its fastest
eigenvalue at about -905 1/s: the roll on the two tyres, over-damped (the
heave-critical damper over-damps the lighter roll). RK4's real-axis limit
|lambda h| < 2.785 gives h < 3.0 ms. Measured: at 2 ms the test figures
agree with 0.25 ms to 0.05 %, at 2.5 ms to 0.1 %, at 3 ms they are off by 1 %
and at 3.5 ms the lateral stick chatters. The default ``integration_step`` is
2 ms, a 1.5x margin (the plant's 100 Hz tick is 5 such steps).

Fast path: :class:`SearazorBody` integrates the contributors of
:func:`build_searazor` on a plate hull (``fused``, the default) with the
hub's Runge-Kutta step compiled (``eaauvs.kinematics.rk4_for``) for a
derivative that calls each contributor's own kernel: the wheel pair's
(``vehicles.forces.wheels.pair_force``: the wheels' ``_geometry`` and
``_wheel``, as their ``force`` calls them), the thrust (``_thrust``),
damping, restoring and the disturbance, summed in the contributors' order,
then the hub's ``hub_derivative``. The wheels advance in one compiled call
(``pair_advance``: their own ``_advance_wheel``). Any other contributor list
or hull takes the composed path (the hub's loop over the contributors), and
the body says once which contributor or hull its step does not take;
``fused=False`` takes it silently. ``tests/test_searazor_fused.py`` checks the
two paths against each other, step for step, to 1e-12. The plant takes a
whole tick of such steps, each followed by the wheels' and the thruster's
``advance``, in one compiled call (:meth:`SearazorBody.integrate_tick`, the
same kernels as its step loop, in the same order).

The kernels here compile those of ``forces/wheels.py``,
``forces/vectored_thruster.py``, ``forces/damping.py``,
``forces/restoring.py``, ``forces/disturbance.py`` and ``eaauvs/kinematics.py``
into their own; their numba cache is stamped with those files too
(``eaauvs.kinematics.njit``), so an edit of one compiles them again, once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import SimpleNamespace
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies
from pydantic import Field, PositiveFloat

from eaauvs import (STATE_SIZE, ActuatorSpec, Environment, ForceContributor, Plant, PlantParams, PlateHull, RigidBody,
                    Sensor)
from eaauvs.kinematics import hub_derivative, normalise_quaternion, relative_velocity, rk4_for

from .forces.damping import Damping, damping_add
from .forces.disturbance import Disturbance, disturbance_add
from .forces.restoring import Restoring, restoring_add
from .forces.vectored_thruster import SV_ALPHA, SV_LIMITED, VectoredThruster, _thrust, servo_step
from .forces.wheels import WORK_SIZE, MagneticWheel, WheelPair, pair_advance, pair_force
from .sensors import Camera, CameraParams, Imu, PressureSensor, Sonar, SonarParams, WheelEncoders, power_sensors

__all__ = ["Searazor", "SearazorParams", "SearazorBody", "build_searazor", "searazor_initial_state", "simulate",
           "SimRun", "prime", "WALL"]

WALL = PlateHull(math.pi / 2)  # the default hull: a vertical plate through the origin, facing south

Vec6 = tuple[float, float, float, float, float, float]


class SearazorParams(PlantParams):
    """Paper values where the paper gives them; every other value is assumed, with its reason."""

    integration_step: PositiveFloat = Field(
        0.002, le=0.1, description="s; 2 ms: the tyre contact's fastest mode is -905 1/s, so RK4 is stable "
        "below 3.0 ms; at 2 ms the figures agree with 0.25 ms to 0.05 % (see the module doc)")
    fused: bool = Field(True, description="one compiled RK4 step on a plate hull; False: the contributor "
                        "composition (the same equations, for checking)")
    # -- chassis -----------------------------------------------------------------
    mass: PositiveFloat = Field(
        12.0, description="kg in air; assumed: a 0.4 m chassis with one thruster and two ~1 kg magnetic "
        "wheels of 96 mm, like small hull crawlers of 10-15 kg")
    inertia: tuple[float, float, float] = Field(
        (0.15, 0.17, 0.30), description="kg m^2, Ixx Iyy Izz about the CG; assumed: a 0.4 x 0.3 x 0.1 m box "
        "of 10 kg plus the wheels at +-W/2")
    r_g: tuple[float, float, float] = Field(
        (0.15, 0.0, 0.0), description="m, CG in the body frame; assumed: the chassis mass centred 0.15 m up "
        "the chassis from the wheel axis, the wheels on the axis")
    r_b: tuple[float, float, float] = Field(
        (0.17, 0.0, 0.0), description="m, CB in the body frame; assumed: 20 mm above the CG along the chassis "
        "(buoyancy foam near the thruster), a typical BG of a small ROV; gives the Figure 5 restoring moment")
    ballast_n: float = Field(
        0.0, description="N, weight minus buoyancy; 0: ballasted neutral, as in the paper")
    added_mass: Vec6 = Field(
        (2.0, 5.0, 10.0, 0.05, 0.30, 0.10), description="kg and kg m^2, diagonal M_A about the origin; "
        "assumed: 15-80 % of the 12 kg of displaced water, largest normal to the flat face (heave)")
    damping_linear: Vec6 = Field(
        (10.0, 20.0, 30.0, 1.0, 2.0, 1.0), description="N s/m and N m s/rad; assumed, ROV-like skin friction")
    damping_quadratic: Vec6 = Field(
        (15.0, 25.0, 70.0, 0.3, 1.5, 0.8), description="N s^2/m^2 and N m s^2/rad^2; assumed: rho/2 Cd A with "
        "Cd ~1 on the 0.03, 0.04 and 0.12 m^2 faces, and strip theory for the rotations")
    # -- wheels (Figure 7) ------------------------------------------------------------
    wheel_radius: PositiveFloat = Field(0.048, description="m; paper: 96 mm diameter")
    width: PositiveFloat = Field(0.30, description="m, W, track between the wheel mid-planes; assumed for a "
                                 "0.3 m wide chassis")
    wheel_axis_z: float = Field(0.0, description="m, the wheel axis' body-z offset; 0: the origin is on it (paper)")
    adhesion: PositiveFloat = Field(180.0, description="N per wheel in contact; paper: up to 180 N with a "
                                    "0.6 mm tyre")
    adhesion_gap_length: PositiveFloat = Field(
        0.0015, description="m; assumed: the pull falls as exp(-gap/lambda) with the extra air gap, about "
        "halving per mm, as a permanent-magnet yoke working at a 0.6 mm gap does")
    tyre_stiffness: PositiveFloat = Field(3.6e5, description="N/m per wheel; assumed: 0.5 mm static "
                                          "deflection under the 180 N pull")
    tyre_damping: float = Field(4000.0, ge=0.0, description="N s/m per wheel; assumed: critical, "
                                "2 sqrt(k (m + M_A,zz) / 2)")
    shear_stiffness: PositiveFloat = Field(
        2.0e5, description="N/m per wheel, tyre shear (the stick regularisation); assumed: G ~0.6 MPa rubber, "
        "0.6 mm thick, 20 x 10 mm contact patch")
    shear_damping: float = Field(2500.0, ge=0.0, description="N s/m per wheel; assumed: near critical on "
                                 "the sway mass share")
    friction: float = Field(0.5, ge=0.0, description="mu, Coulomb; assumed: rubber on wet painted steel, 0.3-0.7")
    wheel_torque_limit: PositiveFloat = Field(
        4.0, description="N m per motor; assumed: just under mu * 180 N * r = 4.3 N m, the most traction "
        "can use")
    wheel_inertia: PositiveFloat = Field(1.2e-3, description="kg m^2, spin inertia; assumed: a 1 kg disc of r")
    bearing_friction: float = Field(0.02, ge=0.0, description="N m s/rad, viscous; assumed, small gearbox")
    wheel_brake: bool = Field(False, description="hold both wheels to the chassis (parking brake)")
    # -- thruster (Figure 9) ----------------------------------------------------------
    length: PositiveFloat = Field(0.40, description="m, L, wheel axis to thruster; assumed for a 0.4 m chassis")
    thrust: float = Field(20.0, ge=0.0, description="N, F_th, constant; assumed: a small ROV thruster, "
                          "enough to hold theta against the restoring and wheel moments, far below the 360 N "
                          "adhesion")
    servo_rate: PositiveFloat = Field(5.0, description="rad/s, the rate limiter; assumed: a 0.2 s/60 deg "
                                      "hobby-class position servo")
    servo_time_constant: float = Field(0.05, ge=0.0, description="s, the cut-off (3.2 Hz); assumed, the "
                                       "servo's position-loop bandwidth")
    thruster_max_angle: PositiveFloat = Field(math.pi / 2, description="rad, servo range +-")
    # -- disturbance (Figure 11) --------------------------------------------------------
    disturbance_lever: float = Field(0.25, description="m, l_dis from the wheel axis along the chassis; "
                                     "assumed: mid-chassis; F_dis acts along body -z (off the hull)")
    # -- initial pose ---------------------------------------------------------------
    on_hull: bool = Field(True, description="start on the hull (initial.position projected onto it); "
                          "false: use ``initial`` as given (free swimming)")
    initial_heading_deg: float = Field(0.0, description="deg about the hull normal; 0: chassis up the slope, "
                                       "positive turning right")
    initial_theta_surface_deg: float = Field(0.0, description="deg, chassis-to-surface angle at the start")


# -- the fused path ------------------------------------------------------------------

# The restoring's CG and CB, the disturbance's direction and its moment per newton, the free surface (the
# hull's height and its section's code), packed in one float array ``k``.
K_RG, K_RB, K_DIR, K_MPN, K_SURF = 0, 3, 6, 9, 12
K_SIZE = 14


@njit(cache=True)
def _derivative(x: np.ndarray, stage: int, args: tuple) -> np.ndarray:
    """x_dot with the contributors of :func:`build_searazor`: each one's own kernel (the wheel pair's, the
    thruster's ``thrust`` held over the step, damping, restoring, the disturbance), summed in their order,
    then the hub's. ``cur[stage]`` and ``dis[stage]`` are the current and the disturbance at the stage's
    time; ``e`` and ``tau`` are work vectors."""
    (cur, dis, plate, wc_l, ws_l, tq_l, wc_r, ws_r, tq_r, thrust, d_lin, d_quad, k, weight, buoyancy, minv, mm,
     e, tau) = args
    r, nu_r = relative_velocity(x, cur[stage])
    pair_force(x, r, plate, wc_l, ws_l, tq_l, wc_r, ws_r, tq_r, e, tau)  # the wheel pair: left + right
    for i in range(6):  # then each contributor added in the list's order, as the hub's sum does
        tau[i] += thrust[i]
    damping_add(d_lin, d_quad, nu_r, tau)
    restoring_add(r, x[2], weight, buoyancy, k[K_RG:K_RG + 3], k[K_RB:K_RB + 3], k[K_SURF], k[K_SURF + 1], tau)
    disturbance_add(dis[stage], k[K_DIR:K_DIR + 3], k[K_MPN:K_MPN + 3], tau)
    return hub_derivative(minv, mm, x, r, nu_r, tau)


_rk4 = rk4_for(_derivative)  # the hub's RK4 on this derivative


@njit(cache=True)
def _step(x: np.ndarray, h: float, cur: np.ndarray, dis: np.ndarray, plate: np.ndarray, wc_l: np.ndarray,
          ws_l: np.ndarray, tq_l: float, wc_r: np.ndarray, ws_r: np.ndarray, tq_r: float, f_th: float, alpha: float,
          r_th: np.ndarray, d_lin: np.ndarray, d_quad: np.ndarray, k: np.ndarray, weight: float, buoyancy: float,
          minv: np.ndarray, mm: np.ndarray, e: np.ndarray) -> np.ndarray:
    """:meth:`RigidBody.rk4` with the Searazor's contributors: currents ``cur`` and disturbances ``dis`` at
    t, t + h/2, t + h; ``e``: the wheel pair's work vector (2 * WORK_SIZE)."""
    thrust = _thrust(f_th, alpha, r_th)  # the thruster's angle is held over the step
    args = (cur, dis, plate, wc_l, ws_l, tq_l, wc_r, ws_r, tq_r, thrust, d_lin, d_quad, k, weight, buoyancy, minv,
            mm, e, np.empty(6))
    return normalise_quaternion(_rk4(x, h, args))


@njit(cache=True)
def _tick(x: np.ndarray, h: float, steps: int, cur: np.ndarray, dis: np.ndarray, plate: np.ndarray,
          wc_l: np.ndarray, ws_l: np.ndarray, tq_l: float, wc_r: np.ndarray, ws_r: np.ndarray, tq_r: float,
          f_th: float, r_th: np.ndarray, sv: np.ndarray, d_lin: np.ndarray, d_quad: np.ndarray, k: np.ndarray,
          weight: float, buoyancy: float, minv: np.ndarray, mm: np.ndarray, e: np.ndarray,
          e_adv: np.ndarray) -> tuple:
    """``steps`` of :func:`_step`, each followed by what the contributors' ``advance`` do: the wheel pair's
    (:func:`pair_advance`, at R of the step's end) and the thruster servo's (:func:`servo_step` on ``sv``);
    the others keep no state. ``cur`` (2 steps + 1 rows of 3) and ``dis`` (2 steps + 1): the currents and
    disturbances at t_0, t_0 + h/2, t_1, ..., t_steps (a step's end is the next one's start). Returns the
    state and R at the end."""
    r = np.empty((3, 3))
    for s in range(steps):
        j = 2 * s
        x = _step(x, h, cur[j:j + 3], dis[j:j + 3], plate, wc_l, ws_l, tq_l, wc_r, ws_r, tq_r, f_th, sv[SV_ALPHA],
                  r_th, d_lin, d_quad, k, weight, buoyancy, minv, mm, e)
        r, _ = relative_velocity(x, cur[j + 2])  # body.state(t + h, x): R
        pair_advance(h, x, r, plate, wc_l, ws_l, tq_l, wc_r, ws_r, tq_r, e_adv)
        servo_step(sv)
    return x, r


class SearazorBody(RigidBody):
    """The hub with a compiled RK4 step for the contributors of :func:`build_searazor` on a plate hull."""

    def __init__(self, mass: float, r_g: Sequence[float], i_g: np.ndarray, added_mass: np.ndarray) -> None:
        super().__init__(mass, r_g, i_g, added_mass)
        self._parts: tuple[ForceContributor, ...] | None = None
        self._cur = np.empty((3, 3))
        self._cur_of: np.ndarray | None = None  # the constant current _cur holds in every row, if any
        self._dis = np.empty(3)

    def fuse(self, contributors: Sequence[ForceContributor]) -> bool:
        """Enable the fused step for exactly this list (wheels, thruster, damping, restoring, disturbance);
        True if it is.

        The contributors' coefficients are read here, once: to change one, build again. Any other list leaves
        the composed path on, and says why once (:meth:`RigidBody.fast_path_declined`).
        """
        self._parts = None
        known = [WheelPair, VectoredThruster, Damping, Restoring, Disturbance]
        unknown = next((c for c in contributors if type(c) not in known), None)
        if unknown is not None:
            self.fast_path_declined("searazor", unknown)
            return False
        if [type(c) for c in contributors] != known:
            self.fast_path_declined("searazor", why="its fused step takes the contributors of build_searazor, each "
                                    "once, in its order")
            return False
        wheels, thruster, damping, restoring, disturbance = contributors
        assert isinstance(wheels, WheelPair) and isinstance(thruster, VectoredThruster)
        assert isinstance(damping, Damping) and isinstance(restoring, Restoring)
        assert isinstance(disturbance, Disturbance)
        if restoring.pressure_dependent:
            self.fast_path_declined("searazor", why="its fused step takes a buoyancy that does not vary with depth")
            return False
        k = np.zeros(K_SIZE)
        k[K_RG:K_RG + 3] = restoring.r_g
        k[K_RB:K_RB + 3] = restoring.r_b
        k[K_DIR:K_DIR + 3] = disturbance.direction
        k[K_MPN:K_MPN + 3] = disturbance._moment_per_newton
        k[K_SURF], k[K_SURF + 1] = restoring.hull_height, restoring.section
        self._k = k
        self._work = np.empty(2 * WORK_SIZE)
        wheels.fuse()
        self.wheels, self.thruster, self.damping, self.restoring, self.disturbance = (wheels, thruster, damping,
                                                                                     restoring, disturbance)
        self._parts = tuple(contributors)
        return True

    def _plate(self, contributors: Sequence[ForceContributor], env: Environment) -> np.ndarray | None:
        """The hull as the kernels take it when the fused step applies, else None (and, for a contributor the
        step does not know or a hull that is not a plate, says so once)."""
        parts = self._parts
        if parts is None:
            return None
        if tuple(contributors) != parts:
            ids = set(map(id, parts))
            unknown = next((c for c in contributors if id(c) not in ids), None)
            if unknown is not None:
                self.fast_path_declined("searazor", unknown)
            return None
        left, right = self.wheels.left, self.wheels.right
        if left.p_cp0 is None or right.p_cp0 is None:  # not primed
            return None
        plate = self.wheels.plate(env.hull)
        if plate is None:
            self.fast_path_declined("searazor", why=f"its fused step takes a plate hull (eaauvs.PlateHull), not "
                                    f"{type(env.hull).__name__}")
        return plate

    def fused_derivative(self, t: float, x: np.ndarray, inputs: dict[str, float], env: Environment) -> np.ndarray:
        """x_dot from the fused kernel (what :meth:`derivative` gives through the contributors)."""
        plate = self._plate(self._parts or (), env)
        if plate is None:
            raise RuntimeError("the fused step does not apply: not fused, not primed, or not on a plate hull")
        th, rest, damp = self.thruster, self.restoring, self.damping
        cur = np.empty((3, 3))
        cur[:] = env.current_ned(t)
        wheels, left, right = self.wheels, self.wheels.left, self.wheels.right
        args = (cur, np.full(3, env.disturbance(t)), plate, wheels.wc_l, left.ws, left.torque(inputs), wheels.wc_r,
                right.ws, right.torque(inputs), _thrust(th.thrust, th.alpha, th.r_th), damp.d_lin, damp.d_quad,
                self._k, rest.mass * env.g, rest.buoyancy(env, 0.0), self.M_inv, self.M, self._work, np.empty(6))
        return _derivative(x, 0, args)

    def integrate_tick(self, t: float, x: np.ndarray, h: float, steps: int, inputs: dict[str, float],
                       env: Environment, contributors: Sequence[ForceContributor],
                       internal: dict[str, float]) -> np.ndarray | None:
        """``steps`` RK4 steps, each followed by the contributors' ``advance``, as :meth:`Plant.step` does.

        The same kernels in the same order as :meth:`rk4` then ``advance`` step by step, in one compiled
        call: the currents and disturbances of every stage are evaluated first, in the loop's order (the
        disturbance's noise is drawn in order of time, and a step's end is the next one's start, with the
        same value at the same time); the inputs are held, so the wheel torques and the
        thruster's command are read once; no :class:`PlantState` is built between steps (the wheels and the
        thruster read only x and R of the step's end, which the kernel computes as ``body.state`` does).
        None when the fused step does not apply (the plant then runs its generic loop).
        """
        plate = self._plate(contributors, env)
        if plate is None or steps <= 0:
            return None
        wheels, thruster = self.wheels, self.thruster
        times = [t]
        half = 0.5 * h
        for _ in range(steps):  # t, t + h/2, then t + h, as rk4 takes them, and t += h as the loop does
            times.append(t + half)
            t += h
            times.append(t)
        current, disturbance = env.current_ned, env.disturbance
        cur = np.array([current(s) for s in times])
        dis = np.array([disturbance(s) for s in times])
        self.disturbance.last = float(dis[-1])  # as the composed path leaves it: the last stage's value
        thruster.take_command(inputs)
        sv = thruster.servo(h)
        rest, damp, left, right = self.restoring, self.damping, wheels.left, wheels.right
        x, r = _tick(x, h, steps, cur, dis, plate, wheels.wc_l, left.ws, left.torque(inputs), wheels.wc_r, right.ws,
                     right.torque(inputs), thruster.thrust, thruster.r_th, sv, damp.d_lin, damp.d_quad, self._k,
                     rest.mass * env.g, rest.buoyancy(env, 0.0), self.M_inv, self.M, self._work, wheels.work)
        thruster.limited, thruster.alpha = float(sv[SV_LIMITED]), float(sv[SV_ALPHA])
        wheels.seen_at(r, plate[0:3])
        thruster.seen_at(r, x, env)
        return x

    def rk4(self, t: float, x: np.ndarray, h: float, inputs: dict[str, float], env: Environment,
            contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        plate = self._plate(contributors, env)
        if plate is None:
            return super().rk4(t, x, h, inputs, env, contributors, internal)
        t_half, t_end = t + 0.5 * h, t + h
        dis = self._dis
        dis[0], dis[1], dis[2] = env.disturbance(t), env.disturbance(t_half), env.disturbance(t_end)
        self.disturbance.last = float(dis[2])  # as the composed path leaves it: the last stage's value
        cur = self._cur
        constant = env.constant_current
        if constant is None:
            cur[0], cur[1], cur[2] = env.current_ned(t), env.current_ned(t_half), env.current_ned(t_end)
            self._cur_of = None
        elif constant is not self._cur_of:  # a current that does not vary: the same rows every step
            cur[:] = constant
            self._cur_of = constant
        wheels, th, rest, damp = self.wheels, self.thruster, self.restoring, self.damping
        left, right = wheels.left, wheels.right
        return _step(x, h, cur, dis, plate, wheels.wc_l, left.ws, left.torque(inputs), wheels.wc_r, right.ws,
                     right.torque(inputs), th.thrust, th.alpha, th.r_th, damp.d_lin, damp.d_quad, self._k,
                     rest.mass * env.g, rest.buoyancy(env, 0.0), self.M_inv, self.M, self._work)


# -- construction ------------------------------------------------------------------


def build_searazor(p: SearazorParams, env: Environment) -> tuple[RigidBody, list[ForceContributor]]:
    """The hub and its contributors: wheels, thruster, damping, restoring, disturbance.

    With ``p.fused`` the body is a :class:`SearazorBody` with its fused step enabled for this list.
    """
    body = SearazorBody(p.mass, p.r_g, np.diag(p.inertia), np.diag(p.added_mass))
    wheel = dict(radius=p.wheel_radius, z_axle=p.wheel_axis_z, adhesion=p.adhesion,
                 gap_length=p.adhesion_gap_length, k_normal=p.tyre_stiffness, c_normal=p.tyre_damping,
                 mu=p.friction, k_shear=p.shear_stiffness, c_shear=p.shear_damping,
                 torque_limit=p.wheel_torque_limit, inertia=p.wheel_inertia, bearing_friction=p.bearing_friction,
                 brake=p.wheel_brake)
    wheels = WheelPair(MagneticWheel("left", y=-p.width / 2, **wheel), MagneticWheel("right", y=p.width / 2, **wheel))
    thruster = VectoredThruster(p.thrust, (p.length, 0.0, 0.0), max_rate=p.servo_rate,
                                time_constant=p.servo_time_constant, max_angle=p.thruster_max_angle)
    volume = (p.mass * env.g - p.ballast_n) / (env.rho * env.g)
    contributors: list[ForceContributor] = [
        wheels, thruster, Damping(p.damping_linear, p.damping_quadratic),
        Restoring(p.mass, p.r_g, p.r_b, volume=volume),
        Disturbance(direction=(0.0, 0.0, -1.0), lever_arm=(p.disturbance_lever, 0.0, 0.0)),
    ]
    if p.fused:
        body.fuse(contributors)
    return body, contributors


def _rotation_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (scalar first) of a rotation matrix, Shepperd's method."""
    tr = np.trace(r)
    cands = (tr, r[0, 0], r[1, 1], r[2, 2])
    i = int(np.argmax(cands))
    if i == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = ((s / 4), (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    elif i == 1:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = ((r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
    elif i == 2:
        s = 2.0 * math.sqrt(1.0 - r[0, 0] + r[1, 1] - r[2, 2])
        q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 - r[0, 0] - r[1, 1] + r[2, 2])
        q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4)
    out = np.array(q)
    return out / np.linalg.norm(out) * (1.0 if out[0] >= 0.0 else -1.0)


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c)))


def hull_attitude(n_out: np.ndarray, heading: float = 0.0, theta_surface: float = 0.0) -> np.ndarray:
    """Body-to-NED rotation on a surface of outward normal ``n_out``: z_b into it, x_b up the slope
    (north on a level floor or ceiling), turned by ``heading`` about the normal, then pitched by
    ``theta_surface`` about the wheel axis."""
    n = np.asarray(n_out, dtype=float) / np.linalg.norm(n_out)
    up = np.array((0.0, 0.0, -1.0))
    u = up - (up @ n) * n
    if np.linalg.norm(u) < 1e-6:
        north = np.array((1.0, 0.0, 0.0))
        u = north - (north @ n) * n
    bx = u / np.linalg.norm(u)
    bz = -n
    by = np.cross(bz, bx)
    r0 = np.column_stack((bx, by, bz))
    return r0 @ _rz(heading) @ _ry(theta_surface)


def searazor_initial_state(p: SearazorParams, env: Environment) -> np.ndarray:
    """The 13-state: on ``env.hull`` (or ``WALL``) with the tyres at their static deflection, unless
    ``on_hull`` is false."""
    i = p.initial
    x = np.zeros(STATE_SIZE)
    x[7:13] = i.nu
    if not p.on_hull:
        from eaauvs.kinematics import euler_to_quat
        x[0:3] = i.position
        x[3:7] = euler_to_quat(*[math.radians(a) for a in i.euler_deg])
        return x
    hull = env.hull if env.hull is not None else WALL
    p0 = np.asarray(i.position, dtype=float)
    n = np.asarray(hull.normal(p0), dtype=float)
    r = hull_attitude(n, math.radians(p.initial_heading_deg), math.radians(p.initial_theta_surface_deg))
    standoff = p.wheel_radius - p.adhesion / p.tyre_stiffness  # axle height at the static deflection
    axle = p0 - (hull.distance(p0) - standoff) * n
    x[0:3] = axle - r @ np.array((0.0, 0.0, p.wheel_axis_z))
    x[3:7] = _rotation_to_quat(r)
    return x


def prime(body: RigidBody, contributors: Iterable[ForceContributor], x: np.ndarray, inputs: dict[str, float],
          env: Environment, t: float = 0.0) -> None:
    """Let every contributor see the initial state (``advance`` over dt = 0): contact anchors, reports."""
    s = body.state(t, x, env, {})
    for c in contributors:
        c.advance(0.0, s, inputs, env)


# -- a small simulator for tests and studies (no agent context) ------------------------


@dataclass
class SimRun:
    """Samples of a run: times (N,), states (N, 13) and the contributors' reports."""

    t: np.ndarray
    x: np.ndarray
    internal: list[dict[str, float]] = field(default_factory=list)

    def series(self, key: str) -> np.ndarray:
        return np.array([d[key] for d in self.internal])


def simulate(body: RigidBody, contributors: Sequence[ForceContributor], env: Environment, x0: np.ndarray,
             t_end: float, h: float = 0.001, inputs: dict[str, float] | None = None,
             control: Callable[[float, np.ndarray, dict[str, float]], dict[str, float]] | None = None,
             sample: float = 0.01) -> SimRun:
    """Integrate as :class:`eaauvs.Plant` does (RK4 then ``advance``), from t = 0.

    ``inputs`` are held; ``control(t, x, internal)``, if given, returns new inputs at every sample.
    """
    inputs = dict(inputs or {})
    prime(body, contributors, x0, inputs, env)
    n = int(round(t_end / h))
    every = max(1, int(round(sample / h)))
    internal: dict[str, float] = {}

    def report() -> dict[str, float]:
        d: dict[str, float] = {}
        for c in contributors:
            d.update(c.internal())
        return d

    ts, xs, ds = [0.0], [x0.copy()], [report()]
    x, t = x0.copy(), 0.0
    for k in range(n):
        if control is not None and k % every == 0:
            inputs.update(control(t, x, ds[-1]))
        x = body.rk4(t, x, h, inputs, env, contributors, internal)
        t = (k + 1) * h
        s = body.state(t, x, env, internal)
        for c in contributors:
            c.advance(h, s, inputs, env)
        if (k + 1) % every == 0:
            ts.append(t)
            xs.append(x.copy())
            ds.append(report())
    return SimRun(np.array(ts), np.array(xs), ds)


# -- the plant on the bus -----------------------------------------------------------------


class Searazor(Plant):
    """The Searazor hull crawler (vehicle ``searazor``): wheel torques and the thruster angle in."""

    Params = SearazorParams
    loop = 100.0

    def build(self, env: Environment) -> tuple[RigidBody, list[ForceContributor]]:
        if env.hull is None:
            env.hull = WALL
        return build_searazor(self.params, env)  # type: ignore[arg-type]

    @classmethod
    def preflight_vehicle(cls, params: SearazorParams, environment: Any) -> Any:  # type: ignore[override]
        """As a plant's, with the initial position where it starts: on the hull when ``on_hull``."""
        facts = super().preflight_vehicle(params, environment)
        h = getattr(environment, "hull", None)
        hull = PlateHull(math.radians(h.inclination_deg), tuple(h.origin)) if h is not None else None
        x0 = searazor_initial_state(params, SimpleNamespace(hull=hull))
        return replace(facts, initial=tuple(float(v) for v in x0[0:3]))

    def actuators(self) -> list[ActuatorSpec]:
        p: SearazorParams = self.params  # type: ignore[assignment]
        return [
            ActuatorSpec("wheel_left_torque_nm", "N m", -p.wheel_torque_limit, p.wheel_torque_limit, 0.0),
            ActuatorSpec("wheel_right_torque_nm", "N m", -p.wheel_torque_limit, p.wheel_torque_limit, 0.0),
            ActuatorSpec("thruster_angle_rad", "rad", -p.thruster_max_angle, p.thruster_max_angle, 0.0),
        ]

    def sensor_models(self) -> list[Sensor]:
        """IMU, depth, wheel encoders, a range sonar to the hull and the hull camera at the front,
        looking ahead and down at 45 deg onto the plate, battery, leak and housing pressure."""
        return [Imu(), PressureSensor(), WheelEncoders(),
                Sonar(SonarParams(position_body_m=(0.2, 0.0, -0.1), direction_body=(0.0, 0.0, 1.0),
                                  min_range_m=0.02, max_range_m=5.0)),
                Camera(CameraParams(position_body_m=(0.2, 0.0, -0.12), direction_body=(1.0, 0.0, 1.0))),
                *power_sensors()]

    def initial_state(self) -> np.ndarray:
        x0 = searazor_initial_state(self.params, self.env)  # type: ignore[arg-type]
        t0 = self.ctx.now() if self.ctx is not None else 0.0
        prime(self.body, self.contributors, x0, {a.name: a.safe for a in self.actuators()}, self.env, t0)
        return x0
