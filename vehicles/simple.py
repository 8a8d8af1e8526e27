"""A simple 4-DOF vehicle: surge, heave and yaw with quadratic drag.

A placeholder plant for the core runtime until the 6-DOF rigid-body plants
land. It takes three actuator commands and publishes a pressure and a compass
sensor with Gaussian noise, and the truth.

Model (body frame x forward, z down; NED position):
    m u' = X - Xuu u|u|          x' = u cos(psi),  y' = u sin(psi)
    m w' = Z - Zww w|w|          z' = w
    Izz r' = N - Nr r            psi' = r
integrated with semi-implicit Euler (velocities, then positions) at the
vehicle's rate.
"""

from __future__ import annotations

import math

from pydantic import Field, PositiveFloat

from eaauvs import ActuatorCommand, Params, ScalarSample, Truth, Vehicle

G = 9.81  # m/s^2
P_ATM = 101_325.0  # Pa


class SimpleParams(Params):
    mass: PositiveFloat = Field(30.0, description="kg, including added mass")
    izz: PositiveFloat = Field(3.5, description="kg m^2, including added inertia")
    x_uu: PositiveFloat = Field(12.0, description="surge quadratic drag, N s^2/m^2")
    z_ww: PositiveFloat = Field(60.0, description="heave quadratic drag, N s^2/m^2")
    n_r: PositiveFloat = Field(8.0, description="yaw linear damping, N m s")
    max_thrust: PositiveFloat = Field(40.0, description="N, each of surge and heave")
    max_yaw_moment: PositiveFloat = Field(5.0, description="N m")
    rho: PositiveFloat = Field(1025.0, description="sea-water density, kg/m^3")
    pressure_noise_pa: float = Field(50.0, ge=0.0, description="1-sigma, Pa (about 5 mm of water)")
    compass_noise_rad: float = Field(0.005, ge=0.0, description="1-sigma, rad")
    sensor_hz: PositiveFloat = Field(10.0, description="pressure and compass rate, Hz")
    truth_hz: PositiveFloat = Field(10.0, description="truth rate, Hz")
    initial_depth: float = Field(0.0, ge=0.0, description="m")
    initial_heading_deg: float = Field(0.0, description="deg")


def _clip(v: float, limit: float) -> float:
    return max(-limit, min(limit, v))


class SimpleVehicle(Vehicle):
    """4-DOF surge/heave/yaw vehicle with pressure and compass sensors (placeholder plant)."""

    Params = SimpleParams
    loop = 100.0

    async def setup(self) -> None:
        p: SimpleParams = self.params  # type: ignore[assignment]
        self.x = self.y = self.u = self.w = self.r = 0.0
        self.z = p.initial_depth
        self.psi = math.radians(p.initial_heading_deg)
        self.cmd = {"thrust": 0.0, "heave": 0.0, "yaw": 0.0}
        self.subs = {name: self.ctx.subscribe(f"actuator/{name}", ActuatorCommand) for name in self.cmd}
        self.sensor_every = max(1, round(1.0 / (p.sensor_hz * self.ctx.period)))
        self.truth_every = max(1, round(1.0 / (p.truth_hz * self.ctx.period)))
        self.k = 0

    def step(self) -> None:
        p: SimpleParams = self.params  # type: ignore[assignment]
        for name, sub in self.subs.items():
            if sub.latest is not None:
                self.cmd[name] = sub.latest.value
        dt = self.ctx.period
        thrust = _clip(self.cmd["thrust"], p.max_thrust)
        heave = _clip(self.cmd["heave"], p.max_thrust)
        yaw = _clip(self.cmd["yaw"], p.max_yaw_moment)
        self.u += dt * (thrust - p.x_uu * self.u * abs(self.u)) / p.mass
        self.w += dt * (heave - p.z_ww * self.w * abs(self.w)) / p.mass
        self.r += dt * (yaw - p.n_r * self.r) / p.izz
        self.x += dt * self.u * math.cos(self.psi)
        self.y += dt * self.u * math.sin(self.psi)
        self.z = max(0.0, self.z + dt * self.w)  # the surface stops it
        if self.z == 0.0 and self.w < 0.0:
            self.w = 0.0
        self.psi = math.remainder(self.psi + dt * self.r, math.tau)
        t = self.ctx.now()
        rng = self.ctx.rng
        if self.k % self.sensor_every == 0:
            pressure = P_ATM + p.rho * G * self.z + rng.normal(0.0, p.pressure_noise_pa)
            self.ctx.publish("sensor/pressure", ScalarSample(t=t, value=pressure, unit="Pa"))
            heading = math.remainder(self.psi + rng.normal(0.0, p.compass_noise_rad), math.tau)
            self.ctx.publish("sensor/compass", ScalarSample(t=t, value=heading, unit="rad"))
        if self.k % self.truth_every == 0:
            self.ctx.publish("truth", Truth(t=t, eta=(self.x, self.y, self.z, 0.0, 0.0, self.psi),
                                            nu=(self.u, 0.0, self.w, 0.0, 0.0, self.r),
                                            state={name + "_cmd": v for name, v in self.cmd.items()}))
        self.k += 1

    def safe(self) -> None:
        self.cmd = {"thrust": 0.0, "heave": 0.0, "yaw": 0.0}
