"""OpenROV (2.8-class): a small three-thruster ROV, two horizontal thrusters and one vertical.

The plant takes generalised demands for surge force X (``thrust``, N), heave
force Z (``heave``, N, positive down) and yaw moment N (``yaw``, N m),
allocates them over the three thrusters (:class:`eaauvs.ThrustAllocator`), and
passes each thruster force through a first-order lag. With ``thruster_inputs:
true`` the plant takes the three thruster forces instead (``thruster_port_n``,
``thruster_starboard_n``, ``thruster_vertical_n``, N, each clipped to its
limits) and allocates nothing: a controller that allocates itself (the
``rov-autopilot``) drives the thrusters directly. Sway, roll and pitch are
not actuated; the vehicle is bottom-heavy (CG below CB) so roll and pitch are
passively stable.

It is neutrally buoyant by default (``buoyancy``: none). Near the surface the
buoyancy follows the submerged fraction of its height, linearly, as for a
box-like frame centred on the CB (:mod:`vehicles.forces.restoring`): a
positively buoyant ROV floats with the fraction W/B of its height under
water. A neutral one at rest at the surface is awash (centre at z = 0.075 m);
released at z = 0, half out of the water, it drops in and comes to rest with
its centre at 0.20 m.

Parameters are **assumed** for an OpenROV 2.8 (about 2.6 kg, 30 x 20 x 15 cm,
brushless thrusters of roughly 5-10 N), as no source gives its hydrodynamic
coefficients: added mass from a box of water about the hull's size, damping
chosen so the vehicle's top speed near 1 m/s matches the maker's figure.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field, PositiveFloat

from eaauvs import (ActuatorSpec, Contributor, Environment, ForceContributor, Plant, PlantParams, PlantState,
                    RigidBody, ThrustAllocator)

from .forces import Damping, Restoring
from .forces.restoring import FreeSurface
from .sensors import Camera, CameraParams, Dvl, DvlParams, Imu, PressureSensor, Sensor, power_sensors

__all__ = ["OpenROV", "OpenROVParams", "THRUSTER_INPUTS", "Thrusters"]


class OpenROVParams(PlantParams):
    integration_step: PositiveFloat = Field(
        0.02, le=0.05, description="s; one RK4 step per 50 Hz tick: the fastest dynamics (thruster lag 0.15 s, "
                                   "heave 0.2 s) are 7 steps long, well inside RK4's stability and accuracy")
    mass: PositiveFloat = Field(2.6, description="kg (assumed, maker's figure)")
    inertia: tuple[float, float, float] = Field((0.02, 0.03, 0.03), description="Ixx Iyy Izz about the CG, kg m^2 (assumed)")
    cg_below_cb: PositiveFloat = Field(0.05, description="m, CG below CB (assumed, ballast low in the hull)")
    buoyancy: PositiveFloat | None = Field(
        None, description="N, B fully submerged; none: neutral, B = W (assumed: an ROV trimmed neutral for "
                          "station keeping; give W plus a little to make it float when its thrusters stop)")
    height_m: PositiveFloat = Field(0.15, description="m, the frame's height (assumed, the maker's 30 x 20 x 15 cm)")
    free_surface: bool = Field(
        True, description="B follows the submerged fraction of the frame's height (linear, centred on the CB) "
                          "near the surface; false: fully buoyant at any depth")
    added_mass: tuple[float, float, float, float, float, float] = Field(
        (1.5, 3.0, 4.5, 0.01, 0.02, 0.015), description="X_udot.. N_rdot magnitudes (assumed)")
    linear_damping: tuple[float, float, float, float, float, float] = Field(
        (4.0, 8.0, 10.0, 1.0, 1.5, 1.2), description="N s/m, N m s/rad (assumed)")
    quadratic_damping: tuple[float, float, float, float, float, float] = Field(
        (14.0, 25.0, 30.0, 0.5, 1.0, 0.6), description="N s^2/m^2, N m s^2/rad^2 (assumed: ~1 m/s at full thrust)")
    thruster_max_n: PositiveFloat = Field(9.0, description="N forward per thruster (assumed)")
    thruster_reverse_ratio: float = Field(0.6, gt=0.0, le=1.0, description="reverse thrust / forward (assumed)")
    thruster_time_constant: PositiveFloat = Field(0.15, description="s (assumed)")
    thruster_half_spacing: PositiveFloat = Field(0.09, description="m, horizontal thrusters at y = +-this")
    thruster_inputs: bool = Field(
        False, description="false: the actuators are the wrench demand (thrust N, heave N, yaw N m), allocated "
                           "by the plant; true: the three thruster forces (thruster_port_n, thruster_starboard_n, "
                           "thruster_vertical_n, N), for a controller that allocates itself")


THRUSTER_INPUTS = ("thruster_port_n", "thruster_starboard_n", "thruster_vertical_n")  # the columns of B


class Thrusters(Contributor):
    """Three thrusters with first-order lags; the demanded wrench is allocated to them."""

    name = "thrusters"

    def __init__(self, p: OpenROVParams) -> None:
        d = p.thruster_half_spacing
        # columns: port, starboard, vertical; rows: X, Z, N. Port at y = -d pushing +x gives N = +d f.
        self.B = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0], [d, -d, 0.0]])
        fmax = p.thruster_max_n
        fmin = -fmax * p.thruster_reverse_ratio
        self.allocator = ThrustAllocator(self.B, [fmin] * 3, [fmax] * 3)
        self.tau_time = p.thruster_time_constant
        self.direct = p.thruster_inputs
        self.f = np.zeros(3)
        self.f_cmd = np.zeros(3)
        self.saturated = False
        self._demand = (0.0, 0.0, 0.0)

    def _allocate(self, inputs: dict[str, float]) -> None:
        if self.direct:  # the thruster forces themselves, each within its limits
            f = np.array([inputs.get(name, 0.0) for name in THRUSTER_INPUTS])
            self.f_cmd = np.clip(f, self.allocator.f_min, self.allocator.f_max)
            return
        demand = (inputs.get("thrust", 0.0), inputs.get("heave", 0.0), inputs.get("yaw", 0.0))
        if demand != self._demand:
            self._demand = demand
            a = self.allocator.allocate(demand)
            self.f_cmd, self.saturated = a.forces, a.saturated

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        x, z, n = self.B @ self.f
        return np.array((x, 0.0, z, 0.0, 0.0, n))

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        self._allocate(inputs)
        self.f = self.f + (dt / self.tau_time) * (self.f_cmd - self.f) if dt < self.tau_time else self.f_cmd.copy()

    def internal(self) -> dict[str, float]:
        return {"thruster_port_n": float(self.f[0]), "thruster_starboard_n": float(self.f[1]),
                "thruster_vertical_n": float(self.f[2]), "allocation_saturated": float(self.saturated)}


class OpenROV(Plant):
    """OpenROV 2.8-class ROV: two horizontal thrusters and one vertical, with thrust allocation."""

    Params = OpenROVParams
    loop = 50.0
    # The envelope's hold and surface for a hovering vehicle: it stops, holds its station and depth by
    # thrust, and surfaces by heave thrust on the depth setpoint.
    safety_defaults = {"hold_speed_m_s": 0.0, "surface_speed_m_s": 0.0, "hold_position": True}

    def build(self, env: Environment) -> tuple[RigidBody, list[ForceContributor]]:
        return build_openrov(self.params, env)  # type: ignore[arg-type]

    def sensor_models(self) -> list[Sensor]:
        """IMU, depth, battery, leak and housing pressure; the camera is there but off unless a mission
        enables it (``params: {sensors: {camera: {enabled: true}}}``), since rendering costs real time; and
        the forward obstacle sonar ``sonar_forward``, an accessory, off unless a mission enables it the same
        way (last, so the others keep their seeds). A small DVL (bottom lock within its altitude range, so
        the environment needs a ``bottom_depth``), off unless a mission enables it:
        ``params: {sensors: {dvl: {enabled: true}}}``; station keeping needs its velocity."""
        from .sensors import forward_sonar  # here, so that only this list changes

        return [Imu(), PressureSensor(), Camera(CameraParams(enabled=False)), *power_sensors(),
                forward_sonar((0.2, 0.0, 0.0), enabled=False), Dvl(DvlParams(enabled=False))]

    def actuators(self) -> list[ActuatorSpec]:
        p: OpenROVParams = self.params  # type: ignore[assignment]
        if p.thruster_inputs:
            reverse = -p.thruster_max_n * p.thruster_reverse_ratio
            return [ActuatorSpec(name, "N", reverse, p.thruster_max_n) for name in THRUSTER_INPUTS]
        limit = 2 * p.thruster_max_n
        return [ActuatorSpec("thrust", "N", -limit, limit), ActuatorSpec("heave", "N", -p.thruster_max_n,
                                                                         p.thruster_max_n),
                ActuatorSpec("yaw", "N m", -limit * p.thruster_half_spacing, limit * p.thruster_half_spacing)]


def build_openrov(p: OpenROVParams, env: Environment) -> tuple[RigidBody, list[ForceContributor]]:
    r_g = (0.0, 0.0, p.cg_below_cb)
    body = RigidBody(p.mass, r_g, np.diag(p.inertia), np.diag(p.added_mass))
    volume = None if p.buoyancy is None else p.buoyancy / (env.rho * env.g)
    surface = FreeSurface(p.height_m, "box") if p.free_surface else None
    contributors: list[ForceContributor] = [
        Restoring(p.mass, r_g, (0.0, 0.0, 0.0), volume=volume, surface=surface),
        Damping(p.linear_damping, p.quadratic_damping),
        Thrusters(p),
    ]
    return body, contributors
