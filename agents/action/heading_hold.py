"""Heading hold: a PD from the best 'heading' to the yaw moment, and the surge thrust.

An :class:`~eaauvs._action.ActionAgent` for a vehicle with ``thrust`` (surge
force, N) and ``yaw`` (moment, N m) actuators: the OpenROV's wrench demand.

- **heading -> yaw**: N = sat(Kp e_psi - Kd r), e_psi = ssa(psi_d - psi) the
  short way round, r the heading's rate between representation stamps. The
  heading held is the safety envelope's override at ``hold`` and ``surface``,
  else a ``setpoint/heading``, else ``heading_deg`` from the mission file.
- **surge**: the constant ``thrust`` of the mission file while no speed
  setpoint is in force; with one (a ``setpoint/speed``, or the envelope's
  ``speed`` override: 0 m/s by default, which stops a hovering vehicle),
  the steady thrust at that speed, X = X_u u_d + X_uu u_d |u_d| (the plant's
  linear and quadratic surge damping, as ``rov-autopilot``'s feed-forward),
  clipped to [-``max_thrust``, ``max_thrust``]. There is no surge feedback:
  this agent reads only the heading.

With no valid and fresh heading it publishes the surge thrust only (the
plant keeps the last yaw moment). At the envelope's ``all_stop`` it commands
zero thrust and zero moment; that is also its safe state.
"""

from __future__ import annotations

import math

from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import ActionAgent, ActionParams, SetpointRange


class HeadingHoldParams(ActionParams):
    heading_deg: float = Field(0.0, ge=-360.0, le=360.0, description="deg from north, held when no heading "
                               "setpoint is in force")
    thrust: float = Field(10.0, ge=0.0, description="N, the constant surge thrust when no speed setpoint is in force")
    kp: float = Field(4.0, ge=0.0, description="N m/rad")
    kd: float = Field(6.0, ge=0.0, description="N m s/rad")
    limit: PositiveFloat = Field(5.0, description="N m, yaw moment limit")
    max_age: PositiveFloat = Field(1.0, description="s; older heading is not used")
    surge_linear_damping: NonNegativeFloat = Field(4.0, description="N s/m, the plant's X_u (speed feed-forward; "
                                                   "the OpenROV's)")
    surge_quadratic_damping: NonNegativeFloat = Field(14.0, description="N s^2/m^2, the plant's X_uu (speed "
                                                      "feed-forward; the OpenROV's)")
    max_speed: PositiveFloat = Field(1.0, description="m/s, the largest speed setpoint accepted (either way)")
    max_thrust: PositiveFloat = Field(18.0, description="N, the largest surge thrust from a speed setpoint "
                                      "(the OpenROV's two 9 N thrusters)")


class HeadingHold(ActionAgent[HeadingHoldParams]):
    """PD heading controller on the yaw moment, with constant (or speed-set) surge thrust."""

    Params = HeadingHoldParams
    tunable = {"heading_deg": (-360.0, 360.0)}  # deg; read by default_setpoints at every step
    actuators = {"thrust": 0.0, "yaw": 0.0}
    units = {"thrust": "N", "yaw": "N m"}

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        p = self.params
        return {"heading": SetpointRange(-math.pi, math.pi, "rad", wrap=True),
                "speed": SetpointRange(-p.max_speed, p.max_speed, "m/s")}

    def default_setpoints(self) -> dict[str, float]:
        return {"heading": math.radians(self.params.heading_deg)}

    async def prepare(self) -> None:
        self.last: tuple[float, float] | None = None  # (stamp, heading) of the last representation used

    def on_all_stop(self) -> None:
        self.last = None

    def control(self, now: float, dt: float) -> dict[str, float]:
        p = self.params
        commands = {"thrust": self._thrust(p)}
        rep = self.ctx.reps.best("heading", max_age=p.max_age)
        psi_d = self.setpoints.get("heading")
        if rep is None or psi_d is None:
            return commands
        heading = float(rep.value["heading"])  # type: ignore[arg-type]
        error = math.remainder(psi_d - heading, math.tau)
        rate = 0.0
        if self.last is not None and rep.stamp > self.last[0]:
            rate = math.remainder(heading - self.last[1], math.tau) / (rep.stamp - self.last[0])
        if self.last is None or rep.stamp > self.last[0]:
            self.last = (rep.stamp, heading)
        commands["yaw"] = max(-p.limit, min(p.limit, p.kp * error - p.kd * rate))
        return commands

    def _thrust(self, p: HeadingHoldParams) -> float:
        u_d = self.setpoints.get("speed")
        if u_d is None:
            return p.thrust
        x = p.surge_linear_damping * u_d + p.surge_quadratic_damping * u_d * abs(u_d)
        return max(-p.max_thrust, min(p.max_thrust, x))
