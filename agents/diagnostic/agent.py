"""The diagnostic agent: it watches the representations, the sensors behind them and the perception processes.

Seed 001, section 4: the diagnostic agent "oversees executions processing
algorithms of perception", "takes into account the processing time ... and
the cost", "examines new events ... a new danger or opportunities", checks
"the lighting conditions, the consistency between the movement of the robot
and the temporal coherence" of a camera, and can "invalidate representations
due to faulty sensors". It runs on the slow loop (2 Hz by default).

**Input.** Every representation on ``rep/**`` and every raw sample on
``sensor/<name>`` for the sensors watched (``watch_sensors``; by default
every sensor that declares itself next to its model, with its sample model,
check policy, products and role: ``agents/diagnostic/sensors.py``; samples
are dispatched on those declarations by sensor name, never by message type)
land in one bounded inbox (drop-oldest, counted); the slow step drains it, so
all the work is done in the slow loop and nothing is added to the publishers'
fast path. Also read: ``behaviour/prediction/**``, ``process/**``,
``behaviour/active`` and the perception processes' own error events
(``sensor.implausible``, ``sensor.out_of_range``).

**Checks** (``agents/diagnostic/checks/``, one module each, following
``shared/reference/diagnostics.md``). Per stream (:class:`StreamMonitor`, for
every representation (kind, source) and every raw sensor): timeout, latency,
stuck value, spike gate with its innovation CUSUM. Across streams, each a
:class:`~.checks.base.Check` that declares what it observes (representation
kinds, sensor roles, messages) and returns evidence for its alarms; the agent
dispatches to them and ticks them, in this order:

- ``cross.py``: pressure, DVL and IMU against each other, knowing their
  physics (``attitude_gyro.py``, ``strapdown.py``, ``vertical.py``; blame in
  ``agents/diagnostic/isolation.py``), with the probation of their sensors;
- ``yaw_rate.py``: the odometry's yaw rate against the gyro;
- ``lighting.py``: the camera's lighting, contrast and temporal coherence;
- ``coupling.py``: each behaviour's ``Prediction`` against what is perceived;
- ``resources.py``: the processes' declared loads against ``load_budget``;
  processes no active behaviour needs are inhibited (``control/<agent>``);
- ``bottom_lock.py``, ``camera_motion.py`` (the image's motion against the
  vehicle's own), ``obstacle.py``, ``leak.py``, ``adhesion.py``,
  ``battery.py``: on their samples only.

The depth's and the raw pressure's spike gates let through the change that
the IMU's vertical acceleration explains (a crawler sliding down its hull is
no spike), the DVL's the change of speed its surge acceleration explains; an
altimeter that sends pings without an echo is out of its range (an info
``sensor.no_echo``), not timed out; near theta = +-90 deg the heading is not
spike-gated.

**Verdicts.** Every fault condition is an :class:`~.alarm.Alarm` with
persistence (raise after ``on`` s, clear after ``restore_after`` s) and flap
damping (each raise within 60 s doubles the clearing window, up to 60 s), so
one glitch raises nothing and a flapping sensor does not flap the vehicle.

- *Full evidence* (a raised alarm) invalidates the representations it is
  about (``reps.invalidate(kind=, source=)``, by kind alone when nothing yet
  produces from the faulty sensor) with a warning event; they are restored
  when every alarm on them has cleared. An alarm on the pressure sensor, the
  DVL or the IMU clears only once every cross check that involves the sensor
  has run consistently for the restoration window (probation).
- *Partial evidence* never invalidates. It lowers a per-stream **trust**
  factor in [0, 1]: 1 - the rejected fraction of the last 100 samples (PX4's
  error density), lowered further by a CUSUM's fraction of its threshold, by
  each check's bound (:meth:`~.checks.base.Check.trust`) and by the
  producer's own error events. The database has no "lower confidence"
  operation, so trust travels in ``diagnostic.trust`` events (info, when it
  moves by ``trust_step``); a consumer multiplies a representation's
  confidence by it. A single rejected spike is an info ``sensor.spike``
  event: it is rejected, nothing fails safe.

**Opportunities** (``agents/diagnostic/opportunities.py``) are info events,
one per transition, for what a behaviour can use again or newly: the DVL's
bottom lock, the camera usable again, hull edges in view.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Callable, Iterable

from eaauvs import Agent
from eaauvs import ActiveBehaviours, Control, Event, Prediction, ProcessReport, Representation

from .alarm import Alarm, Target
from .checks.adhesion import AdhesionCheck
from .checks.base import Check, Evidence, Finding, Note
from .checks.battery import BatteryCheck
from .checks.bottom_lock import BottomLockCheck
from .checks.camera_motion import ImageMotionCheck
from .checks.coupling import ANGLE_FIELDS, CouplingCheck
from .checks.cross import CrossCheck
from .checks.leak import LeakCheck
from .checks.lighting import LightingCheck
from .checks.obstacle import ObstacleCheck
from .checks.resources import ResourcesCheck
from .checks.stream import StreamMonitor
from .checks.yaw_rate import YawRateCheck
from .isolation import PhysicsChecks
from .opportunities import Opportunities
from .own_motion import OwnMotion
from .params import REP_POLICIES, SENSOR_POLICIES, DiagnosticParams, StreamPolicy, merge_policy
from .sensors import declarations
from .values import json_safe

__all__ = ["Diagnostic", "DiagnosticParams", "REP_POLICIES", "SENSOR_POLICIES", "ANGLE_FIELDS"]

# the perception processes' own error signals (seed 001: "error signals issued by collection process")
ERROR_EVENTS = ("sensor.implausible", "sensor.out_of_range", "sensor.undecodable", "perception.rejected")
ERRORS_KEPT = 50  # error events kept per source
ERROR_WINDOW_S = 10.0  # s: the error events of a source within it lower its trust, a tenth each
REP_PREFERRED_FOR = 1.0  # s: a raw sensor stands in for a representation silent this long
NOTE_EVERY_S = 1.0  # s: at most one spike note a second per stream
PA_PER_M = 10070.0  # Pa per metre of sea water near the surface (rho g, EOS-80 at 35 PSU and 10 degC)
P_ATM = 101325.0  # Pa at the surface, the pressure sensor's default
SURFACE_SIGMA_M = 0.1  # m: the depth's spike-gate sigma near the surface (a broach; a 2 m spike still fails it)
PHYSICS_SENSORS = ("pressure", "dvl", "imu")  # the sensors the cross checks involve: on probation after a fault


class Diagnostic(Agent[DiagnosticParams]):
    """Watches representations, sensors and processes; invalidates, restores, inhibits and reports."""

    Params = DiagnosticParams
    loop = "slow"
    overrun = "skip"

    async def setup(self) -> None:
        ctx = self.ctx
        p: DiagnosticParams = self.params
        self.dt = ctx.period or 0.5
        # the sensors as each declares itself (agents/diagnostic/sensors.py), those of plug-ins imported since the
        # agent's module included: what to subscribe to, how to check it, what it feeds, what its faults invalidate
        declared = declarations()
        self.roles = {n: d.role for n, d in declared.items() if d.role is not None}
        self.produces: dict[str, list[str]] = dict(p.produces)
        watch = list(p.watch_sensors)
        if "produces" not in p.model_fields_set:
            self.produces.update({n: list(d.produces) for n, d in declared.items()
                                  if d.produces and n not in p.produces})
        if "watch_sensors" not in p.model_fields_set:
            watch += [n for n in declared if n not in watch]
        self.inbox: deque[tuple[float, Any, str]] = deque(maxlen=p.inbox)  # (arrival, message, key)
        self.dropped = self.dropped_reported = 0
        self.alarms: list[Alarm] = []
        self.reasons: dict[Target, set[str]] = {}
        self.invalid: set[Target] = set()
        self.reps: dict[tuple[str, str], StreamMonitor] = {}
        self.raw: dict[str, StreamMonitor] = {}
        self.seen_rep: dict[str, float] = {}
        self.echoless: set[tuple[str, str]] = set()  # representations whose sensor sends samples without echo
        self.sensor_of: dict[tuple[str, str], str | None] = {}
        self.trust_published: dict[tuple[str, str], float] = {}
        self.errors: dict[str, deque[float]] = {}
        self.spike_reported: dict[str, float] = {}
        self.own = OwnMotion()
        self.physics = PhysicsChecks(p.physics)
        # the checks, made in the order their alarms have always been made (the order of their events in a step)
        alarm, targets, fresh = self._alarm, self._sensor_targets, self._prefer_rep
        lock = BottomLockCheck(p, alarm, targets, fresh)
        lighting = LightingCheck(p, alarm, targets, self.own, fresh)
        motion = ImageMotionCheck(p, alarm, targets, self.own)
        obstacle = ObstacleCheck(p, alarm)
        leak = LeakCheck(p, alarm)
        adhesion = AdhesionCheck(p, alarm)
        battery = BatteryCheck(p, alarm)
        self.resources = ResourcesCheck(p, alarm, ctx.name)
        for name in watch:
            model = declared[name].sample
            self.raw[name] = StreamMonitor(f"sensor {name}", merge_policy(StreamPolicy(**declared[name].policy),
                                                                          p.sensors.get(name)),
                                           self._alarm, self._sensor_targets(name))
            for a in self.raw[name].alarms.values():
                self._tag(a, name)
            role = self.roles.get(name)
            if role == "pressure":  # a real slide of the vehicle is no spike: its acceleration explains it
                self.raw[name].motion = lambda t: _scaled(self.physics.inputs.vertical_acceleration(t), PA_PER_M)
            elif role == "dvl":  # nor is a real change of speed (a broach, a collision)
                self.raw[name].motion, self.raw[name].motion_order = self.physics.inputs.surge_acceleration, 1
            if role in ("pressure", "dvl"):
                self.raw[name].witness_lost = self._imu_held
            ctx.subscribe(f"sensor/{name}", model, callback=self._enqueue)
        cross = CrossCheck(self.physics, alarm, targets, self.alarms, fresh)
        yaw = YawRateCheck(p, alarm, self.own, self.dt, self._imu_held)
        coupling = CouplingCheck(p, alarm, ctx.reps)
        self.opportunities = Opportunities(p, lock.alarm, lighting, lighting.alarms + (motion.alarm,))
        # ... and in the order they are ticked
        self.checks: list[Check] = [cross, yaw, lighting, coupling, self.resources, lock, motion, obstacle, leak,
                                    adhesion, battery, self.opportunities]
        self.by_kind: dict[str, list[Check]] = {}
        self.by_role: dict[str, list[Check]] = {}
        for check in self.checks:
            for kind in check.kinds:
                self.by_kind.setdefault(kind, []).append(check)
            for role in check.roles:
                self.by_role.setdefault(role, []).append(check)
        self.by_message = [c for c in self.checks if c.messages]
        self.message_types = tuple(t for c in self.by_message for t in c.messages)
        ctx.subscribe("rep/**", Representation, callback=self._enqueue)
        ctx.subscribe("behaviour/prediction/**", Prediction, callback=self._enqueue)
        ctx.subscribe("process/**", ProcessReport, callback=self._enqueue)
        ctx.subscribe("behaviour/active", ActiveBehaviours, callback=self._enqueue)
        ctx.subscribe("event/sensor", Event, callback=self._enqueue)
        ctx.subscribe("event/perception", Event, callback=self._enqueue)

    # -- plumbing -----------------------------------------------------------

    def _enqueue(self, key: str, msg: Any) -> None:
        inbox = self.inbox
        if len(inbox) == inbox.maxlen:
            self.dropped += 1
        inbox.append((self.ctx.now(), msg, key))

    def _alarm(self, event: str, subject: str, on: float, off: float, **kw: Any) -> Alarm:
        """A new alarm, registered; one that names its sensor (``sensor=``) is tagged with it."""
        p: DiagnosticParams = self.params
        alarm = Alarm(event, subject, on, off, flap_window=p.flap_window, max_off=max(off, p.max_restore_after)
                      if math.isfinite(off) else off, **kw)
        self.alarms.append(alarm)
        if alarm.sensor is not None:
            self._tag(alarm, alarm.sensor, alarm.owner)
        return alarm

    def _tag(self, alarm: Alarm, sensor: str | None, owner: str = "") -> None:
        """Name the sensor an alarm holds faulty; one that the cross checks involve is on probation after it."""
        alarm.sensor, alarm.owner = sensor, owner
        if sensor in PHYSICS_SENSORS:
            physics = self.physics
            alarm.hold = lambda t, window, s=sensor: not physics.confirmed(s, t, window)

    def _imu_held(self) -> bool:
        """Whether an alarm holds the IMU faulty: its acceleration then explains no motion of another sensor."""
        return any(a.active for a in self.alarms if a.sensor == "imu")

    def _sensor_of(self, kind: str, source: str) -> str | None:
        """The sensor whose faults show in the representations (kind, source), from ``produces``."""
        key = (kind, source)
        if key not in self.sensor_of:
            self.sensor_of[key] = next((sensor for sensor, entries in self.produces.items()
                                        for entry in entries if entry.partition("/")[0] == kind
                                        and entry.partition("/")[2] in ("", source)), None)
        return self.sensor_of[key]

    def _sensor_targets(self, sensor: str) -> Callable[[], tuple[Target, ...]]:
        def resolve() -> tuple[Target, ...]:
            # each entry a kind (its every source) or kind/source (that one)
            entries = [e.split("/", 1) if "/" in e else (e, None)
                       for e in self.produces.get(sensor, [])]
            found = tuple((k, s) for k, only in entries for s in self.ctx.reps.sources(k) if only in (None, s))
            return found or tuple((k, only) for k, only in entries)
        return resolve

    def _singular(self) -> bool:
        """Near theta = +-90 deg (a crawler on a wall) the heading is not unique: it is not spike-gated."""
        theta = self.own.pitch()
        return theta is not None and abs(theta) > math.radians(self.params.max_pitch_deg)

    def _no_echo(self, ident: tuple[str, str], now: float) -> bool:
        """True while the sensor behind a representation keeps sending samples that carry no value (an
        altimeter with no bottom within its range): the representation's silence is no timeout of its own."""
        sensor = self._sensor_of(*ident)
        raw = self.raw.get(sensor) if sensor is not None else None
        silent = raw is not None and raw.read is not None and raw.valueless_since is not None and \
            raw.last_arrival is not None and now - raw.last_arrival <= raw.timeout.timeout
        if silent and ident not in self.echoless:
            self.echoless.add(ident)
            self.ctx.event("sensor.no_echo", f"{ident[0]}/{ident[1]}: sensor {sensor} reports no echo (nothing "
                           "within its range); its silence is not a fault", "info", stream=f"{ident[0]}/{ident[1]}",
                           sensor=sensor)
        elif not silent and ident in self.echoless:
            self.echoless.discard(ident)
        return silent

    def _prefer_rep(self, kind: str, now: float) -> bool:
        return now - self.seen_rep.get(kind, -math.inf) < REP_PREFERRED_FOR

    def _apply(self, findings: Iterable[Finding]) -> None:
        """A check's findings, each as it comes: evidence to its alarm, a note as an event, a control message
        published to its process."""
        for finding in findings:
            if isinstance(finding, Evidence):
                finding.apply()
            elif isinstance(finding, Note):
                self._note(finding)
            elif isinstance(finding, Control):
                self.ctx.publish(f"control/{finding.agent}", finding)

    def _note(self, note: Note) -> None:
        if note.per is not None:
            now = self.ctx.now()
            if now - self.spike_reported.get(note.per, -math.inf) < NOTE_EVERY_S:
                return
            self.spike_reported[note.per] = now
        self.ctx.event(note.kind, note.text, "info", **note.data)

    # -- the slow step ------------------------------------------------------

    def step(self) -> None:
        ctx = self.ctx
        now = ctx.now()
        items = list(self.inbox)
        self.inbox.clear()
        for arrival, msg, key in items:
            if isinstance(msg, Representation):
                self._on_rep(arrival, msg)
            elif isinstance(msg, self.message_types):
                for check in self.by_message:
                    if isinstance(msg, check.messages):
                        self._apply(check.on_message(arrival, msg))
            elif isinstance(msg, Event):
                if msg.kind in ERROR_EVENTS and msg.source != ctx.name:
                    self.errors.setdefault(msg.source, deque(maxlen=ERRORS_KEPT)).append(msg.t)
            else:
                self._on_sample(arrival, msg, key)
        if self.dropped > self.dropped_reported:
            ctx.event("diagnostic.overflow", f"{self.dropped - self.dropped_reported} samples were dropped from "
                      f"the diagnostic's inbox since the last step (it holds {self.inbox.maxlen})", "warning",
                      dropped=self.dropped)
            self.dropped_reported = self.dropped
        for source, mon in self.reps.items():
            mon.tick(now, self.resources.suspended(source[1]) or self._no_echo(source, now))
        for mon in self.raw.values():
            mon.tick(now, False)
        for check in self.checks:
            self._apply(check.tick(now))
        self._reconcile(now)
        self._apply(self.opportunities.announce(now))
        self._trust(now)

    # -- samples ------------------------------------------------------------

    def _on_rep(self, arrival: float, rep: Representation) -> None:
        ident = (rep.kind, rep.source)
        mon = self.reps.get(ident)
        if mon is None:
            if len(self.reps) >= self.params.max_streams:
                return
            p: DiagnosticParams = self.params
            mon = self.reps[ident] = StreamMonitor(f"{rep.kind}/{rep.source}",
                                                   merge_policy(REP_POLICIES.get(rep.kind), p.streams.get(rep.kind)),
                                                   self._alarm, lambda ident=ident: (ident,))
            sensor = self._sensor_of(rep.kind, rep.source)
            for alarm in mon.alarms.values():
                self._tag(alarm, sensor)
            if rep.kind == "depth":
                mon.motion = self.physics.inputs.vertical_acceleration
            elif rep.kind == "velocity":
                mon.motion, mon.motion_order = self.physics.inputs.surge_acceleration, 1
            if rep.kind in ("depth", "velocity"):
                mon.witness_lost = self._imu_held
        read = mon.read
        t = rep.context.stamp
        gated = not (rep.kind == "heading" and self._singular())
        floor = None
        if rep.kind == "depth":  # within the surface's reach a broach moves a pressure depth for real
            last = mon.last_accepted()
            if last is not None and last < self.params.physics.drift_min_depth:
                floor = SURFACE_SIGMA_M
        mon.feed(t, arrival, read(rep.value) if read is not None and rep.valid else None, gated, floor)
        self._spike_note(mon)
        self.seen_rep[rep.kind] = arrival
        if rep.kind in OwnMotion.kinds:
            self.own.on_rep(t, rep)
        for check in self.by_kind.get(rep.kind, ()):
            self._apply(check.on_rep(t, arrival, rep))

    def _on_sample(self, arrival: float, msg: Any, key: str) -> None:
        # by the sensor's key and its declared role, not its message type: the altimeter and the forward sonar
        # send one model, and a new sensor needs no edit here (agents/diagnostic/sensors.py)
        name = key.rsplit("/", 1)[-1]
        mon = self.raw.get(name)
        if mon is None:
            return
        role = self.roles.get(name)
        read = mon.read
        value = read(msg) if read is not None else None
        floor = None
        if role == "pressure":  # likewise for the raw pressure near the surface
            last = mon.last_accepted()
            if last is not None and last < P_ATM + PA_PER_M * self.params.physics.drift_min_depth:
                floor = SURFACE_SIGMA_M * PA_PER_M
        mon.feed(msg.t, arrival, value, True, floor)
        self._spike_note(mon)
        if role is None:
            return
        if role == "imu" and not self._prefer_rep("attitude", arrival):
            self.own.on_imu(msg.t, msg)
        for check in self.by_role.get(role, ()):
            self._apply(check.on_sample(role, name, arrival, msg))

    def _spike_note(self, mon: StreamMonitor) -> None:
        """A single rejected sample: an info event (at most one a second per stream); rejected, nothing fails safe."""
        spike = mon.spike.pending
        if spike is None:
            return
        mon.spike.pending = None
        if mon.alarms["spike"].active:
            return
        t, value, ratio = spike
        shown = f"{ratio:.1f}" if ratio < 1e4 else f"{ratio:.2e}"  # a 1e300 spike is not 300 digits of text
        self._note(Note("sensor.spike", f"{mon.name}: rejected a sample at t={t:.2f} s ({shown} x the gate)",
                        {"stream": mon.name, "sample_t": t, "value": value, "test_ratio": ratio, "rejected": True},
                        per=mon.name))

    # -- verdicts -----------------------------------------------------------

    def _reconcile(self, now: float) -> None:
        ctx = self.ctx
        touched: set[Target] = set()
        for alarm in self.alarms:
            if alarm.active == alarm.reported:
                continue
            reason = f"{alarm.event}: {alarm.subject}"
            data = {k: json_safe(v) for k, v in alarm.detail.items()}
            if alarm.active:
                alarm.reported = True
                alarm.bound = alarm.targets()
                first = alarm.raised_at if alarm.raised_at is not None else now
                text = alarm.explain(alarm) if alarm.explain is not None else \
                    f"{alarm.subject}: {alarm.event.split('.', 1)[1].replace('_', ' ')}"
                ctx.event(alarm.event, text, alarm.severity, subject=alarm.subject, first_seen=first, latency=now - first,
                          targets=[f"{k}/{s or '*'}" for k, s in alarm.bound], **data)  # type: ignore[arg-type]
                for target in alarm.bound:
                    self.reasons.setdefault(target, set()).add(reason)
                    touched.add(target)
            else:
                alarm.reported = False
                if alarm.clear_event:
                    ctx.event(alarm.clear_event, f"{alarm.subject}: {alarm.event} cleared after "
                              f"{alarm.persistence.off:g} s without it", alarm.clear_severity, subject=alarm.subject,
                              fault=alarm.event, window=alarm.persistence.off, **data)  # type: ignore[arg-type]
                for target in alarm.bound:
                    self.reasons.get(target, set()).discard(reason)
                    touched.add(target)
                alarm.bound = ()
        for target in sorted(touched, key=lambda x: (x[0], x[1] or "")):
            kind, source = target
            reasons = self.reasons.get(target)
            if reasons and target not in self.invalid:
                self.invalid.add(target)
                ctx.reps.invalidate(kind=kind, source=source, reason="; ".join(sorted(reasons)), by=ctx.name)
            elif not reasons and target in self.invalid:
                self.invalid.discard(target)
                ctx.reps.restore(kind=kind, source=source, reason="every fault cleared", by=ctx.name)
                if source is not None:
                    self.trust_published[(kind, source)] = 1.0

    def _trust(self, now: float) -> None:
        p: DiagnosticParams = self.params
        for (kind, source), mon in self.reps.items():
            ident = (kind, source)
            if ident in self.invalid or (kind, None) in self.invalid:
                continue
            trust = mon.trust()
            sensor = self._sensor_of(kind, source)
            for check in self.checks:
                trust = min(trust, check.trust(kind, source, sensor))
            errors = self.errors.get(source)
            if errors:
                recent = sum(1 for t in errors if now - t <= ERROR_WINDOW_S)
                trust = min(trust, 1.0 - min(1.0, recent / 10.0))
            last = self.trust_published.get(ident, 1.0)
            if abs(trust - last) >= p.trust_step or (trust == 1.0 and last < 1.0):
                self.trust_published[ident] = trust
                self.ctx.event("diagnostic.trust", f"{kind}/{source}: trust {trust:.2f}", "info",
                               stream=f"{kind}/{source}", trust=round(trust, 3))


def _scaled(v: float | None, scale: float) -> float | None:
    return None if v is None else v * scale
