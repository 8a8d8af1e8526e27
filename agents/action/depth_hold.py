"""Depth hold: a PID from the best 'depth' representation to the heave demand (N, positive down).

An :class:`~eaauvs._action.ActionAgent` for a vehicle with a heave actuator
(the OpenROV's ``heave``). The depth it holds is, in this order: the safety
envelope's override at ``hold`` and ``surface`` (the held depth, or 0 m to
surface), a ``setpoint/depth`` (from a behaviour or a script; refused out of
[0, ``max_depth``], dropped when stale), else ``target``, its standing
order from the mission file. At the envelope's ``all_stop`` it commands zero
heave and resets the PID, so nothing winds up while stopped.

The PID (:class:`eaauvs._controllers.PID`) has its derivative on the measurement,
filtered, conditional-integration anti-windup and output saturation. It
updates when a new depth representation arrives (dt from the stamps); with no
valid and fresh depth it publishes nothing, so the plant keeps the last
command. Its safe state is zero heave.
"""

from __future__ import annotations

from pydantic import Field, PositiveFloat, model_validator

from eaauvs import PID, ActionAgent, ActionParams, PIDGains, SetpointRange
from eaauvs.preflight import Command, Target


class DepthHoldParams(ActionParams):
    target: float = Field(5.0, ge=0.0, description="m, the depth held when no setpoint is in force")
    kp: float = Field(10.0, ge=0.0, description="N/m")
    ki: float = Field(0.1, ge=0.0, description="N/(m s)")
    kd: float = Field(15.0, ge=0.0, description="N s/m")
    derivative_tau: float = Field(0.3, ge=0.0, description="s, derivative filter")
    limit: PositiveFloat = Field(9.0, description="N, heave demand limit")
    max_age: PositiveFloat = Field(1.0, description="s; older depth is not used")
    max_depth: PositiveFloat = Field(100.0, description="m, the deepest depth setpoint accepted")

    @model_validator(mode="after")
    def _target_within(self) -> "DepthHoldParams":
        if self.target > self.max_depth:
            raise ValueError(f"target ({self.target:g} m) is deeper than max_depth ({self.max_depth:g} m)")
        return self


class DepthHold(ActionAgent[DepthHoldParams]):
    """PID depth controller on the heave demand; obeys setpoints and the safety envelope."""

    Params = DepthHoldParams
    tunable = {"target": (0.0, 100.0)}  # m; read by default_setpoints at every step
    actuators = {"heave": 0.0}
    units = {"heave": "N"}

    @classmethod
    def preflight_targets(cls, params: DepthHoldParams) -> list[Target | Command]:
        return [Target(("target",), depth=params.target, what="the depth target"), Command((), "heave")]

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        return {"depth": SetpointRange(0.0, self.params.max_depth, "m")}

    def default_setpoints(self) -> dict[str, float]:
        return {"depth": self.params.target}

    async def prepare(self) -> None:
        p = self.params
        self.pid = PID(PIDGains(kp=p.kp, ki=p.ki, kd=p.kd, derivative_tau=p.derivative_tau,
                                out_min=-p.limit, out_max=p.limit))
        self.last_stamp: float | None = None

    def on_all_stop(self) -> None:
        self.pid.reset()
        self.last_stamp = None

    def control(self, now: float, dt: float) -> dict[str, float]:
        p = self.params
        ctx = self.ctx
        target = self.setpoints.get("depth")
        rep = ctx.reps.best("depth", max_age=p.max_age)
        if rep is None or target is None:
            return {}
        if self.last_stamp is None or rep.stamp > self.last_stamp:
            step = rep.stamp - self.last_stamp if self.last_stamp is not None else (ctx.period or 0.02)
            self.last_stamp = rep.stamp
            self.pid.update(target, float(rep.value["depth"]), step)  # type: ignore[arg-type]
        return {"heave": self.pid.output}
