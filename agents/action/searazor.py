"""The Searazor's low-level controllers (seed 000, "Thruster" and "Wheels"): attitude and wheel speeds.

``searazor-attitude`` tracks ``theta_surface`` (rad, the chassis-to-hull
angle; the paper's theta = -23 deg is +23 deg here, see ``vehicles.searazor``)
with a PID on the thruster angle (``thruster_angle_rad``): the paper's
attitude loop, whose output the rate-limited, lagging servo then follows
(Figure 13). Measured angle: the best ``hull_attitude`` representation;
never the truth. Our sign: a positive thruster angle lifts the nose
(M_y = F_th L sin alpha, eq. 8), so the PID's output has the sign of the
angle error.

``searazor-wheels`` runs one PID per wheel (Figure 14's "separate PID
controllers") from the wheel speed to the motor torque
(``wheel_left_torque_nm``, ``wheel_right_torque_nm``). Measured speeds: the
best ``odometry`` representation (left_speed, right_speed in m/s, divided by
the wheel radius). References, rad/s:

    omega_left  = (hull_speed + turn_rate W / 2) / r
    omega_right = (hull_speed - turn_rate W / 2) / r     (turn_rate > 0 turns to starboard)

from ``hull_speed`` (m/s) and ``turn_rate`` (rad/s; either one alone takes
the other as 0), unless ``wheel_left_speed``/``wheel_right_speed`` (rad/s)
are set, which take precedence for their wheel.

Both obey the :class:`eaauvs._action.ActionAgent` base: refused and stale
setpoints, the envelope's overrides and all-stop. A controller without a
setpoint, or without a fresh and confident measurement, commands its safe
output (thruster straight, zero torque) and resets, so it starts bumpless
when both return; each absence is reported once as an event.
"""

from __future__ import annotations

import math
from typing import ClassVar

from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import PID, ActionAgent, ActionParams, PIDGains, SetpointRange

__all__ = ["SearazorAttitude", "SearazorAttitudeParams", "SearazorWheels", "SearazorWheelsParams"]


class SearazorAttitudeParams(ActionParams):
    kp: NonNegativeFloat = Field(10.0, description="rad of thruster angle per rad of theta error")
    ki: NonNegativeFloat = Field(4.0, description="rad per (rad s)")
    kd: NonNegativeFloat = Field(3.0, description="rad per (rad/s), on the measured angle")
    derivative_tau: NonNegativeFloat = Field(0.05, description="s, the derivative's low-pass filter")
    max_angle: PositiveFloat = Field(1.2, le=math.pi / 2, description="rad, command saturation (within the "
                                     "servo's +-90 deg)")
    rate_limit: PositiveFloat | None = Field(None, description="rad/s on the command; none: leave rate "
                                             "limiting to the servo, so that its lag shows")
    theta_min: float = Field(-0.2, ge=-math.pi / 2, description="rad, lowest theta_surface setpoint accepted")
    theta_max: float = Field(1.2, le=math.pi / 2, description="rad, highest theta_surface setpoint accepted")
    max_age: PositiveFloat = Field(0.1, description="s; an older hull_attitude is not used")
    min_confidence: float = Field(0.2, ge=0.0, le=1.0, description="below it the measurement is not used")


class SearazorAttitude(ActionAgent[SearazorAttitudeParams]):
    """PID from the hull_attitude's theta_surface to the thruster angle (seed 000, Figure 10)."""

    Params = SearazorAttitudeParams
    actuators: ClassVar[dict[str, float]] = {"thruster_angle_rad": 0.0}

    async def prepare(self) -> None:
        p = self.params
        if p.theta_max <= p.theta_min:
            raise ValueError(f"{self.ctx.name}: theta_max must exceed theta_min")
        self.pid = PID(PIDGains(kp=p.kp, ki=p.ki, kd=p.kd, derivative_tau=p.derivative_tau,
                                out_min=-p.max_angle, out_max=p.max_angle, rate_limit=p.rate_limit))
        self.last_stamp: float | None = None
        self.missing: str | None = None

    def on_all_stop(self) -> None:
        self.pid.reset()  # no integral wound up while stopped, no bump when the envelope clears
        self.last_stamp = None

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        p = self.params
        return {"theta_surface": SetpointRange(p.theta_min, p.theta_max, "rad")}

    def _absent(self, what: str) -> dict[str, float]:
        if self.missing != what:
            self.missing = what
            self.ctx.event("control.idle", f"{self.ctx.name}: {what}; thruster straight", "info", missing=what)
        self.pid.reset()
        self.last_stamp = None
        return dict(self.actuators)

    def control(self, now: float, dt: float) -> dict[str, float]:
        p = self.params
        ref = self.setpoints.get("theta_surface")
        if ref is None:
            return self._absent("no theta_surface setpoint")
        rep = self.ctx.reps.best("hull_attitude", max_age=p.max_age)
        if rep is None or rep.confidence < p.min_confidence:
            return self._absent("no fresh, confident hull_attitude")
        self.missing = None
        if self.last_stamp is None or rep.stamp > self.last_stamp:
            step = rep.stamp - self.last_stamp if self.last_stamp is not None else dt
            self.last_stamp = rep.stamp
            self.pid.update(ref, float(rep.value["theta_surface"]), step)  # type: ignore[arg-type]
        return {"thruster_angle_rad": self.pid.output}


class SearazorWheelsParams(ActionParams):
    kp: NonNegativeFloat = Field(0.4, description="N m per rad/s of wheel-speed error")
    ki: NonNegativeFloat = Field(2.0, description="N m per rad of accumulated wheel-speed error")
    kd: NonNegativeFloat = Field(0.0, description="N m per rad/s^2")
    derivative_tau: NonNegativeFloat = Field(0.05, description="s")
    torque_limit: PositiveFloat = Field(4.0, description="N m per motor (the Searazor's wheel_torque_limit)")
    wheel_radius: PositiveFloat = Field(0.048, description="m (the Searazor's wheel_radius)")
    width: PositiveFloat = Field(0.30, description="m, W, the track (the Searazor's width)")
    max_hull_speed: PositiveFloat = Field(1.0, description="m/s, the largest |hull_speed| accepted")
    max_turn_rate: PositiveFloat = Field(2.0, description="rad/s, the largest |turn_rate| accepted")
    max_wheel_speed: PositiveFloat = Field(30.0, description="rad/s, the largest |wheel speed| accepted")
    max_age: PositiveFloat = Field(0.1, description="s; an older odometry is not used")
    min_confidence: float = Field(0.0, ge=0.0, le=1.0, description="below it the odometry is not used")


class SearazorWheels(ActionAgent[SearazorWheelsParams]):
    """One PID per wheel, from the odometry's wheel speeds to the motor torques (seed 000, Figure 14)."""

    Params = SearazorWheelsParams
    actuators: ClassVar[dict[str, float]] = {"wheel_left_torque_nm": 0.0, "wheel_right_torque_nm": 0.0}
    SIDES: ClassVar[tuple[str, str]] = ("left", "right")

    async def prepare(self) -> None:
        p = self.params
        gains = PIDGains(kp=p.kp, ki=p.ki, kd=p.kd, derivative_tau=p.derivative_tau,
                         out_min=-p.torque_limit, out_max=p.torque_limit)
        self.pids = {side: PID(gains) for side in self.SIDES}
        self.last_stamp: float | None = None
        self.missing: dict[str, str | None] = {side: None for side in self.SIDES}

    def on_all_stop(self) -> None:
        for pid in self.pids.values():
            pid.reset()
        self.last_stamp = None

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        p = self.params
        return {"hull_speed": SetpointRange(-p.max_hull_speed, p.max_hull_speed, "m/s"),
                "turn_rate": SetpointRange(-p.max_turn_rate, p.max_turn_rate, "rad/s"),
                "wheel_left_speed": SetpointRange(-p.max_wheel_speed, p.max_wheel_speed, "rad/s"),
                "wheel_right_speed": SetpointRange(-p.max_wheel_speed, p.max_wheel_speed, "rad/s")}

    def references(self) -> dict[str, float | None]:
        """The wheel-speed references (rad/s) in force, per side (None: no setpoint for that wheel)."""
        p = self.params
        sp = self.setpoints
        v, turn = sp.get("hull_speed"), sp.get("turn_rate")
        derived: dict[str, float | None] = {"left": None, "right": None}
        if v is not None or turn is not None:
            v, turn = v or 0.0, turn or 0.0
            half = 0.5 * turn * p.width
            derived = {"left": (v + half) / p.wheel_radius, "right": (v - half) / p.wheel_radius}
        out: dict[str, float | None] = {}
        for side in self.SIDES:
            direct = sp.get(f"wheel_{side}_speed")
            out[side] = direct if direct is not None else derived[side]
        return out

    def _idle(self, side: str, what: str) -> float:
        if self.missing[side] != what:
            self.missing[side] = what
            self.ctx.event("control.idle", f"{self.ctx.name}: {side} wheel: {what}; zero torque", "info",
                           wheel=side, missing=what)
        self.pids[side].reset()
        return 0.0

    def control(self, now: float, dt: float) -> dict[str, float]:
        p = self.params
        refs = self.references()
        rep = self.ctx.reps.best("odometry", max_age=p.max_age)
        usable = rep is not None and rep.confidence >= p.min_confidence
        fresh = usable and (self.last_stamp is None or rep.stamp > self.last_stamp)  # type: ignore[union-attr]
        step = dt
        if fresh:
            step = rep.stamp - self.last_stamp if self.last_stamp is not None else dt  # type: ignore[union-attr]
            self.last_stamp = rep.stamp  # type: ignore[union-attr]
        out: dict[str, float] = {}
        for side in self.SIDES:
            ref = refs[side]
            if ref is None:
                out[f"wheel_{side}_torque_nm"] = self._idle(side, "no speed setpoint")
            elif not usable:
                out[f"wheel_{side}_torque_nm"] = self._idle(side, "no fresh odometry")
            else:
                self.missing[side] = None
                pid = self.pids[side]
                if fresh:
                    speed = float(rep.value[f"{side}_speed"]) / p.wheel_radius  # type: ignore[union-attr, arg-type]
                    pid.update(ref, speed, step)
                out[f"wheel_{side}_torque_nm"] = pid.output
        if not usable:
            self.last_stamp = None
        return out
