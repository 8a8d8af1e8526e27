"""The interface agent: the operator's one door to the vehicle, and the vehicle's summary for consoles.

**Commands.** Operator commands arrive from remote participants on ``operator/<command>`` as
:class:`~eaauvs._messages.SignedCommand` messages (the bus delivers nothing else there from outside a
vehicle's process). Each is checked end to end (:mod:`eaauvs.commands`: known signer, valid Ed25519
signature, the signer's role, a sequence number above the last, sent within the time window, after this
mission started, a body that is the command's model), then against what the vehicle can do now (a task
that exists, a tunable parameter within its bounds, control while no failsafe holds, ...). Every command
is answered on ``operator/reply`` (:class:`~eaauvs._messages.OperatorReply`: accepted, or refused and
why) and raises ``operator.command_accepted`` or ``operator.command_refused`` (warning). An accepted
command is republished in this process on ``command/<command>`` with ``by`` set to the authenticated
signer and ``t`` to the mission's clock, for the agent that carries it out: the safety envelope
(``ack``), the decision agent (``mission``, ``skip``, ``behaviour``), the named agent (``param``), or
this agent itself (``control``, ``heartbeat``, ``axes``). Remote participants cannot write
``command/**``, so an unsigned or forged command reaches nothing that acts.

**Control authority** is ``autonomy``, ``operator`` or ``failsafe`` (:class:`AuthorityState` on
``telemetry/authority``, on each change and once a second; every change is an ``operator.authority``
event with who and why). An operator ``control: request`` is granted unless a failsafe is in force; the
grant is a lease kept alive by the operator's heartbeats (and by its axes). No heartbeat for
``lease_s``, or the console's Zenoh liveliness token ``operator/alive/<signer>`` gone (a killed console
is seen within a second), and the ``failsafe`` takes over: it holds depth and heading (``hold``) or
rises to the surface (``surface``), raises ``danger.operator_link`` (critical) and stays latched until
an operator acknowledges (``ack``). ``control: release`` hands back to autonomy, where the plan left
off. While the operator or the failsafe holds authority, or the mission is paused, the decision agent
proposes nothing and this agent publishes the setpoints (source ``operator``), which every action agent
tracks and the safety envelope still overrides.

**Teleoperation** (``axes``, each in [-1, 1]) on a swimming vehicle: ``surge`` is the speed
(x ``max_speed_m_s``), ``heave`` the depth rate (x ``max_depth_rate_m_s``, + down) and ``yaw`` the
heading rate (x ``max_heading_rate_rad_s``, + starboard), integrated into depth and heading setpoints
at ``rate`` Hz. On the Searazor: ``surge`` is the wheels' speed along the hull (``hull_speed``),
``yaw`` the differential of the wheels (``turn_rate``), and ``heave`` the rate of the attitude target
(``theta_surface``) that the vectored thruster's angle holds; paused, it stops its wheels and holds its
attitude. No axes for ``deadman_s`` means zero. A paused mission holds its depth and heading, with
``pause_speed_m_s`` (a torpedo keeps way on to steer; an ROV stops and holds its position).

**Telemetry** (:class:`~eaauvs.operator_messages.Telemetry` on ``telemetry``, ``telemetry_hz``) from the
best valid representations, the decision agent's choice, the plan's events, the safety state and the
battery; camera frames as reduced JPEGs with the detected hull edges drawn (``telemetry/camera``,
``camera_hz``, ``camera_width_px`` wide) when the vehicle has a camera.

The runtime adds this agent (named ``interface``) whenever the mission has something to command: a
``safety`` section or ``network.commanders``. Its commanders come from ``network.commanders``.
"""

from __future__ import annotations

import base64
import math
import time
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import (Agent, BatterySample, CameraFrame, Decision, Event, OperatorReply, Params, Representation,
                    SafetyState, SignedCommand, make_setpoint)
from eaauvs.commands import Commander, CommandRefused, CommandVerifier, load_verify_key
from eaauvs.operator_messages import Authority, AuthorityState, Axes, CameraImage, PlanChart, Telemetry

__all__ = ["Interface", "InterfaceParams", "CommanderParams"]

class CommanderParams(Params):
    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", description="the signer's name in its commands")
    role: Literal["operator", "viewer"] = Field(description="operator: every command; viewer: none")
    public_key: Path = Field(description="its Ed25519 public key (PEM), e.g. operator.sign.pub from eaauvs keys init")


class InterfaceParams(Params):
    commanders: list[CommanderParams] = Field(default_factory=list, description="who may sign commands")
    window_s: PositiveFloat = Field(5.0, description="s; a command sent longer ago, or further ahead, is refused")
    vehicle_type: str = Field("", description="the mission's vehicle type (the runtime gives it)")
    tasks: list[str] = Field(default_factory=list, description="the plan's task names (the runtime gives them)")
    behaviours: list[str] = Field(default_factory=list, description="the plan's behaviour names (the runtime gives them)")
    tunables: dict[str, dict[str, tuple[float, float]]] = Field(
        default_factory=dict, description="agent -> parameter -> [low, high] tunable at run time (the runtime gives them)")
    start: Literal["auto", "operator"] = Field("auto", description="the plan starts by itself, or on an operator's start")
    chart: dict[str, Any] | None = Field(None, description="the plan view's chart, a PlanChart without 't' "
                                         "(the runtime gives it from the mission: eaauvs._chart)")
    chart_period_s: PositiveFloat = Field(5.0, description="s between two publications of the chart")
    telemetry_hz: PositiveFloat = Field(5.0, description="Hz")
    camera_hz: NonNegativeFloat = Field(2.0, description="Hz; 0: no camera images")
    camera_width_px: int = Field(320, ge=32, le=1920, description="pixels")
    lease_s: PositiveFloat = Field(2.0, description="s without a heartbeat before the failsafe takes over "
                                                    "(the safety section's operator_link_timeout)")
    deadman_s: PositiveFloat = Field(0.5, description="s without axes before they count as zero")
    failsafe: Literal["hold", "surface"] = Field("hold", description="what the failsafe does on a lost link")
    max_speed_m_s: PositiveFloat = Field(1.0, description="m/s at surge = 1")
    max_depth_rate_m_s: PositiveFloat = Field(0.3, description="m/s at heave = 1")
    max_heading_rate_rad_s: PositiveFloat = Field(0.3, description="rad/s at yaw = 1")
    max_hull_speed_m_s: PositiveFloat = Field(0.1, description="m/s along the hull at surge = 1 (Searazor)")
    max_turn_rate_rad_s: PositiveFloat = Field(0.3, description="rad/s on the hull at yaw = 1 (Searazor)")
    max_attitude_rate_rad_s: PositiveFloat = Field(0.1, description="rad/s of the attitude target at heave = 1, "
                                                   "which the vectored thruster's angle holds (Searazor)")
    max_theta_surface_rad: PositiveFloat = Field(0.6, description="rad, the attitude target's bound (Searazor)")
    pause_speed_m_s: NonNegativeFloat | None = Field(
        None, description="m/s while paused or in failsafe; none: 0.5 for a torpedo or REMUS (it steers only with "
                          "way on), 0 otherwise")


class Interface(Agent[InterfaceParams]):
    """Verifies and carries out operator commands; publishes telemetry and who controls the vehicle."""

    Params = InterfaceParams
    loop = 20.0
    description = "operator commands (signed, checked, answered), control authority, teleoperation, telemetry"

    async def setup(self) -> None:
        ctx = self.ctx
        p = self.params
        verifier = ctx.stash.get("verifier")
        if verifier is None:  # kept across restarts: a restart must not forget the sequence numbers seen
            commanders = [Commander(c.name, c.role, load_verify_key(c.public_key)) for c in p.commanders]
            verifier = ctx.stash["verifier"] = CommandVerifier(ctx.vehicle, commanders, window_s=p.window_s,
                                                               not_before_ns=time.time_ns())
        self.verifier: CommandVerifier = verifier
        self.authority: Authority = "autonomy"
        self.operator = ""
        self.since = ctx.now()
        self.reason = "the mission started"
        self.last_heartbeat = -math.inf
        self.axes: Axes | None = None
        self.axes_t = -math.inf
        self.hold: dict[str, float] | None = None  # the setpoints held while paused, in failsafe or teleoperated
        self.teleop_t = ctx.now()  # when the held setpoints were last integrated
        self.plan_state = "idle" if p.start == "operator" else "running"
        self.decision: Decision | None = None
        self.safety: SafetyState | None = None
        self.consoles: set[str] = set()
        self.next_telemetry = ctx.now()
        self.next_camera = ctx.now()
        self.next_authority = ctx.now()
        self.next_chart = ctx.now()
        self.chart = PlanChart.model_validate({**p.chart, "t": 0.0}) if p.chart is not None else None
        self.battery = ctx.subscribe("sensor/battery", BatterySample, latest_only=True)
        self.camera = ctx.subscribe("sensor/camera", CameraFrame, latest_only=True) if p.camera_hz > 0 else None
        ctx.subscribe("behaviour/decision", Decision, callback=self._on_decision)
        ctx.subscribe("safety/state", SafetyState, callback=self._on_safety)
        ctx.subscribe("event/plan", Event, callback=self._on_plan_event)
        # one subscription for every command key: one signer's commands are taken in the order they were
        # sent, whatever the key, so that their sequence numbers rise (one inlet per key could reorder them)
        ctx.subscribe("operator/*", SignedCommand, callback=self._on_command)
        ctx.bus.watch_liveliness(ctx.key("operator/alive/*"), self._on_console)
        self._publish_authority()

    # -- commands -----------------------------------------------------------------------------------

    def _on_command(self, key: str, cmd: SignedCommand) -> None:
        ctx = self.ctx
        name = key.rsplit("/", 1)[-1]
        if name == "reply":
            return  # the vehicle's own answers' key
        now = ctx.now()
        try:
            accepted = self.verifier.check(cmd, name)
            body = accepted.body
            update: dict[str, object] = {}
            if "by" in type(body).model_fields:
                update["by"] = accepted.signer
            if "t" in type(body).model_fields:
                update["t"] = now
            body = body.model_copy(update=update) if update else body
            self._check_feasible(name, body, accepted.signer)
        except CommandRefused as exc:
            reason = str(exc)
            ctx.publish("operator/reply", OperatorReply(t=now, command=name, signer=cmd.signer, seq=cmd.seq,
                                                        accepted=False, reason=reason))
            ctx.event("operator.command_refused", f"refused {name} from {cmd.signer!r}: {reason}", "warning",
                      command=name, signer=cmd.signer, seq=cmd.seq, reason=reason)
            return
        ctx.publish("operator/reply", OperatorReply(t=now, command=name, signer=accepted.signer, seq=accepted.seq,
                                                    accepted=True))
        if name not in ("heartbeat", "axes"):  # the lease's keep-alives are not worth an event each
            ctx.event("operator.command_accepted", f"{name} from {accepted.signer} ({accepted.role})", "info",
                      command=name, signer=accepted.signer, role=accepted.role, seq=accepted.seq)
        self._carry_out(name, body, accepted.signer, now)

    def _check_feasible(self, name: str, body: Any, signer: str) -> None:
        """Refuse, with the reason, what the vehicle cannot do now (CommandRefused)."""
        p = self.params
        if name == "mission":
            action = body.action
            allowed = {"start": ("idle",), "pause": ("running",), "resume": ("paused",),
                       "abort": ("idle", "running", "paused")}[action]
            if self.plan_state not in allowed:
                raise CommandRefused(f"cannot {action}: the plan is {self.plan_state}")
        elif name == "skip":
            if body.task not in p.tasks:
                raise CommandRefused(f"no plan task {body.task!r}; the tasks: {', '.join(p.tasks) or 'none'}")
            if self.plan_state not in ("running", "paused"):
                raise CommandRefused(f"cannot skip: the plan is {self.plan_state}")
        elif name == "behaviour":
            if body.behaviour not in p.behaviours:
                raise CommandRefused(f"no behaviour {body.behaviour!r} in the plan; the behaviours: "
                                     f"{', '.join(p.behaviours) or 'none'}")
        elif name == "param":
            declared = p.tunables.get(body.agent)
            if declared is None:
                raise CommandRefused(f"agent {body.agent!r} declares no parameter tunable at run time; those that do: "
                                     f"{', '.join(sorted(p.tunables)) or 'none'}")
            bounds = declared.get(body.name)
            if bounds is None:
                raise CommandRefused(f"{body.agent}.{body.name} is not tunable at run time; tunable: "
                                     f"{', '.join(sorted(declared))}")
            value = body.value
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise CommandRefused(f"{body.agent}.{body.name} takes a number in [{bounds[0]:g}, {bounds[1]:g}]")
            if not bounds[0] <= value <= bounds[1]:
                raise CommandRefused(f"{body.agent}.{body.name} = {value:g} is outside its bounds "
                                     f"[{bounds[0]:g}, {bounds[1]:g}]")
        elif name == "control":
            if body.action == "request":
                if self.authority == "failsafe":
                    raise CommandRefused(f"the failsafe is in force ({self.reason}); acknowledge it first")
                if self.authority == "operator" and self.operator != signer:
                    raise CommandRefused(f"{self.operator!r} holds control; it must release it first")
            elif self.authority != "operator" or self.operator != signer:
                raise CommandRefused(f"{signer!r} does not hold control")
        elif name in ("heartbeat", "axes"):
            if self.authority != "operator" or self.operator != signer:
                raise CommandRefused(f"{signer!r} does not hold control")

    def _carry_out(self, name: str, body: Any, signer: str, now: float) -> None:
        if name == "heartbeat":
            self.last_heartbeat = now
            return
        if name == "axes":
            self.last_heartbeat = now
            self._teleoperate(now)  # integrate up to now with the old axes, then publish the new ones at once
            self.axes, self.axes_t = body, now
            self._teleoperate(now)
            return
        if name == "control":
            if body.action == "request":
                self.last_heartbeat = now
                self.axes, self.axes_t = None, -math.inf
                self._set_authority("operator", signer, f"granted to {signer}" + (f": {body.reason}" if body.reason else ""))
            else:
                self._set_authority("autonomy", "", f"released by {signer}")
            return
        if name == "mission":
            self.plan_state = {"start": "running", "pause": "paused", "resume": "running",
                               "abort": "aborted"}[body.action]
            self._update_hold()
        if name == "ack" and self.authority == "failsafe":
            self._set_authority("autonomy", "", f"failsafe acknowledged by {signer}")
        self.ctx.publish(f"command/{name}", body)

    # -- authority ------------------------------------------------------------------------------------

    def _on_console(self, key: str, alive: bool) -> None:
        who = key.rsplit("/", 1)[-1]
        if alive:
            self.consoles.add(who)
        else:
            self.consoles.discard(who)
            if self.authority == "operator" and who == self.operator:
                self._failsafe(f"the console of {who} is gone (its Zenoh liveliness token was lost)")

    def _failsafe(self, why: str) -> None:
        p = self.params
        operator = self.operator
        self._set_authority("failsafe", "", why)
        self.ctx.event("danger.operator_link", f"operator link lost: {why}; failsafe: {p.failsafe}, until acknowledged",
                       "critical", operator=operator, failsafe=p.failsafe)

    def _set_authority(self, authority: Authority, operator: str, reason: str) -> None:
        ctx = self.ctx
        previous = self.authority
        self.authority, self.operator, self.reason, self.since = authority, operator, reason, ctx.now()
        self.hold = None
        self._update_hold()
        ctx.event("operator.authority", f"control: {previous} -> {authority} ({reason})",
                  "warning" if authority == "failsafe" else "info",
                  authority=authority, previous=previous, operator=operator, reason=reason)
        self._publish_authority()

    def _publish_authority(self) -> None:
        p = self.params
        now = self.ctx.now()
        self.next_authority = now + 1.0
        self.ctx.publish("telemetry/authority", AuthorityState(t=now, authority=self.authority, operator=self.operator,
                                                               since=self.since, reason=self.reason,
                                                               lease_s=p.lease_s))

    # -- setpoints while the operator, the failsafe or a pause holds the vehicle ------------------------

    def _steering(self) -> bool:
        return self.authority != "autonomy" or self.plan_state == "paused"

    def _update_hold(self) -> None:
        if not self._steering():
            self.hold = None
            return
        if self.hold is not None:
            return
        p = self.params
        reps = self.ctx.reps
        hold: dict[str, float] = {}
        if p.vehicle_type == "searazor":  # on the hull: stop the wheels, hold the attitude the thruster keeps
            hold = {"hull_speed": 0.0, "turn_rate": 0.0}
            theta = _value(reps.best("hull_attitude"), "theta_surface")
            if theta is not None:
                hold["theta_surface"] = theta
            self.hold = hold
            self.teleop_t = self.ctx.now()
            return
        depth = _value(reps.best("depth"), "depth")
        heading = _value(reps.best("heading"), "heading")
        if heading is None:
            heading = _value(reps.best("attitude"), "psi")
        if depth is not None:
            hold["depth"] = 0.0 if (self.authority == "failsafe" and p.failsafe == "surface") else depth
        if heading is not None:
            hold["heading"] = heading
        speed = p.pause_speed_m_s
        if speed is None:
            speed = 0.5 if p.vehicle_type in ("torpedo", "remus100") else 0.0
        hold["speed"] = speed
        if p.vehicle_type == "openrov" and self.authority != "operator":
            nav = reps.best("navigation")
            if nav is not None and isinstance(nav.value.get("x"), float) and isinstance(nav.value.get("y"), float):
                hold["north"], hold["east"] = nav.value["x"], nav.value["y"]
        self.hold = hold
        self.teleop_t = self.ctx.now()

    def _teleoperate(self, now: float) -> None:
        """Integrate the rates since the last call and publish the held setpoints (at every tick, and at once
        on new axes, so that a stick's move reaches the controllers without waiting for a tick)."""
        p = self.params
        hold = self.hold
        dt = max(0.0, now - self.teleop_t)
        self.teleop_t = now
        if hold is None:
            return
        if self.authority == "operator" and p.vehicle_type == "searazor":
            axes = self.axes if (self.axes is not None and now - self.axes_t <= p.deadman_s) else None
            surge, heave, yaw = (axes.surge, axes.heave, axes.yaw) if axes is not None else (0.0, 0.0, 0.0)
            hold["hull_speed"] = surge * p.max_hull_speed_m_s
            hold["turn_rate"] = yaw * p.max_turn_rate_rad_s
            if "theta_surface" in hold:
                theta = hold["theta_surface"] + heave * p.max_attitude_rate_rad_s * dt
                hold["theta_surface"] = min(p.max_theta_surface_rad, max(-p.max_theta_surface_rad, theta))
        elif self.authority == "operator":
            axes = self.axes if (self.axes is not None and now - self.axes_t <= p.deadman_s) else None
            surge, heave, yaw = (axes.surge, axes.heave, axes.yaw) if axes is not None else (0.0, 0.0, 0.0)
            hold["speed"] = surge * p.max_speed_m_s
            if "depth" in hold:
                hold["depth"] = max(0.0, hold["depth"] + heave * p.max_depth_rate_m_s * dt)
            if "heading" in hold:
                h = hold["heading"] + yaw * p.max_heading_rate_rad_s * dt
                hold["heading"] = (h + math.pi) % (2.0 * math.pi) - math.pi
        for variable, value in hold.items():
            self.ctx.publish(f"setpoint/{variable}", make_setpoint(now, variable, float(value), "operator"))

    # -- what it hears ----------------------------------------------------------------------------------

    def _on_decision(self, key: str, d: Decision) -> None:
        self.decision = d

    def _on_safety(self, key: str, s: SafetyState) -> None:
        self.safety = s

    def _on_plan_event(self, key: str, ev: Event) -> None:
        state = {"plan.completed": "completed", "plan.failed": "failed", "plan.aborted": "aborted"}.get(ev.kind)
        if state is not None:
            self.plan_state = state
            self._update_hold()

    # -- the step ------------------------------------------------------------------------------------------

    def step(self) -> None:
        ctx = self.ctx
        p = self.params
        now = ctx.now()
        if self.authority == "operator" and now - self.last_heartbeat > p.lease_s:
            self._failsafe(f"no heartbeat from {self.operator} for {now - self.last_heartbeat:.1f} s "
                           f"(the lease is {p.lease_s:g} s)")
        if self._steering():
            self._update_hold()
            self._teleoperate(now)
        if now + 1e-9 >= self.next_authority:
            self._publish_authority()
            if self.decision is not None:  # the decision agent publishes on change only: a console that joins
                ctx.publish("telemetry/decision", self.decision)  # late sees the choice within a second
        if self.chart is not None and now + 1e-9 >= self.next_chart:
            self.next_chart = now + p.chart_period_s
            ctx.publish("telemetry/chart", self.chart.model_copy(update={"t": now}))
        if now + 1e-9 >= self.next_telemetry:
            self.next_telemetry = now + 1.0 / p.telemetry_hz
            ctx.publish("telemetry", self._telemetry(now))
        if self.camera is not None and now + 1e-9 >= self.next_camera and self.camera.latest is not None:
            self.next_camera = now + 1.0 / p.camera_hz
            image = self._camera_image(self.camera.latest)
            if image is not None:
                ctx.publish("telemetry/camera", image)

    def _telemetry(self, now: float) -> Telemetry:
        p = self.params
        reps = self.ctx.reps
        nav, att = reps.best("navigation"), reps.best("attitude")
        vel, depth, alt = reps.best("velocity"), reps.best("depth"), reps.best("altitude")
        position = _vec(nav, "x", "y", "z")
        attitude = _vec(att, "phi", "theta", "psi")
        velocity = _vec(vel, "u", "v", "w") or _vec(nav, "u", "v", "w")
        speed = math.hypot(velocity[0], velocity[1]) if velocity is not None else None
        d = self.decision
        battery = self.battery.latest
        return Telemetry(
            t=now, vehicle=self.ctx.vehicle, vehicle_type=p.vehicle_type, position=position, attitude=attitude,
            velocity=velocity, angular_rate=_vec(att, "p", "q", "r"), depth=_value(depth, "depth"),
            altitude=_value(alt, "altitude"), speed=speed, task=d.task if d is not None else "",
            task_index=d.task_index if d is not None else -1, plan_state=self.plan_state,  # type: ignore[arg-type]
            active=list(d.active) if d is not None and not self._steering() else [],
            authority=self.authority, operator=self.operator,
            safety_level=self.safety.level if self.safety is not None else "nominal",
            battery_soc=battery.soc if battery is not None else None)

    def _camera_image(self, frame: CameraFrame) -> CameraImage | None:
        import cv2

        p = self.params
        try:
            gray = frame.decode()
        except ValueError:
            return None
        scale = p.camera_width_px / frame.width
        img = cv2.cvtColor(cv2.resize(gray, (p.camera_width_px, max(1, round(frame.height * scale)))),
                           cv2.COLOR_GRAY2BGR)
        edges = self.ctx.reps.latest("hull_edges")
        lines = edges.value.get("lines") if edges is not None and edges.valid else None
        n = 0
        for line in lines if isinstance(lines, list) else []:
            if isinstance(line, list) and len(line) == 4 and all(isinstance(v, (int, float)) for v in line):
                x1, y1, x2, y2 = (int(round(float(v) * scale)) for v in line)
                cv2.line(img, (x1, y1), (x2, y2), (0, 200, 255), 2)
                n += 1
        ok, jpeg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 70])
        if not ok:
            return None
        return CameraImage(t=frame.t, width=img.shape[1], height=img.shape[0],
                           jpeg=base64.b64encode(jpeg.tobytes()).decode("ascii"), edges=n)


def _value(rep: Representation | None, field: str) -> float | None:
    if rep is None:
        return None
    v = rep.value.get(field)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def _vec(rep: Representation | None, *fields: str) -> tuple[float, float, float] | None:
    values = [_value(rep, f) for f in fields]
    if any(v is None for v in values):
        return None
    return values[0], values[1], values[2]  # type: ignore[return-value]
