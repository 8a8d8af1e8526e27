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
check policy, products and role: ``agents/diagnostic_sensors.py``; samples
are dispatched on those declarations by sensor name, never by message type)
land in one bounded inbox
(drop-oldest, counted); the slow step drains it, so all the work is done in
the slow loop and nothing is added to the publishers' fast path. Also read:
``behaviour/prediction/**``, ``process/**``, ``behaviour/active`` and the
perception processes' own error events (``sensor.implausible``,
``sensor.out_of_range``).

**Checks** (``agents/diagnostic_checks.py``), following
``shared/reference/diagnostics.md``:

- per stream: timeout on ``timeout_periods`` x the learned (median) or
  configured period; stuck value (PX4: unchanged for N samples); spike gate
  on a line fitted to the last accepted samples (EKF2-style innovation gate,
  rejected samples never enter the prediction); arrival latency; a CUSUM on
  the normalised innovation of the stream alone;
- across sensors, knowing their physics (``agents/diagnostic_physics.py``):
  the IMU's attitude against its own gyro; the DVL's velocity change against
  the IMU's specific force, gravity and Coriolis terms; the pressure depth's
  change against the DVL heave in NED integrated over the same intervals,
  with the attitude at each DVL sample's time. Like with like, aligned on
  acquisition times, only inputs not found faulty, each residual judged
  against the noise the sensors' models predict, so a manoeuvre is not a
  fault; the blame goes where the three residuals point (a pitch error shows
  in the depth and surge residuals in the ratio u/g, a depth drift in the
  depth residual alone, growing at a constant rate), and when they cannot
  tell, every candidate's trust is lowered instead. A slow drift is caught by
  the CUSUM on the residual (a single-stream predictor follows a ramp). Also:
  odometry yaw rate against the gyro; camera lighting, contrast and temporal
  coherence (from ``hull_edges``, or from the raw frame while there is none);
  DVL bottom lock; the spike gates of the depth and the raw pressure let
  through the change that the IMU's vertical acceleration explains (a crawler
  sliding down its hull is no spike); an altimeter that sends pings without
  an echo is out of its range (an info ``sensor.no_echo``), not timed out;
- internal coupling: each ``Prediction`` against what is perceived at t_for;
- resources: the declared loads of the processes against ``load_budget``;
  processes whose kinds no active behaviour needs are inhibited
  (``control/<agent>``) and activated again when needed;
- dangers: ``danger.leak`` from ``sensor/leak`` (latched, as ArduSub latches
  its failsafes; corroborated by the housing pressure), ``danger.low_battery``
  from ``sensor/battery``; ``danger.adhesion`` (latched, critical) when the
  wheel axis' height over the hull, from a hull-range sonar representation
  (kind ``range``) and the chassis angle (``hull_attitude``), grows beyond
  the height learned while attached by a margin (lifting the nose on
  purpose lengthens the range but is no loss of adhesion); ``danger.obstacle`` from ``obstacle``
  representations (obstacle-from-sonar on the forward sonar): a warning when
  an echo is within ``obstacle_warning_range_m`` or ``obstacle_warning_ttc_s``
  of collision, critical within the critical thresholds, each after
  ``obstacle_persist`` s (one echo from a fish raises nothing; a lost ping
  keeps the last echo's verdict for ``obstacle_hold_s``), cleared
  (``danger.obstacle_cleared``) once beyond (1 + ``obstacle_hysteresis``)
  times the thresholds, or without an echo, for ``obstacle_clear_s``. Its
  data: range_m, time_to_collision_s, closing_speed_m_s, bearing_rad (body),
  bearing_ned_rad.
- camera image motion against the vehicle's own motion
  (:class:`~agents.diagnostic_checks.CameraMotionCheck`): the dominant line's
  rotation from frame to frame against the rotation the gyro predicts (with
  the plane's foreshortening, ``camera_surface_normal_body``, and the line's
  pivot about its vanishing point as the vehicle translates), and lines
  frozen while the vehicle moves: ``camera.motion_inconsistent``, which
  invalidates ``hull_edges``; partial evidence lowers its trust.

**Verdicts.** Every fault condition is an :class:`Alarm` with persistence
(raise after ``on`` s, clear after ``restore_after`` s) and flap damping
(each raise within 60 s doubles the clearing window, up to 60 s), so one
glitch raises nothing and a flapping sensor does not flap the vehicle.

- *Full evidence* (a raised alarm) invalidates the representations it is
  about (``reps.invalidate(kind=, source=)``, by kind alone when nothing yet
  produces from the faulty sensor) with a warning event; they are restored
  when every alarm on them has cleared. An alarm on the pressure sensor, the
  DVL or the IMU clears only once every cross check that involves the sensor
  has run consistently for the restoration window (probation): a sensor that
  recovers is trusted again when its residuals say so, not when its own
  detector stops firing.
- *Partial evidence* never invalidates. It lowers a per-stream **trust**
  factor in [0, 1]: 1 - the rejected fraction of the last 100 samples (PX4's
  error density), lowered further by a CUSUM's fraction of its threshold and
  by the producer's own error events. The database has no "lower
  confidence" operation, so trust travels in ``diagnostic.trust`` events
  (info, when it moves by ``trust_step``); a consumer multiplies a
  representation's confidence by it. A single rejected spike is an info
  ``sensor.spike`` event: it is rejected, nothing fails safe.

**Opportunities** are info events, one per transition, for what a behaviour
can use again or newly, each with a sentence and data:

- ``opportunity.bottom_lock``: the DVL's bottom lock is back and trusted (the
  ``dvl.no_bottom_lock`` alarm has cleared): navigation can dead-reckon on the
  velocity over ground again (data: unusable_for_s);
- ``opportunity.camera_usable``: every camera alarm (dark, low contrast,
  incoherent, motion) has cleared: camera behaviours such as seam following
  can resume (data: unusable_for_s, brightness, contrast);
- ``opportunity.hull_edges_in_view``: lit frames have shown hull lines for
  ``in_view_persist`` s after none for ``out_of_view_s`` s (or since the
  start); dark frames do not count either way (data: count, dominant_angle,
  lateral_offset_px, confidence, source).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Callable

from eaauvs import Agent
from eaauvs import (ActiveBehaviours, CameraFrame, Control, Event, Persistence, Prediction, ProcessReport,
                    Representation)

from .diagnostic_checks import (REP_POLICIES, SENSOR_POLICIES, Alarm, CameraCheck,
                                CameraMotionCheck, Coupling, ObstacleCheck, Resources, StreamMonitor, StreamPolicy,
                                Target, YawRateCheck, extract, field_value, getter,
                                interpolate_between, rotation_from_quaternion)
from .diagnostic_params import DiagnosticParams, merge_policy
from .diagnostic_sensors import declarations
from .diagnostic_isolation import PhysicsChecks, Verdict
from .diagnostic_texts import explain_cross, explain_motion, explain_obstacle

__all__ = ["Diagnostic", "DiagnosticParams", "REP_POLICIES", "SENSOR_POLICIES", "ANGLE_FIELDS"]

# Fields that are angles (rad) whatever the kind: a prediction of one is compared modulo 2 pi.
ANGLE_FIELDS = frozenset({"heading", "psi", "phi", "theta", "theta_surface", "yaw"})

# the perception processes' own error signals (seed 001: "error signals issued by collection process")
ERROR_EVENTS = ("sensor.implausible", "sensor.out_of_range", "sensor.undecodable", "perception.rejected")
REP_PREFERRED_FOR = 1.0  # s: a raw sensor stands in for a representation silent this long
FRAME_STEP = 4  # pixels: the frame fallback reads every 4th row and column
MAX_PENDING_PREDICTIONS = 1024
RATE_MAX_AGE = 0.5  # s: an older angular rate or speed does not describe the vehicle at a frame
PA_PER_M = 10070.0  # Pa per metre of sea water near the surface (rho g, EOS-80 at 35 PSU and 10 degC)
P_ATM = 101325.0  # Pa at the surface, the pressure sensor's default
SURFACE_SIGMA_M = 0.1  # m: the depth's spike-gate sigma near the surface (a broach; a 2 m spike still fails it)
Vec3 = tuple[float, float, float]


class Diagnostic(Agent[DiagnosticParams]):
    """Watches representations, sensors and processes; invalidates, restores, inhibits and reports."""

    Params = DiagnosticParams
    loop = "slow"
    overrun = "skip"

    async def setup(self) -> None:
        ctx = self.ctx
        p: DiagnosticParams = self.params
        self.dt = ctx.period or 0.5
        # the sensors as each declares itself (agents/diagnostic_sensors.py), those of plug-ins imported since the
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
        # cross-check series, fed in time order
        self.attitude: tuple[float, float, float] | None = None  # t, phi, theta
        self.gyro_r: deque[tuple[float, float]] = deque(maxlen=1000)
        self.yaw: dict[str, deque[tuple[float, float]]] = {}
        self.physics = PhysicsChecks(p.physics)
        self.cross: dict[tuple[str, str], Alarm] = {}  # (check, sensor blamed) -> its alarm
        self.yaw_checks: dict[str, tuple[YawRateCheck, Alarm]] = {}
        self.lock = self._alarm("dvl.no_bottom_lock", "dvl", p.lock_persist, 5.0, targets=self._sensor_targets("dvl"))
        self._tag(self.lock, "dvl")
        self.camera = CameraCheck(p.dark_level, p.min_coherence)
        self.frames: deque[CameraFrame] = deque(maxlen=10)
        self.dark = self._alarm("camera.dark", "camera", p.dark_persist, 5.0, targets=self._sensor_targets("camera"))
        self.low_contrast = self._alarm("camera.low_contrast", "camera", p.contrast_persist, 5.0)
        self.incoherent = self._alarm("sensor.inconsistent", "camera coherence", p.coherence_persist, 5.0,
                                      targets=self._sensor_targets("camera"))
        self.motion = CameraMotionCheck(p.motion_allowance, p.motion_relative, p.motion_threshold,
                                        p.motion_match_gate, p.motion_match_offset_px, p.motion_max_gap,
                                        p.moving_rate, p.moving_speed, p.frozen_angle_rad, p.frozen_offset_px)
        self.motion_alarm = self._alarm("camera.motion_inconsistent", "camera image motion", p.motion_persist, 5.0,
                                        targets=self._sensor_targets("camera"), explain=explain_motion)
        self.omega: tuple[float, Vec3] | None = None  # t, (p, q, r) rad/s
        self.speed: tuple[float, float] | None = None  # t, speed over ground m/s
        self.mount: tuple[Vec3, ...] | None = None  # R_bc from the camera frames
        self.focal_px: float | None = None
        self.obstacle_warning = ObstacleCheck(p.obstacle_warning_range_m, p.obstacle_warning_ttc_s,
                                              p.obstacle_hysteresis, p.obstacle_hold_s)
        self.obstacle_critical = ObstacleCheck(p.obstacle_critical_range_m, p.obstacle_critical_ttc_s,
                                               p.obstacle_hysteresis, p.obstacle_hold_s)
        self.obstacle = self._alarm("danger.obstacle", "obstacle ahead", p.obstacle_persist, p.obstacle_clear_s,
                                    clear_event="danger.obstacle_cleared", explain=explain_obstacle)
        self.obstacle_close = self._alarm("danger.obstacle", "obstacle ahead (critical)", p.obstacle_persist,
                                          p.obstacle_clear_s, severity="critical",
                                          clear_event="danger.obstacle_cleared", explain=explain_obstacle)
        # opportunities: the previous state of what they announce
        self.camera_alarms = (self.dark, self.low_contrast, self.incoherent, self.motion_alarm)
        self.unusable: dict[str, float] = {}  # what -> since when it was unusable
        self.in_view = Persistence(on=p.in_view_persist, off=p.out_of_view_s)
        self.edges_seen: dict[str, Any] = {}
        self.leak = self._alarm("danger.leak", "leak detector", p.leak_persist, math.inf, severity="critical",
                                clear_event="")
        self.adhesion = self._alarm("danger.adhesion", "hull adhesion", p.adhesion_persist, math.inf,
                                    severity="critical", clear_event="")
        self.hull_range: list[float] = []  # the attached axle height, learned from the first samples
        self.hull_theta: tuple[float, float] | None = None  # (t, theta_surface) from hull_attitude
        self.hull_range_t0: float | None = None
        self.low_battery = self._alarm("danger.low_battery", "battery", p.battery_persist, 30.0)
        self.critical_battery = self._alarm("danger.low_battery", "battery (critical)", p.battery_persist, 30.0,
                                            severity="error")
        self.housing_baseline: list[float] = []
        self.housing_pressure: float | None = None
        self.predictions: list[Prediction] = []
        self.couplings: dict[str, Coupling] = {}
        self.resources = Resources()
        self.overload = self._alarm("resources.overload", "perception load", p.overload_persist, 5.0,
                                    clear_event="resources.nominal")
        for name in watch:
            model = declared[name].sample
            self.raw[name] = StreamMonitor(f"sensor {name}", merge_policy(StreamPolicy(**declared[name].policy),
                                                                          p.sensors.get(name)),
                                           self._alarm, self._sensor_targets(name))
            for alarm in self.raw[name].alarms.values():
                self._tag(alarm, name)
            role = self.roles.get(name)
            if role == "pressure":  # a real slide of the vehicle is no spike: its acceleration explains it
                self.raw[name].motion = lambda t: _scaled(self.physics.inputs.vertical_acceleration(t), PA_PER_M)
            elif role == "dvl":  # nor is a real change of speed (a broach, a collision)
                self.raw[name].motion, self.raw[name].motion_order = self.physics.inputs.surge_acceleration, 1
            if role in ("pressure", "dvl"):
                self.raw[name].witness_lost = self._imu_held
            ctx.subscribe(f"sensor/{name}", model, callback=self._enqueue)
        self._cross_alarm("imu", "imu", "sensor.inconsistent", "sensor imu (attitude vs gyro)")
        self._cross_alarm("strapdown", "dvl", "sensor.inconsistent", "sensor dvl (velocity vs IMU acceleration)")
        self._cross_alarm("strapdown", "imu", "sensor.inconsistent", "sensor imu (acceleration and attitude vs DVL)")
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
        p: DiagnosticParams = self.params
        alarm = Alarm(event, subject, on, off, flap_window=p.flap_window, max_off=max(off, p.max_restore_after)
                      if math.isfinite(off) else off, **kw)
        self.alarms.append(alarm)
        return alarm

    def _tag(self, alarm: Alarm, sensor: str | None, owner: str = "") -> None:
        """Name the sensor an alarm holds faulty; one that the cross checks involve is on probation after it."""
        alarm.sensor, alarm.owner = sensor, owner
        if sensor in ("pressure", "dvl", "imu"):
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

    def _cross_alarm(self, check: str, sensor: str, event: str, subject: str,
                     targets: Callable[[], tuple[Target, ...]] | None = None) -> Alarm:
        alarm = self._alarm(event, subject, 0.0, 5.0, targets=targets or self._sensor_targets(sensor),
                            explain=explain_cross)  # the check's own persistence: PhysicsChecks.raisable
        self._tag(alarm, sensor, check)
        self.cross[(check, sensor)] = alarm
        return alarm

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
        limit = math.radians(self.params.max_pitch_deg)
        return self.attitude is not None and abs(self.attitude[2]) > limit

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

    # -- the slow step ------------------------------------------------------

    def step(self) -> None:
        ctx = self.ctx
        now = ctx.now()
        items = list(self.inbox)
        self.inbox.clear()
        for arrival, msg, key in items:
            if isinstance(msg, Representation):
                self._on_rep(arrival, msg)
            elif isinstance(msg, Prediction):
                if len(self.predictions) < MAX_PENDING_PREDICTIONS:
                    self.predictions.append(msg)
            elif isinstance(msg, ProcessReport):
                self.resources.reports[msg.agent] = msg
            elif isinstance(msg, ActiveBehaviours):
                self.resources.behaviours = msg
            elif isinstance(msg, Event):
                if msg.kind in ERROR_EVENTS and msg.source != ctx.name:
                    self.errors.setdefault(msg.source, deque(maxlen=50)).append(msg.t)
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
        self._cross_checks(now)
        self._camera_frames(now)
        self._coupling(now)
        self._resources(now)
        self._reconcile(now)
        self._opportunities(now)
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
        kind, value = rep.kind, rep.value
        if kind == "attitude":  # 50-100 Hz: the fields read directly, as extract() reads them
            phi, theta, r = field_value(value, "phi"), field_value(value, "theta"), field_value(value, "r")
            if phi is not None and theta is not None:
                self.attitude = (t, phi, theta)
            if r is not None:
                self.gyro_r.append((t, r))
                p_, q_ = field_value(value, "p"), field_value(value, "q")
                if p_ is not None and q_ is not None:
                    self.omega = (t, (p_, q_, r))
        elif kind == "velocity":
            self.lock.update(t, not rep.valid and "lock" in rep.reason)  # velocity-from-dvl: "no bottom lock"
            u, v, w = (extract(value, k) for k in "uvw")
            if rep.valid and u is not None and v is not None and w is not None:
                self.physics.feed_dvl(t, (u, v, w))
                self.speed = (t, math.sqrt(u * u + v * v + w * w))
            elif not rep.valid:
                self.physics.feed_dvl(t, None)
        elif kind == "depth":
            z = field_value(value, "depth")
            if rep.valid and z is not None:
                self.physics.feed_depth(rep.source, t, z)
        elif kind == "odometry":
            speed = extract(value, "speed")
            if rep.valid and speed is not None:
                self.speed = (t, abs(speed))
            yaw_rate = extract(value, "yaw_rate")
            if yaw_rate is not None:
                self.yaw.setdefault(rep.source, deque(maxlen=500)).append((t, yaw_rate))
        elif kind == "range":  # a sonar looking at the hull (altitude-from-sonar, kind: range)
            self._adhesion(t, extract(value, "range") if rep.valid else None)
        elif kind == "hull_attitude":
            theta = extract(value, "theta_surface")
            if rep.valid and theta is not None:
                self.hull_theta = (t, theta)
        elif kind == "hull_edges":
            p: DiagnosticParams = self.params
            b = extract(value, "brightness")
            brightness = None if b is None else b / p.full_scale_dn
            self._camera(t, brightness, extract(value, "contrast"), p.min_edge_contrast, extract(value, "coherence"))
            self._camera_motion(t, rep, brightness)
        elif kind == "obstacle":
            self._obstacle(t, rep)

    def _adhesion(self, t: float, hull_range: float | None) -> None:
        """Loss of adhesion: the wheel axis' height over the hull, from the hull range and the chassis angle,
        grows beyond the attached height plus a margin (latched, critical).

        The sonar at body (x_s, 0, z_s) looking along body z sees the plate at
        rho = (h + x_s sin theta - z_s cos theta) / cos theta (hull-attitude's geometry), so
        h = rho cos theta - x_s sin theta + z_s cos theta: a chassis that lifts its nose on purpose
        (theta_surface from ``hull_attitude``, 0 without one) lengthens the range but not h.
        """
        if hull_range is None:
            return
        p: DiagnosticParams = self.params
        theta = 0.0
        if self.hull_theta is not None and t - self.hull_theta[0] <= 1.0:
            theta = self.hull_theta[1]
        x_s, _, z_s = p.hull_sonar_position_m
        c, s_ = math.cos(theta), math.sin(theta)
        height = hull_range * c - x_s * s_ + z_s * c
        if self.hull_range_t0 is None:
            self.hull_range_t0 = t
        if t - self.hull_range_t0 <= p.adhesion_learn_s:
            self.hull_range.append(height)
            return
        attached = sorted(self.hull_range)[len(self.hull_range) // 2] if self.hull_range else height
        self.adhesion.detail = {"hull_range_m": hull_range, "axle_height_m": height, "attached_height_m": attached,
                                "theta_surface_rad": theta}
        self.adhesion.update(t, height > attached + p.adhesion_margin_m)

    def _on_sample(self, arrival: float, msg: Any, key: str) -> None:
        # by the sensor's key and its declared role, not its message type: the altimeter and the forward sonar
        # send one model, and a new sensor needs no edit here (agents/diagnostic_sensors.py)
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
        t = msg.t
        if role == "imu":
            self.physics.feed_imu(t, msg.attitude, msg.angular_rate, msg.specific_force)
            if not self._prefer_rep("attitude", arrival):
                self.attitude = (t, msg.attitude[0], msg.attitude[1])
                self.gyro_r.append((t, msg.angular_rate[2]))
                self.omega = (t, msg.angular_rate)
        elif role == "dvl":
            if not self._prefer_rep("velocity", arrival):
                self.lock.update(t, not msg.bottom_lock)
                self.physics.feed_dvl(t, msg.velocity if msg.bottom_lock else None)
        elif role == "camera":
            self.mount = rotation_from_quaternion(msg.mount_quaternion)
            self.focal_px = msg.fx
            if not self._prefer_rep("hull_edges", arrival):
                self.frames.append(msg)
        elif role == "leak":
            corroborated = self._housing_rise() >= self.params.leak_corroboration_pa
            self.leak.detail = {"probe_voltage": msg.probe_voltage, "corroborated": corroborated,
                                "housing_rise_pa": self._housing_rise()}
            self.leak.update(t, msg.detected)
        elif role == "housing_pressure":
            if len(self.housing_baseline) < 5:
                self.housing_baseline.append(msg.pressure)
            self.housing_pressure = msg.pressure
        elif role == "battery":
            p: DiagnosticParams = self.params
            self.low_battery.detail = self.critical_battery.detail = {"soc": msg.soc, "voltage": msg.voltage}
            self.low_battery.update(t, msg.soc < p.low_battery_soc)
            self.critical_battery.update(t, msg.soc < p.critical_battery_soc)

    def _housing_rise(self) -> float:
        if not self.housing_baseline or self.housing_pressure is None:
            return 0.0
        return self.housing_pressure - sum(self.housing_baseline) / len(self.housing_baseline)

    def _spike_note(self, mon: StreamMonitor) -> None:
        """A single rejected sample: an info event (at most one a second per stream); rejected, nothing fails safe."""
        spike = mon.pending_spike
        if spike is None:
            return
        mon.pending_spike = None
        now = self.ctx.now()
        if now - self.spike_reported.get(mon.name, -math.inf) < 1.0 or mon.alarms["spike"].active:
            return
        self.spike_reported[mon.name] = now
        t, value, ratio = spike
        shown = f"{ratio:.1f}" if ratio < 1e4 else f"{ratio:.2e}"  # a 1e300 spike is not 300 digits of text
        self.ctx.event("sensor.spike", f"{mon.name}: rejected a sample at t={t:.2f} s ({shown} x the gate)",
                       "info", stream=mon.name, sample_t=t, value=value, test_ratio=ratio, rejected=True)

    # -- cross-checks -------------------------------------------------------

    def _cross_checks(self, now: float) -> None:
        self._physics(now)
        p: DiagnosticParams = self.params
        if not self.yaw:
            return  # no odometer reports a yaw rate: nothing to hold the gyro against
        t1 = now - p.yaw_window
        gyro = _since(self.gyro_r, t1)
        imu_suspect = any(a.active for a in self.alarms if a.sensor == "imu")
        for source, series in self.yaw.items():
            yentry = self.yaw_checks.get(source)
            if yentry is None:
                ident = ("odometry", source)
                yentry = self.yaw_checks[source] = (
                    YawRateCheck(p.yaw_window, p.yaw_allowance, p.yaw_threshold, self.dt),
                    self._alarm("sensor.inconsistent", f"odometry/{source} yaw rate vs gyro", 0.0, 5.0,
                                targets=lambda ident=ident: (ident,)))
            ycheck, yalarm = yentry
            ycheck.tick([(t, v) for t, v in series if t >= t1], gyro)
            yalarm.detail = {"residual_rad_s": ycheck.residual}
            # while the IMU itself is held faulty, the gyro is no witness against the odometer
            yalarm.update(now, ycheck.condition and not imu_suspect)

    def _physics(self, now: float) -> None:
        """Pressure, DVL and IMU against each other (agents/diagnostic_physics.py): each verdict that singles out
        a sensor drives that check's alarm on it; a recovered sensor stays on probation until confirmed."""
        physics = self.physics
        conditions: dict[str, set[str]] = {}
        suspect: dict[str, set[str]] = {}
        for alarm in self.alarms:
            if alarm.sensor is None:
                continue
            if alarm.condition and alarm.owner in ("", "imu"):  # a sensor's own detectors suspend the checks;
                conditions.setdefault(alarm.sensor, set()).add(alarm.owner)  # a cross check's opinion does not
            if alarm.active:
                suspect.setdefault(alarm.sensor, set()).add(alarm.owner)
        for source in physics.vertical:
            if (f"vertical/{source}", "pressure") not in self.cross:
                ident = ("depth", source)
                self._cross_alarm(f"vertical/{source}", "pressure", "sensor.drift", f"depth/{source} vs DVL heave",
                                  targets=lambda ident=ident: (ident,))
                self._cross_alarm(f"vertical/{source}", "dvl", "sensor.inconsistent",
                                  f"sensor dvl (heave vs depth/{source})")
                self._cross_alarm(f"vertical/{source}", "imu", "sensor.inconsistent",
                                  f"sensor imu (pitch vs depth/{source} and DVL heave)")
        physics.tick(now, conditions, suspect)
        spike, physics.strapdown.spike = physics.strapdown.spike, None
        if spike is not None and now - self.spike_reported.get("sensor dvl", -math.inf) >= 1.0:
            self.spike_reported["sensor dvl"] = now
            t, axis, size = spike
            self.ctx.event("sensor.spike", f"sensor dvl: a velocity sample at t={t:.2f} s off by {size:+.2f} m/s "
                           f"on body {'xyz'[axis]} against the IMU's acceleration; rejected", "info",
                           stream="sensor dvl", sample_t=t, offset_m_s=size, rejected=True)
        spike, physics.imu.spike = physics.imu.spike, None
        if spike is not None and now - self.spike_reported.get("sensor imu", -math.inf) >= 1.0:
            self.spike_reported["sensor imu"] = now
            t, axis, size = spike
            self.ctx.event("sensor.spike", f"sensor imu: an attitude sample at t={t:.2f} s turned {size:+.3f} rad "
                           f"about body {'xyz'[axis]} more than its gyro; rejected", "info", stream="sensor imu",
                           sample_t=t, offset_rad=size, rejected=True)
        checks = dict(physics.checks())
        for (name, sensor), alarm in self.cross.items():
            check = checks.get(name)
            verdict: Verdict | None = check.verdict if check is not None else None
            blamed = verdict is not None and verdict.blamed == sensor and check.raisable(now)  # type: ignore[union-attr]
            if blamed:
                alarm.detail = {"why": verdict.why, **verdict.detail}  # type: ignore[union-attr]
            alarm.update(now, blamed)
        for alarm in self.alarms:  # probation may end at this step's verdicts, not the next step's
            if alarm.active and not alarm.condition and alarm.hold is not None:
                alarm.update(now, False)

    def _camera(self, t: float, brightness: float | None, contrast: float | None, min_contrast: float,
                coherence: float | None) -> None:
        dark, low, incoherent = self.camera.feed(brightness, contrast, min_contrast, coherence)
        turning = self.gyro_r and abs(self.gyro_r[-1][1]) > self.params.coherence_max_turn_rate
        detail = {"brightness": brightness, "contrast": contrast, "coherence": coherence}
        self.dark.detail = self.low_contrast.detail = self.incoherent.detail = detail
        self.dark.update(t, dark)
        self.low_contrast.update(t, low)
        self.incoherent.update(t, incoherent and not turning)

    def _camera_frames(self, now: float) -> None:
        """The raw-frame fallback: mean and spread of a subsampled image, while no hull_edges arrives."""
        while self.frames:
            frame = self.frames.popleft()
            try:
                img = frame.decode()[::FRAME_STEP, ::FRAME_STEP]
            except ValueError:
                self._camera(frame.t, 0.0, 0.0, 1.0, None)  # an undecodable frame shows nothing
                continue
            scale = self.params.full_scale_dn
            self._camera(frame.t, float(img.mean()) / scale, float(img.std()) / scale,
                         self.params.min_contrast, None)

    def _camera_motion(self, t: float, rep: Representation, brightness: float | None) -> None:
        """The lines' motion in the image against the vehicle's own (CameraMotionCheck); edges coming into view."""
        p: DiagnosticParams = self.params
        value = rep.value
        dominant = extract(value, "dominant_angle") if rep.valid else None
        lit = brightness is not None and brightness >= p.dark_level
        if not lit or dominant is None:
            self.motion.reset()
        else:
            omega = self.omega[1] if self.omega is not None and abs(t - self.omega[0]) <= RATE_MAX_AGE else None
            speed = self.speed[1] if self.speed is not None and abs(t - self.speed[0]) <= RATE_MAX_AGE else None
            if p.camera_axis_body is not None:
                mount = rotation_from_quaternion(_quaternion_of_axis(p.camera_axis_body))
            else:
                mount = self.mount or rotation_from_quaternion(_quaternion_of_axis((1.0, 0.0, 0.0)))
            axis = (mount[0][2], mount[1][2], mount[2][2])
            normal = _unit(p.camera_surface_normal_body) if p.camera_surface_normal_body is not None else axis
            self.motion.feed(t, int(extract(value, "count") or 0), dominant, extract(value, "lateral_offset_px"),
                             omega, speed, normal, mount, self.focal_px)
        m = self.motion
        self.motion_alarm.detail = {"frozen": m.frozen, "speed_m_s": speed if lit and dominant is not None else None,
                                    "observed_rate_rad_s": m.observed_rate, "predicted_rate_rad_s": m.predicted_rate,
                                    "unexplained_rad": max(m.cusum.high, m.cusum.low)}
        self.motion_alarm.update(t, m.frozen or m.inconsistent)
        if lit:  # hull edges in view: judged on lit frames only (a dark spell is the camera's, not the view's)
            count = extract(value, "count") or 0.0
            was = self.in_view.active
            if self.in_view.update(t, rep.valid and count >= 1) and not was:
                self.edges_seen = {"count": int(count), "dominant_angle": dominant, "confidence": rep.confidence,
                                   "lateral_offset_px": extract(value, "lateral_offset_px"), "source": rep.source}

    def _obstacle(self, t: float, rep: Representation) -> None:
        """danger.obstacle from an obstacle representation: warning, then critical, with hysteresis."""
        value = rep.value
        rng = extract(value, "range") if rep.valid else None
        ttc = extract(value, "time_to_collision") if rng is not None else None
        detail = {"range_m": rng, "time_to_collision_s": ttc, "closing_speed_m_s": extract(value, "closing_speed"),
                  "bearing_rad": extract(value, "bearing"), "bearing_ned_rad": extract(value, "bearing_ned"),
                  "echo_t": t, "source": rep.source}
        for check, alarm in ((self.obstacle_warning, self.obstacle), (self.obstacle_critical, self.obstacle_close)):
            if rng is not None:
                alarm.detail = dict(detail)  # without an echo, the last echo's numbers stand
            alarm.update(t, check.feed(t, rng, ttc, alarm.active))

    # -- opportunities ------------------------------------------------------

    def _opportunities(self, now: float) -> None:
        """Info events, once per transition, for what a behaviour can use again (or newly)."""
        ctx = self.ctx
        states = {"bottom_lock": self.lock.reported, "camera": any(a.reported for a in self.camera_alarms)}
        for what, bad in states.items():
            since = self.unusable.get(what)
            if bad and since is None:
                self.unusable[what] = now
            elif not bad and since is not None:
                del self.unusable[what]
                if what == "bottom_lock":
                    ctx.event("opportunity.bottom_lock", f"DVL bottom lock regained and trusted after "
                              f"{now - since:.1f} s: navigation can dead-reckon on the velocity over ground again",
                              "info", unusable_for_s=now - since, velocity_kind="velocity")
                else:
                    c = self.camera
                    ctx.event("opportunity.camera_usable", f"the camera is usable again after {now - since:.1f} s "
                              "(lit, contrasted, coherent, moving with the vehicle): camera behaviours such as "
                              "seam following can resume", "info", unusable_for_s=now - since,
                              brightness=_json(c.brightness), contrast=_json(c.contrast))
        if self.edges_seen:
            seen, self.edges_seen = self.edges_seen, {}
            ctx.event("opportunity.hull_edges_in_view", f"hull edges in view: {seen['count']} line(s) seen for "
                      f"{self.params.in_view_persist:g} s; a behaviour can start following the seams",
                      "info", **{k: _json(v) for k, v in seen.items()})

    # -- internal coupling --------------------------------------------------

    def _coupling(self, now: float) -> None:
        p: DiagnosticParams = self.params
        keep: list[Prediction] = []
        for pred in self.predictions:
            if pred.t_for > now:
                keep.append(pred)
                continue
            policy = merge_policy(REP_POLICIES.get(pred.kind), p.streams.get(pred.kind))
            # the perception at t_for: interpolated between the valid samples around it (of the last second)
            before, after = self.ctx.reps.bracket(pred.kind, pred.t_for, pred.t_for - 1.0, now, getter(pred.field))
            angular = policy.angular or pred.field in ANGLE_FIELDS
            value = interpolate_between(before, after, pred.t_for, angular)
            coupling = self.couplings.get(pred.behaviour)
            if coupling is None:
                coupling = self.couplings[pred.behaviour] = Coupling(pred.behaviour, self._alarm(
                    "behaviour.abnormal", f"behaviour {pred.behaviour}", p.coupling_on, p.coupling_off,
                    clear_event="behaviour.normal"))
            if value is None:
                if now - pred.t_for <= p.prediction_max_wait:
                    keep.append(pred)
                else:
                    coupling.unverifiable += 1
                continue
            residual = math.remainder(value - pred.value, math.tau) if angular else value - pred.value
            coupling.judge(pred.t_for, residual, pred.tolerance)
        self.predictions = keep

    # -- resources ----------------------------------------------------------

    def _resources(self, now: float) -> None:
        p: DiagnosticParams = self.params
        load, loads = self.resources.load(now)
        self.overload.detail = {"load": load, "budget": p.load_budget, "loads": loads}  # type: ignore[dict-item]
        self.overload.update(now, load > p.load_budget)
        for agent, action, why in self.resources.decide(now, p.keep_kinds, p.inhibit_after):
            self.ctx.publish(f"control/{agent}", Control(t=now, agent=agent, action=action, reason=why,
                                                         by=self.ctx.name))

    # -- verdicts -----------------------------------------------------------

    def _reconcile(self, now: float) -> None:
        ctx = self.ctx
        touched: set[Target] = set()
        for alarm in self.alarms:
            if alarm.active == alarm.reported:
                continue
            reason = f"{alarm.event}: {alarm.subject}"
            data = {k: _json(v) for k, v in alarm.detail.items()}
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
        suspicion = self.physics.suspicion()
        for (kind, source), mon in self.reps.items():
            ident = (kind, source)
            if ident in self.invalid or (kind, None) in self.invalid:
                continue
            trust = mon.trust()
            sensor = self._sensor_of(kind, source)
            if sensor in suspicion:
                trust = min(trust, 1.0 - 0.6 * suspicion[sensor])
            errors = self.errors.get(source)
            if errors:
                trust = min(trust, 1.0 - min(1.0, sum(1 for t in errors if now - t <= 10.0) / 10.0))
            if kind == "hull_edges":
                if self.low_contrast.active:
                    trust = min(trust, 0.5)
                trust = min(trust, 1.0 - 0.5 * self.motion.fraction())
            last = self.trust_published.get(ident, 1.0)
            if abs(trust - last) >= p.trust_step or (trust == 1.0 and last < 1.0):
                self.trust_published[ident] = trust
                self.ctx.event("diagnostic.trust", f"{kind}/{source}: trust {trust:.2f}", "info",
                               stream=f"{kind}/{source}", trust=round(trust, 3))




def _since(samples: deque[tuple[float, float]], t0: float) -> list[tuple[float, float]]:
    """The (t, v) samples with t >= t0, oldest first, of a deque kept in time order (samples are appended as
    they are acquired): walked from the newest end, so a long history costs only the window."""
    out = []
    for s in reversed(samples):
        if s[0] < t0:
            break
        out.append(s)
    out.reverse()
    return out


def _unit(v: Vec3) -> Vec3:
    n = math.sqrt(sum(c * c for c in v))
    return (v[0] / n, v[1] / n, v[2] / n)


def _quaternion_of_axis(axis: Vec3) -> tuple[float, float, float, float]:
    """A camera-to-body quaternion with its optical axis (camera z) along ``axis``: the rotation taking z to it."""
    a = _unit(axis)
    dot = a[2]
    if dot < -1.0 + 1e-9:
        return (0.0, 1.0, 0.0, 0.0)
    w, x, y = 1.0 + dot, -a[1], a[0]  # q = (1 + z.a, z x a), normalised by rotation_from_quaternion
    return (w, x, y, 0.0)


def _scaled(v: float | None, scale: float) -> float | None:
    return None if v is None else v * scale


def _json(v: Any) -> Any:
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {str(k): _json(x) for k, x in v.items()}
    return v
