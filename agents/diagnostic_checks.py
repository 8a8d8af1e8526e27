"""The checks of the diagnostic agent, each a small object fed with samples and ticked by the slow loop.

- :class:`Alarm`: one fault condition of one subject, debounced by a
  :class:`~eaauvs._diagnostics.Persistence` (raise after ``on`` s, clear after
  ``off`` s), with DUNE-style flap damping: every raise within
  ``flap_window`` doubles the clearing window, up to ``max_off``.
- :class:`StreamMonitor`: one stream (a representation (kind, source) or a
  raw sensor, as the sensor declares itself: ``agents/diagnostic_sensors.py``,
  ``SENSOR_MODELS``, ``SENSOR_POLICIES``, ``PRODUCES``, ``SENSOR_ROLES``):
  timeout on the learned or configured period, stuck value,
  spike gate on a line fitted to the recent accepted samples, arrival
  latency, and a CUSUM on the normalised innovation (partial evidence only).
- the cross checks of depth, DVL and IMU against each other are in
  ``agents/diagnostic_physics.py``.
- :class:`YawRateCheck`: odometry yaw rate against the gyro's r.
- :class:`CameraCheck`: lighting, contrast and temporal coherence, from
  ``hull_edges`` or, without it, from the raw frames.
- :class:`CameraMotionCheck`: the motion of the lines in the image against
  the vehicle's own motion (image rotation against the gyro; lines frozen
  while the vehicle moves).
- :class:`ObstacleCheck`: an obstacle ahead (``obstacle`` representations)
  against range and time-to-collision thresholds, with hysteresis.
- :class:`Coupling`: a behaviour's predictions against what is perceived.
- :class:`Resources`: the processes' reports and which of them to inhibit or activate.

Nothing here publishes: the agent (``agents/diagnostic.py``) turns alarm
transitions into events, invalidations and restorations.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Callable, Iterable

from pydantic import Field, NonNegativeInt, PositiveFloat

from eaauvs import Message, Params
from eaauvs import ActiveBehaviours, Cusum, Persistence, ProcessReport, SpikeGate, StuckDetector, TimeoutDetector

from .diagnostic_sensors import declarations

__all__ = ["field_value", "Alarm", "StreamPolicy", "StreamMonitor", "YawRateCheck", "CameraCheck", "Coupling",
           "CameraMotionCheck", "ObstacleCheck", "rotation_from_quaternion", "Resources", "REP_POLICIES", "SENSOR_POLICIES", "SENSOR_MODELS", "PRODUCES", "SENSOR_ROLES", "getter", "extract", "slope",
           "interpolate", "Target"]

Target = tuple[str, "str | None"]  # (kind, source); source None names every source of the kind
Vec3 = tuple[float, float, float]
INTERVALS_KEPT = 16  # inter-arrival intervals behind the learned period (median)
MIN_INTERVALS = 3  # before this many, a stream without a configured rate has no timeout
DENSITY_SAMPLES = 100  # PX4 DataValidator's error-density window


class StreamPolicy(Params):
    """How one kind of stream is checked. In a mission, give only the fields to change."""

    field: str | None = Field(None, description="the value checked for stuck and spike ('attitude.2' indexes a "
                                                "tuple); none: timeout and latency only")
    angular: bool = Field(False, description="the field is an angle: innovations wrap to [-pi, pi]")
    rate_hz: PositiveFloat | None = Field(None, description="expected rate; none: learned (median interval)")
    timeout_periods: PositiveFloat = Field(5.0, description="timeout = this many periods")
    min_timeout: PositiveFloat = Field(0.25, description="s; floor of the timeout (scheduling jitter)")
    stuck_samples: NonNegativeInt = Field(8, description="unchanged samples that make a value stuck; 0: off")
    stuck_duration: float = Field(0.7, ge=0.0, description="s the value must also be unchanged")
    stuck_epsilon: float = Field(1e-9, ge=0.0, description="a change at most this large is no change")
    spike_sigma_floor: PositiveFloat | None = Field(None, description="smallest innovation sigma, field units; "
                                                    "none: no spike gate")
    spike_gate: PositiveFloat = Field(6.0, description="sigmas; a larger innovation rejects the sample")
    spike_repeat: int = Field(3, ge=2, description="rejections within spike_window that make a fault")
    spike_window: PositiveFloat = Field(2.0, description="s")
    predict_samples: int = Field(5, ge=2, le=50, description="accepted samples the prediction line is fitted to")
    reseed_after: int = Field(10, ge=2, description="consecutive rejections after which the new level is accepted")
    warmup_samples: NonNegativeInt = Field(10, description="first predicted samples accepted unjudged, teaching "
                                           "the gate the stream's innovation sigma")
    innovation_k: PositiveFloat = Field(1.5, description="CUSUM allowance on the normalised innovation (sigmas)")
    innovation_h: PositiveFloat = Field(40.0, description="CUSUM threshold (sigmas); lowers trust only")
    max_latency: PositiveFloat = Field(1.0, description="s from acquisition to arrival; later is 'delayed'")
    latency_persist: float = Field(1.0, ge=0.0, description="s of late samples before 'delayed'")
    restore_after: PositiveFloat = Field(5.0, description="s without the fault before the stream is trusted again")


# Built-in policies, per representation kind and per raw sensor. A mission gives only what it changes.
REP_POLICIES: dict[str, StreamPolicy] = {
    "depth": StreamPolicy(field="depth", spike_sigma_floor=0.01),
    "heading": StreamPolicy(field="heading", angular=True, spike_sigma_floor=0.01),
    "attitude": StreamPolicy(field="theta", spike_sigma_floor=0.01),  # psi and phi are not unique at 90 deg
    "altitude": StreamPolicy(field="altitude", spike_sigma_floor=0.2, spike_repeat=5, reseed_after=3),  # a cliff
    # is a level shift: followed after 3 samples, before the 5 rejections that would make a fault
    "velocity": StreamPolicy(field="u", spike_sigma_floor=0.02),
    "odometry": StreamPolicy(field="speed", stuck_samples=0),  # at rest an odometer legitimately repeats
    "hull_edges": StreamPolicy(field="contrast"),  # a frozen camera repeats it; brightness is rounded to 0.01 DN
    "obstacle": StreamPolicy(field="range"),  # None while clear ahead; ranges jump at edges: no spike gate
}
# The raw sensors, as each declares itself next to its model (agents/diagnostic_sensors.py): the sample model
# on sensor/<name>, the policy of its raw samples, the representations its faults show in. The built-ins come
# first, in the order their alarms have always been made; a sensor declared elsewhere follows.
DECLARED = declarations()
_BUILT_IN_ORDER = ("pressure", "imu", "dvl", "sonar", "encoders", "battery", "leak", "internal_pressure", "camera",
                   "sonar_forward", "ins")
_ORDER = [n for n in _BUILT_IN_ORDER if n in DECLARED] + sorted(n for n in DECLARED if n not in _BUILT_IN_ORDER)
SENSOR_MODELS: dict[str, type[Message]] = {n: DECLARED[n].sample for n in _ORDER}
SENSOR_POLICIES: dict[str, StreamPolicy] = {n: StreamPolicy(**DECLARED[n].policy) for n in _ORDER}
PRODUCES: dict[str, list[str]] = {n: list(DECLARED[n].produces) for n in _ORDER if DECLARED[n].produces}
SENSOR_ROLES: dict[str, str] = {n: DECLARED[n].role for n in _ORDER if DECLARED[n].role is not None}  # type: ignore


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


@lru_cache(maxsize=256)
def getter(path: str) -> Callable[[Any], float | None]:
    """A reader of ``path`` ('depth', 'attitude.2') of a dict value or a message: None when absent or not a number."""
    parts = tuple(int(x) if x.isdigit() else x for x in path.split("."))
    if len(parts) == 1 and isinstance(parts[0], str):
        name = parts[0]

        def one(obj: Any) -> float | None:
            v = obj.get(name) if isinstance(obj, dict) else getattr(obj, name, None)
            return v if type(v) is float and math.isfinite(v) else _number(v)
        return one

    def walk(obj: Any) -> float | None:
        cur = obj
        for part in parts:
            if cur is None:
                return None
            if isinstance(part, int):
                cur = cur[part] if isinstance(cur, (tuple, list)) and part < len(cur) else None
            elif isinstance(cur, dict):
                cur = cur.get(part)
            else:
                cur = getattr(cur, part, None)
        return _number(cur)
    return walk


def field_value(value: dict[str, Any], name: str) -> float | None:
    """``extract(value, name)`` for a representation's value dict and a plain name, without the getter's lookup
    (the diagnostic reads its attitude fields at every sample)."""
    v = value.get(name)
    return v if type(v) is float and v - v == 0.0 else _number(v)


def extract(obj: Any, path: str) -> float | None:
    """``path`` of ``obj`` (see :func:`getter`)."""
    return getter(path)(obj)


def slope(points: Iterable[tuple[float, float]]) -> tuple[float, int, float] | None:
    """Least-squares slope of (t, v) points: (slope, count, span); None with fewer than 3 points."""
    pts = list(points)
    n = len(pts)
    if n < 3:
        return None
    tm = sum(t for t, _ in pts) / n
    vm = sum(v for _, v in pts) / n
    stt = sum((t - tm) ** 2 for t, _ in pts)
    if stt <= 0.0:
        return None
    return sum((t - tm) * (v - vm) for t, v in pts) / stt, n, pts[-1][0] - pts[0][0]


@dataclass
class Alarm:
    """One fault condition of one subject, debounced and flap-damped."""

    event: str  # the event kind on raising, e.g. 'sensor.stuck'
    subject: str  # what it is about, for people: 'depth/depth-from-pressure', 'sensor pressure'
    on: float
    off: float
    severity: str = "warning"
    clear_event: str = "sensor.recovered"
    clear_severity: str = "info"
    targets: Callable[[], tuple[Target, ...]] = lambda: ()
    flap_window: float = 60.0
    max_off: float = 60.0
    detail: dict[str, Any] = field(default_factory=dict)
    explain: Callable[["Alarm"], str] | None = None  # the event's sentence; default "<subject>: <what>"
    reported: bool = False
    raised_at: float | None = None  # when the condition was first seen, for the event's latency field
    bound: tuple[Target, ...] = ()  # the targets resolved at raise time, released at clear time
    sensor: str | None = None  # the sensor this alarm holds faulty, when it is about one
    owner: str = ""  # the detector that raises it ('' for a stream's own checks; a cross check's name)
    # probation: hold(t, window) True keeps a raised alarm from clearing, even once its condition has been
    # false for its window (a cross check has not yet seen the sensor consistent for that long)
    hold: Callable[[float, float], bool] | None = None
    condition: bool = False  # the condition last fed

    def __post_init__(self) -> None:
        self.persistence = Persistence(on=self.on, off=self.off)
        self._raises: deque[float] = deque()
        self._first_true: float | None = None

    @property
    def active(self) -> bool:
        return self.persistence.active

    def update(self, t: float, condition: bool) -> bool:
        persistence = self.persistence
        self.condition = condition
        if not condition and not persistence.active and self._first_true is None:
            persistence._since = None  # the common case, nothing pending, nothing raised: what update(t, False) does
            return False
        if condition and self._first_true is None:
            self._first_true = t
        elif not condition and not self.active:
            self._first_true = None
        was = self.persistence.active
        since = persistence._since if persistence._since is not None else t
        now = self.persistence.update(t, condition)
        if was and not now and self.hold is not None and self.hold(t, persistence.off):
            persistence.active, persistence._since = True, since  # on probation: clears once confirmed
            persistence.transitions.pop()
            return True
        if now and not was:
            self.raised_at = self._first_true
            raises = self._raises
            while raises and t - raises[0] > self.flap_window:
                raises.popleft()
            raises.append(t)
            self.persistence.off = min(self.max_off, self.off * 2 ** (len(raises) - 1))
        elif was and not now:
            self._first_true = None
        return now


class StreamMonitor:
    """The per-stream checks: timeout, stuck, spike, latency, innovation CUSUM."""

    def __init__(self, name: str, policy: StreamPolicy, make_alarm: Callable[..., Alarm],
                 targets: Callable[[], tuple[Target, ...]]) -> None:
        self.name = name
        self.policy = p = policy
        self.read = getter(p.field) if p.field else None
        self.period: float | None = 1.0 / p.rate_hz if p.rate_hz else None
        self.timeout = TimeoutDetector(timeout=math.inf)
        self._intervals: deque[float] = deque(maxlen=INTERVALS_KEPT)
        self._last_arrival: float | None = None
        self.stuck = StuckDetector(epsilon=p.stuck_epsilon, samples=p.stuck_samples, duration=p.stuck_duration) \
            if p.field and p.stuck_samples else None
        self.gate = SpikeGate(gate=p.spike_gate, sigma_floor=p.spike_sigma_floor) \
            if p.field and p.spike_sigma_floor else None
        self.innovation = Cusum(k=p.innovation_k, h=p.innovation_h)
        self.history: deque[tuple[float, float]] = deque(maxlen=p.predict_samples)
        self.rejections: deque[float] = deque()
        self.outcomes: deque[bool] = deque(maxlen=DENSITY_SAMPLES)  # True for a rejected sample
        self._consecutive: list[tuple[float, float]] = []
        self._warm = 0
        self.samples = 0
        self.pending_spike: tuple[float, float, float] | None = None  # (t, value, ratio) of a single rejection
        # the largest acceleration of the field (its units per s^2) that the vehicle's measured motion gives
        # around t, for the line's extrapolation error it explains (see _motion_sigma); None, no allowance.
        # motion_order: 2 for a position (depth), 1 for a velocity (the DVL's)
        self.motion: Callable[[float], float | None] | None = None
        self.motion_order = 2
        # True while the sensor that measures that motion is held faulty: what the motion explains is then
        # unknown, so rejections lower the trust but raise no spike (a crawler tumbling on a stuck IMU moves
        # its depth for real, and a stuck IMU cannot say so)
        self.witness_lost: Callable[[], bool] | None = None
        self.valueless_since: float | None = None  # arrival of the first sample without a value since one with
        self.last_arrival: float | None = None
        self.alarms = {
            "timeout": make_alarm("sensor.timeout", name, 0.0, p.restore_after, targets=targets),
            "stuck": make_alarm("sensor.stuck", name, 0.0, p.restore_after, targets=targets),
            "spike": make_alarm("sensor.spike", name, 0.0, p.restore_after, targets=targets),
            "delayed": make_alarm("sensor.delayed", name, p.latency_persist, p.restore_after, targets=targets),
        }
        self._delayed, self._spike = self.alarms["delayed"], self.alarms["spike"]  # fed at every sample

    # -- samples ------------------------------------------------------------

    def feed(self, t: float, arrival: float, value: float | None, gated: bool = True,
             floor: float | None = None) -> None:
        """One sample acquired at ``t`` and received at ``arrival``; ``value`` is the checked field.

        ``gated=False`` accepts the value without the spike gate (an angle at a singularity); ``floor`` raises
        the gate's sigma floor for this sample (a depth near the surface, where a broach moves it for real).
        """
        p = self.policy
        last = self._last_arrival
        if last is not None and arrival > last:
            gap = arrival - last
            if gap <= self.timeout.timeout:  # a dropout must not teach a slow rate
                self._intervals.append(gap)
            else:  # after a silence the old samples predict nothing
                self.history.clear()
                self._consecutive.clear()
        self._last_arrival = self.last_arrival = arrival
        self.timeout.sample(arrival)
        self.samples += 1
        if self.period is None and len(self._intervals) >= MIN_INTERVALS:
            self._learn()
        self._delayed.update(arrival, arrival - t > p.max_latency)
        if value is None:
            if self.valueless_since is None:
                self.valueless_since = arrival
            return
        self.valueless_since = None
        if self.history and t - self.history[-1][0] > self.timeout.timeout:
            self.history.clear()  # values resume after a silence (or a spell without them): start afresh
            self._consecutive.clear()
        if self.stuck is not None:
            stuck = self.stuck.sample(t, value)
            if not stuck and self.alarms["stuck"].active:  # the value moves again, from wherever it now is
                self.history.clear()
                self._consecutive.clear()
            self.alarms["stuck"].update(t, stuck)
        if self.gate is None or not gated:
            self.history.clear()
            return
        self._gate(t, value, floor)

    def _predict(self, t: float) -> float | None:
        """The least-squares line through the accepted history, evaluated at t."""
        h = self.history
        n = len(h)
        if n < 2:
            return None
        st = sv = 0.0
        for x, v in h:
            st += x
            sv += v
        tm, vm = st / n, sv / n
        stt = stv = 0.0
        for x, v in h:
            dx = x - tm
            stt += dx * dx
            stv += dx * (v - vm)
        return vm + (stv / stt) * (t - tm) if stt > 0.0 else h[-1][1]

    def _gate(self, t: float, value: float, floor_override: float | None = None) -> None:
        p = self.policy
        gate = self.gate
        assert gate is not None
        if self.history and p.angular:  # unwrap against the previous accepted angle
            value = self.history[-1][1] + math.remainder(value - self.history[-1][1], math.tau)
        predicted = self._predict(t)
        if predicted is None:
            self._accept(t, value)
        elif self._warm < p.warmup_samples:  # learn the stream's innovation sigma before judging it
            self._warm += 1
            gate.test(innovation=value - predicted)
            self._accept(t, value)
        else:
            innovation = value - predicted
            floor = gate.sigma_floor
            moving = max(self._motion_sigma(t) or 0.0, floor_override or 0.0)
            if moving > floor:
                gate.sigma_floor = moving  # for this sample: what the measured motion can explain passes
            sigma = max(gate.sigma_floor, math.sqrt(gate.variance)) if gate.variance else gate.sigma_floor
            ok = gate.test(innovation)
            gate.sigma_floor = floor
            self.outcomes.append(not ok)
            if ok:
                self.innovation.sample(max(-3.0 * p.spike_gate, min(3.0 * p.spike_gate, innovation / sigma)))
                self._consecutive.clear()
                self._accept(t, value)
            else:
                self.rejections.append(t)
                self._consecutive.append((t, value))
                self.pending_spike = (t, value, gate.ratio)
                if len(self._consecutive) >= p.reseed_after:  # a level shift: follow the new level
                    self.history.clear()
                    for tv in self._consecutive[-p.predict_samples:]:
                        self._accept(*tv)
                    self._consecutive.clear()
        while self.rejections and t - self.rejections[0] > p.spike_window:
            self.rejections.popleft()
        self._spike.update(t, len(self.rejections) >= p.spike_repeat
                           and not (self.witness_lost is not None and self.witness_lost()))

    def _motion_sigma(self, t: float) -> float | None:
        """The sigma that lets through the innovation a measured acceleration a explains, twice over, at the
        gate. A position: a line fitted to the history, extrapolated to t, misses z = a s^2 / 2 by
        a |L(0)| / 2, L the line fitted to the s_i^2 (s_i = t_i - t). A velocity: one that starts changing at a
        after the history's first sample is missed by up to a (t - t_first) / 2."""
        if self.motion is None or len(self.history) < 2:
            return None
        scale = self.motion(t)
        if scale is None:
            return None
        if self.motion_order == 1:
            return 2.0 * scale * 0.5 * (t - self.history[0][0]) / self.policy.spike_gate
        xs = [x - t for x, _ in self.history]
        n = len(xs)
        xm = sum(xs) / n
        ym = sum(x * x for x in xs) / n
        sxx = sum((x - xm) ** 2 for x in xs)
        if sxx <= 0.0:
            return None
        b = sum((x - xm) * (x * x - ym) for x in xs) / sxx
        miss = 0.5 * abs(ym - b * xm)  # |L(0)| / 2, per unit of acceleration
        return 2.0 * scale * miss / self.policy.spike_gate

    def last_accepted(self) -> float | None:
        return self.history[-1][1] if self.history else None

    def _accept(self, t: float, value: float) -> None:
        self.history.append((t, value))

    # -- the slow tick ------------------------------------------------------

    def _learn(self) -> None:
        p = self.policy
        if p.rate_hz is None and len(self._intervals) >= MIN_INTERVALS:
            self.period = sorted(self._intervals)[len(self._intervals) // 2]
        if self.period is not None:
            self.timeout.timeout = max(p.min_timeout, p.timeout_periods * self.period)

    def tick(self, now: float, suspended: bool) -> None:
        self._learn()
        timed_out = not suspended and self.period is not None and self.timeout.timed_out(now)
        self.alarms["timeout"].update(now, timed_out)
        if suspended:
            self._last_arrival = None  # a reactivated stream starts a fresh interval

    def trust(self) -> float:
        """1 - error density (PX4), lowered by half the innovation CUSUM's fraction of its threshold."""
        density = sum(self.outcomes) / len(self.outcomes) if self.outcomes else 0.0
        cusum = min(1.0, max(self.innovation.high, self.innovation.low) / self.innovation.h)
        return max(0.0, min(1.0 - density, 1.0 - 0.5 * cusum))


def _clipped(c: Cusum, residual: float) -> bool:
    """One CUSUM step, then clip both sums at twice the threshold so a fault that ends clears in bounded time."""
    c.sample(residual)
    c.high, c.low = min(c.high, 2.0 * c.h), min(c.low, 2.0 * c.h)
    return c.high > c.h or c.low > c.h


class YawRateCheck:
    """Odometry yaw rate against the gyro r: CUSUM on the mean residual times dt (rad of unexplained turn)."""

    def __init__(self, window: float, allowance: float, threshold: float, dt: float) -> None:
        self.window = window
        self.dt = dt
        self.cusum = Cusum(k=allowance * dt, h=threshold)
        self.residual: float | None = None
        self.condition = False

    def tick(self, odometry: list[tuple[float, float]], gyro: list[tuple[float, float]]) -> None:
        self.residual = None
        if len(odometry) < 3 or len(gyro) < 3:
            return
        self.residual = sum(v for _, v in odometry) / len(odometry) - sum(v for _, v in gyro) / len(gyro)
        self.condition = _clipped(self.cusum, self.residual * self.dt)

    def fraction(self) -> float:
        return min(1.0, max(self.cusum.high, self.cusum.low) / self.cusum.h)


class CameraCheck:
    """Lighting (mean level, a fraction of full scale), contrast and temporal coherence (0-1).

    Fed per frame, from ``hull_edges`` (brightness in DN, edge contrast in
    1/px, coherence) or from the raw frame (mean and standard deviation of a
    subsampled image, fractions of full scale).
    """

    def __init__(self, dark_level: float, min_coherence: float) -> None:
        self.dark_level = dark_level
        self.min_coherence = min_coherence
        self.brightness: float | None = None
        self.contrast: float | None = None
        self.coherence: float | None = None
        self.frames = 0

    def feed(self, brightness: float | None, contrast: float | None, min_contrast: float,
             coherence: float | None) -> tuple[bool, bool, bool]:
        """(dark, low contrast, incoherent) for this frame; ``contrast`` and ``min_contrast`` in one unit."""
        self.frames += 1
        self.brightness, self.contrast, self.coherence = brightness, contrast, coherence
        dark = brightness is not None and brightness < self.dark_level
        low = not dark and contrast is not None and contrast < min_contrast
        incoherent = not dark and coherence is not None and coherence < self.min_coherence
        return dark, low, incoherent


@dataclass
class Coupling:
    """Internal coupling of one behaviour: its predictions against the perception at t_for."""

    behaviour: str
    alarm: Alarm
    residuals: deque[float] = field(default_factory=lambda: deque(maxlen=20))
    checked: int = 0
    unverifiable: int = 0

    def judge(self, t_for: float, residual: float, tolerance: float) -> None:
        self.checked += 1
        self.residuals.append(residual)
        self.alarm.detail = {"behaviour": self.behaviour, "residual": residual, "tolerance": tolerance,
                             "rms": math.sqrt(sum(r * r for r in self.residuals) / len(self.residuals))}
        self.alarm.update(t_for, abs(residual) > tolerance)


def interpolate(samples: list[tuple[float, float]], t: float, angular: bool = False) -> float | None:
    """The value at t from time-ordered (t, v) samples bracketing it (or the nearest after it)."""
    before = None
    for ts, v in samples:
        if ts > t:
            return interpolate_between(before, (ts, v), t, angular)
        before = (ts, v)
    return interpolate_between(before, None, t, angular)


def interpolate_between(before: tuple[float, float] | None, after: tuple[float, float] | None, t: float,
                        angular: bool = False) -> float | None:
    """:func:`interpolate` from the two samples that bracket t (as ``RepresentationDB.bracket`` gives them)."""
    if after is None:
        return before[1] if before is not None and abs(before[0] - t) < 1e-9 else None
    if before is None:
        return after[1]
    (t0, v0), (ts, v) = before, after
    dv = math.remainder(v - v0, math.tau) if angular else v - v0
    return v0 + dv * (t - t0) / (ts - t0)


REPORT_FRESH_S = 3.0  # a process report older than this no longer counts (reports come once a second)
CONTROL_REPEAT_S = 2.0  # a control message is repeated if the process has not acted on it by then


class Resources:
    """The perception processes' reports (``process/**``) and the active behaviours' needs.

    A process none of whose kinds an active behaviour needs (nor ``keep``)
    is inhibited once it has been unneeded for ``inhibit_after`` s; one that
    is needed and inactive is activated at once. Before any
    ``ActiveBehaviours`` message nothing is inhibited.
    """

    def __init__(self) -> None:
        self.reports: dict[str, ProcessReport] = {}
        self.behaviours: ActiveBehaviours | None = None
        self.commanded: dict[str, tuple[str, float]] = {}
        self.unneeded_since: dict[str, float] = {}

    def load(self, now: float) -> tuple[float, dict[str, float]]:
        """The declared load of the active processes (cores), in total and per process."""
        loads = {a: r.load for a, r in self.reports.items() if r.active and now - r.t <= REPORT_FRESH_S}
        return sum(loads.values()), loads

    def suspended(self, agent: str) -> bool:
        """True for a process that reports itself inactive or that was told to stop: its silence is no fault."""
        report = self.reports.get(agent)
        command = self.commanded.get(agent)
        return (report is not None and not report.active) or (command is not None and command[0] == "inhibit")

    def decide(self, now: float, keep: Iterable[str], inhibit_after: float) -> list[tuple[str, str, str]]:
        """The (agent, 'inhibit' | 'activate', reason) control messages to send now."""
        behaviours = self.behaviours
        if behaviours is None:
            return []
        needs = set(behaviours.needs) | set(keep)
        out = []
        for agent, report in self.reports.items():
            needed = not report.kinds or bool(needs.intersection(report.kinds))
            if needed:
                self.unneeded_since.pop(agent, None)
            else:
                self.unneeded_since.setdefault(agent, now)
            want = "activate" if needed else "inhibit"
            last = self.commanded.get(agent)
            if (want == "activate") == report.active and (last is None or last[0] == want):
                continue  # already as wanted
            if want == "inhibit" and now - self.unneeded_since[agent] < inhibit_after:
                continue
            if last is not None and last[0] == want and now - last[1] < CONTROL_REPEAT_S:
                continue  # sent; wait for the process's next report
            self.commanded[agent] = (want, now)
            why = (f"needed by {', '.join(behaviours.behaviours) or 'the safety envelope'}" if needed
                   else f"no active behaviour needs {', '.join(report.kinds)}")
            out.append((agent, want, why))
        return out


def rotation_from_quaternion(q: Iterable[float]) -> tuple[tuple[float, float, float], ...]:
    """The rotation matrix (rows) of a unit quaternion (w, x, y, z), scalar first."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / n, x / n, y / n, z / n
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def _axial(a: float) -> float:
    """An angle difference modulo pi, in [-pi/2, pi/2) (image lines are axial)."""
    return (a + 0.5 * math.pi) % math.pi - 0.5 * math.pi


class CameraMotionCheck:
    """The lines in the image against the vehicle's own motion (seed 001: "the consistency between the
    movement of the robot underwater and the temporal coherence of the performances").

    Geometry (pinhole, focal f px, principal point c; camera x right, y down, z the optical axis a; R_bc
    from the frames' mount). The camera films a plane of unit normal k pointing away from it (body frame;
    by default k = a, a plane facing the camera), seen at obliquity c_k = k . a. A line of the image at
    angle alpha and offset d (px, from c along n = (-sin alpha, cos alpha)) is the image of a line of the
    plane with direction l = m x k_c, m = (-sin alpha, cos alpha, -d / f) the normal of its plane of
    sight (k_c = R_bc^T k). Its family of parallel lines meets at the vanishing point V = f (l_x, l_y) / l_z
    (from c), which moves only when the camera turns. Hence, between two frames:

    - **rotation**: the vehicle turning at omega (body, rad/s) turns the plane's pattern at s = omega . k;
      foreshortened by c_k along the image direction tau of k_c, a line turns at
      d alpha / dt = -s (c_k^2 cos^2 alpha' + sin^2 alpha') / c_k, alpha' = alpha - tau - pi/2
      (c_k = 1: every line turns at -omega . a);
    - **translation** moves a line about its vanishing point: d = n . V gives
      d alpha = -d d / (u . V), u = (cos alpha, sin alpha) (0 when V is at infinity: a plane facing the
      camera, or a line parallel to it).

    The dominant line of each frame is compared with the previous frame's (dt <= ``max_gap``); a change
    beyond ``match_gate`` rad or ``match_offset_px`` is another line becoming dominant and is left out,
    as is a vanishing point closer than ``min_vanishing`` f to the line (ill-conditioned). Two tests:

    - **rotation consistency**: the residual e = d alpha - d alpha_predicted enters a two-sided CUSUM with
      allowance (``allowance`` + ``relative`` |predicted rate|) dt; above ``threshold`` (rad of image
      rotation the vehicle's motion does not explain) the image does not move with the vehicle;
    - **frozen**: the vehicle moves (|omega| >= ``moving_rate`` or speed over ground >= ``moving_speed``)
      and the lines have not moved at all: the same count, the dominant angle within ``frozen_angle_rad``
      and its offset within ``frozen_offset_px``, below the detector's jitter (about 0.003 rad and 0.3 px
      frame to frame on a real image): a frozen frame, a stuck video link.

    Without the focal length (no camera frame seen) the translation term is left out.
    """

    def __init__(self, allowance: float, relative: float, threshold: float, match_gate: float,
                 match_offset_px: float, max_gap: float, moving_rate: float, moving_speed: float,
                 frozen_angle_rad: float, frozen_offset_px: float, min_obliquity: float = 0.2,
                 min_vanishing: float = 0.5) -> None:
        self.allowance, self.relative, self.match_gate, self.max_gap = allowance, relative, match_gate, max_gap
        self.match_offset_px = match_offset_px
        self.moving_rate, self.moving_speed = moving_rate, moving_speed
        self.frozen_angle_rad, self.frozen_offset_px = frozen_angle_rad, frozen_offset_px
        self.min_obliquity, self.min_vanishing = min_obliquity, min_vanishing
        self.cusum = Cusum(k=0.0, h=threshold)
        self.previous: tuple[float, float, float | None, int] | None = None  # t, angle, offset, count
        self.residual: float | None = None
        self.predicted_rate: float | None = None
        self.observed_rate: float | None = None
        self.frozen = False
        self.inconsistent = False
        self.checked = 0

    def reset(self) -> None:
        """After a frame without lines or light: nothing to compare with."""
        self.previous = None
        self.frozen = False

    @staticmethod
    def _in_camera(v: Vec3, r_bc: tuple[Vec3, ...]) -> Vec3:
        return (sum(r_bc[i][0] * v[i] for i in range(3)), sum(r_bc[i][1] * v[i] for i in range(3)),
                sum(r_bc[i][2] * v[i] for i in range(3)))

    def _rotation_rate(self, alpha: float, omega: Vec3, k_b: Vec3, k_c: Vec3) -> float | None:
        s = sum(w * k for w, k in zip(omega, k_b))
        c = k_c[2]
        if c < self.min_obliquity:
            return None  # grazing: the image of the plane is not a rotation of it
        if math.hypot(k_c[0], k_c[1]) < 1e-6:
            return -s / c
        a1 = alpha - math.atan2(k_c[1], k_c[0]) - 0.5 * math.pi
        return -s * (c * c * math.cos(a1) ** 2 + math.sin(a1) ** 2) / c

    def _pivot(self, alpha: float, d: float, focal: float, k_c: Vec3) -> float | None:
        """u . V (px): how far along the line its vanishing point lies; inf when at infinity, None if too near."""
        m = (-math.sin(alpha), math.cos(alpha), -d / focal)
        lx, ly, lz = m[1] * k_c[2] - m[2] * k_c[1], m[2] * k_c[0] - m[0] * k_c[2], m[0] * k_c[1] - m[1] * k_c[0]
        along = math.cos(alpha) * lx + math.sin(alpha) * ly
        if abs(lz) * 1e6 <= abs(along):
            return math.inf
        uv = focal * along / lz
        return None if abs(uv) < self.min_vanishing * focal else uv

    def feed(self, t: float, count: int, dominant: float | None, offset: float | None, omega: Vec3 | None,
             speed: float | None, normal_body: Vec3, r_bc: tuple[Vec3, ...], focal_px: float | None) -> None:
        """One hull_edges sample: its line count, dominant angle (rad) and offset (px); the vehicle's angular
        rate (body, rad/s) and speed over ground (m/s) at t, when known; the plane normal (body) and the
        camera's mount and focal length."""
        prev = self.previous
        self.previous = None if dominant is None else (t, dominant, offset, count)
        self.frozen = False
        if prev is None or dominant is None or offset is None or prev[2] is None:
            return
        t0, a0, d0, n0 = prev
        dt = t - t0
        if not 0.0 < dt <= self.max_gap:
            return
        diff = dominant - a0
        k = round(diff / math.pi)
        da, dd = diff - k * math.pi, (-offset if k % 2 else offset) - d0  # folding by pi flips the offset
        moving = (omega is not None and math.sqrt(sum(w * w for w in omega)) >= self.moving_rate) or \
            (speed is not None and speed >= self.moving_speed)
        self.frozen = moving and count == n0 and abs(da) <= self.frozen_angle_rad and abs(dd) <= self.frozen_offset_px
        if omega is None:
            return
        k_c = self._in_camera(normal_body, r_bc)
        rate = self._rotation_rate(a0, omega, normal_body, k_c)
        if rate is None or abs(dd) > self.match_offset_px or abs(da - rate * dt) > self.match_gate + abs(rate) * dt:
            return  # grazing, or another line became the dominant one
        pivot = self._pivot(a0, d0, focal_px, k_c) if focal_px else math.inf
        if pivot is None:
            return
        predicted = rate * dt - (dd / pivot if math.isfinite(pivot) else 0.0)
        residual = da - predicted
        self.checked += 1
        self.residual, self.predicted_rate, self.observed_rate = residual / dt, predicted / dt, da / dt
        c = self.cusum
        c.k = (self.allowance + self.relative * abs(predicted / dt)) * dt
        self.inconsistent = _clipped(c, residual)

    def fraction(self) -> float:
        return min(1.0, max(self.cusum.high, self.cusum.low) / self.cusum.h)


class ObstacleCheck:
    """An obstacle ahead: the range (m) and time to collision (s) of ``obstacle`` representations.

    The condition of a level (warning, critical) holds when an echo is closer than ``range_m`` or its
    time to collision shorter than ``ttc_s``; once raised, it holds until both are beyond
    (1 + ``hysteresis``) times those (threshold hysteresis: a range hovering at the threshold does
    not toggle). A ping without an echo keeps the last echo's verdict for ``hold_s`` (one or two lost
    pings are not a clear sea); after that, with nothing ahead, the condition is false. The alarms'
    persistence does the rest: one echo from a fish is shorter than it.
    """

    def __init__(self, range_m: float, ttc_s: float, hysteresis: float, hold_s: float) -> None:
        self.range_m, self.ttc_s, self.hysteresis, self.hold_s = range_m, ttc_s, hysteresis, hold_s
        self.condition = False
        self.t_echo: float | None = None

    def feed(self, t: float, rng: float | None, ttc: float | None, raised: bool) -> bool:
        if rng is None:
            if self.t_echo is None or t - self.t_echo > self.hold_s:
                self.condition = False
            return self.condition
        self.t_echo = t
        scale = 1.0 + self.hysteresis if raised else 1.0
        self.condition = rng <= self.range_m * scale or (ttc is not None and ttc <= self.ttc_s * scale)
        return self.condition
