"""Judging an adversarial run: the diagnostic agent's alarms read from a recording's events and validity
changes, compared with the scenario's truth table (the rules are :mod:`adversarial`'s module doc); the
verdicts, and the verdicts of a --json file read back.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from adversarial_cases import Truth, drift_bound

if TYPE_CHECKING:
    from adversarial_cases import Scenario
    from adversarial_run import RunOutput

WARNING_OR_WORSE = frozenset({"warning", "error", "critical"})
ALARM_PREFIXES = ("sensor.", "camera.", "dvl.")

# The representation kinds each sensor's faults show in (what the judge accepts as blaming that sensor).
# Fused kinds name every sensor they fuse: blaming one of them for a fault of any is not a wrong blame.
KIND_SENSORS: dict[str, frozenset[str]] = {
    "depth": frozenset({"pressure"}),
    "attitude": frozenset({"imu"}),
    "heading": frozenset({"imu"}),
    "velocity": frozenset({"dvl"}),
    "altitude": frozenset({"sonar"}),
    "range": frozenset({"sonar"}),
    "odometry": frozenset({"encoders"}),
    "hull_attitude": frozenset({"imu", "sonar"}),
    "hull_edges": frozenset({"camera"}),
    "obstacle": frozenset({"sonar_forward"}),
    "navigation": frozenset({"imu", "dvl", "pressure", "encoders"}),
}
SENSOR_NAMES = ("pressure", "imu", "dvl", "sonar_forward", "sonar", "encoders", "camera", "battery", "leak",
                "internal_pressure", "ins")


@dataclass
class Alarm:
    t: float
    kind: str
    severity: str
    blamed: frozenset[str]
    what: str  # for people: the event's text, or the invalidated representation

    def as_dict(self) -> dict[str, Any]:
        return {"t": self.t, "kind": self.kind, "severity": self.severity, "blamed": sorted(self.blamed),
                "what": self.what}


def _sensors_of(name: str) -> set[str]:
    """The sensors a stream, subject or target names: 'sensor pressure', 'depth/depth-from-pressure',
    'depth/depth-from-pressure vs DVL heave', 'navigation/navigation-from-ins', 'camera coherence', 'dvl'."""
    name = name.strip()
    if not name:
        return set()
    if name.startswith("sensor "):
        return {name.split()[1]}
    head = name.split(" vs ", 1)[0].strip()
    if "/" in head:
        kind, source = head.split("/", 1)
        if kind == "navigation" and source.startswith("navigation-from-ins"):
            return {"ins"}
        return set(KIND_SENSORS.get(kind, ()))
    first = head.split()[0] if head.split() else ""
    if first in SENSOR_NAMES:
        return {first}
    return set(KIND_SENSORS.get(first, ()))


def blamed_by_event(ev: dict[str, Any]) -> frozenset[str]:
    data = ev.get("data") or {}
    out: set[str] = set()
    for target in data.get("targets") or ():
        if isinstance(target, str):
            out |= _sensors_of(target)
    for key in ("subject", "stream"):
        v = data.get(key)
        if isinstance(v, str):
            out |= _sensors_of(v)
    if not out:  # no structured name: the sensor names in the text
        text = ev.get("text", "")
        out = {s for s in SENSOR_NAMES if f"sensor {s}" in text or text.startswith(f"{s}:")}
    return frozenset(out)


def alarms_of(events: list[dict[str, Any]], validity: list[dict[str, Any]]) -> list[Alarm]:
    """The diagnostic agent's alarms: its warning-or-worse sensor events, and its invalidations not already
    announced by such an event at the same instant about the same representation."""
    out: list[Alarm] = []
    named: set[tuple[float, str]] = set()
    for ev in events:
        if ev.get("source") != "diagnostic" or ev.get("severity") not in WARNING_OR_WORSE:
            continue
        if not ev.get("kind", "").startswith(ALARM_PREFIXES):
            continue
        out.append(Alarm(float(ev["t"]), ev["kind"], ev["severity"], blamed_by_event(ev), ev.get("text", "")))
        for target in (ev.get("data") or {}).get("targets") or ():
            if isinstance(target, str):
                named.add((round(float(ev["t"]), 6), target.split("/", 1)[0]))
    for v in validity:
        if v.get("valid", True) or v.get("by") != "diagnostic":
            continue
        kind, source = v.get("kind", ""), v.get("source") or "*"
        if (round(float(v["t"]), 6), kind) in named:
            continue
        out.append(Alarm(float(v["t"]), "validity.invalidated", "warning",
                         frozenset(_sensors_of(f"{kind}/{source}")), f"{kind}/{source}: {v.get('reason', '')}"))
    out.sort(key=lambda a: a.t)
    return out


def rejections_of(events: list[dict[str, Any]]) -> list[Alarm]:
    """Info-level notes that a sample was rejected: the diagnostic's sensor.spike, the perception agents'
    perception.rejected (the depth filter) and sensor.implausible (blamed through the agent's sensor)."""
    agent_sensor = {"depth-from-pressure": "pressure", "altitude-from-sonar": "sonar", "velocity-from-dvl": "dvl",
                    "ahrs": "imu", "attitude-from-imu": "imu", "wheel-odometry": "encoders"}
    out = []
    for ev in events:
        kind = ev.get("kind", "")
        if kind == "sensor.spike" and ev.get("source") == "diagnostic":
            out.append(Alarm(float(ev["t"]), kind, ev.get("severity", "info"), blamed_by_event(ev), ev.get("text", "")))
        elif kind in ("perception.rejected", "sensor.implausible") and ev.get("source") in agent_sensor:
            out.append(Alarm(float(ev["t"]), kind, ev.get("severity", "info"),
                             frozenset({agent_sensor[ev["source"]]}), ev.get("text", "")))
    return out


def perception_warnings(events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Warnings of the perception agents themselves (e.g. sensor.implausible): not the diagnostic's alarms,
    but an operator sees them too."""
    return [e for e in events if e.get("source") != "diagnostic" and e.get("severity") in WARNING_OR_WORSE
            and e.get("kind", "").startswith(("sensor.", "perception."))]


@dataclass
class RowVerdict:
    sensor: str
    fault_class: str
    type: str
    channel: str | None
    magnitude: float
    start: float
    end: float | None
    detected: bool
    latency: float | None  # first alarm blaming this sensor - onset
    blame_right: bool | None  # None when not detected
    first_alarm: dict[str, Any] | None
    wrong: list[dict[str, Any]]  # alarms in the window blaming only healthy sensors
    bound: float | None  # the latency the README's table or the diagnostic goals ask for, when one does
    bound_source: str
    within_bound: bool | None
    lowered_at: float | None  # first trust < 0.5 of a stream the sensor produces (partial evidence)
    warned: bool = False  # for a spike: whether a warning (not only an info rejection) was raised
    masked: bool = False  # at the onset, a representation of the sensor was already invalid (an earlier alarm)


@dataclass
class Verdict:
    key: str
    vehicle: str
    manoeuvre: str
    fault_class: str
    seed: int
    until: float
    status: str
    error: str
    wall_s: float
    rows: list[RowVerdict]
    false_alarms: list[dict[str, Any]]
    perception_warnings: int
    explained: list[dict[str, Any]] = field(default_factory=list)  # alarms the plant's truth explains
    excuses: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    invalid_s: float | None = None  # s during which the diagnostic held some representation invalid


# bounds from the README's latency table (missions/diagnostics-*.yaml) and the diagnostic goals
README_BOUNDS = {("stuck", "pressure"): 2.0, ("dropout", "pressure"): 1.0, ("dropout", "imu"): 0.75,
                 ("dropout", "dvl"): 1.5}


def bound_of(row: Truth, vehicle: str | None = None) -> tuple[float | None, str]:
    b = README_BOUNDS.get((row.type if row.fault_class != "intermittent" else "", row.sensor))
    if b is not None:
        return b, "README"
    d = drift_bound(row)
    if d is not None and vehicle != "searazor":  # the goal is for the vehicles with a DVL
        return d, "goal: before 1 m of error"
    if row.sensor == "imu" and row.type == "bias" and abs(row.magnitude) >= 0.02:
        return 30.0, "goal: IMU bias within 30 s"
    return None, ""


def judge(truth: list[Truth], events: list[dict[str, Any]], validity: list[dict[str, Any]], until: float,
          grace: float = 2.5, excuses: dict[str, list[tuple[float, float]]] | None = None,
          vehicle: str | None = None) -> tuple[list[RowVerdict], list[dict[str, Any]], list[dict[str, Any]]]:
    """Compare the diagnostic's alarms with the truth table: one verdict per row, the false alarms, and the
    alarms the plant explains (``excuses``: a healthy sensor really beyond its range, the Searazor's odometry
    really wrong while a wheel slips); these are neither false alarms nor wrong blame, and are listed apart."""
    alarms = alarms_of(events, validity)
    excuses = excuses or {}

    def excused(a: Alarm) -> bool:
        return bool(a.blamed) and all(any(s0 - 1.0 <= a.t <= s1 + 2.0 * grace for s0, s1 in excuses.get(s, ()))
                                      for s in a.blamed)

    explained = [a for a in alarms if excused(a)]
    notes = rejections_of(events)

    def faulty_at(t: float) -> set[str]:
        return {r.sensor for r in truth if r.start <= t <= r.window_end(until) + grace}

    verdicts = []
    for row in truth:
        t0, t1 = row.start, row.window_end(until) + grace
        inside = [a for a in alarms if t0 <= a.t <= t1]
        if row.fault_class == "spike":
            inside_all = sorted(inside + [n for n in notes if t0 <= n.t <= t1], key=lambda a: a.t)
        else:
            inside_all = inside
        mine = [a for a in inside_all if row.sensor in a.blamed]
        wrong = [a for a in inside if not (a.blamed & faulty_at(a.t)) and a not in explained]
        # what this fault raised: alarms naming its sensor, or naming only healthy ones (a wrong attribution);
        # not those about the other faulty sensor of a double fault, nor those the plant explains
        relevant = [a for a in inside_all if row.sensor in a.blamed or a in wrong]
        detected = bool(relevant)
        latency = mine[0].t - row.start if mine else None
        blame_right = (bool(mine) and not wrong) if detected else None
        bound, source = bound_of(row, vehicle)
        within = None if bound is None else (latency is not None and latency <= bound)
        lowered = _lowered(events, row)
        masked = _invalid_at(validity, row.sensor, row.start)
        verdicts.append(RowVerdict(
            row.sensor, row.fault_class, row.type, row.channel, row.magnitude, row.start, row.end, detected,
            latency, blame_right, relevant[0].as_dict() if relevant else None, [a.as_dict() for a in wrong],
            bound, source, within, lowered, warned=any(a.severity in WARNING_OR_WORSE for a in mine), masked=masked))
    unexplained = [a for a in alarms if not (a.blamed & faulty_at(a.t))]
    false = [a.as_dict() for a in unexplained if a not in explained]
    return verdicts, false, [a.as_dict() for a in explained if a in unexplained]


def _invalid_at(validity: list[dict[str, Any]], sensor: str, t: float) -> bool:
    """Whether the diagnostic agent held a representation of ``sensor`` invalid at ``t`` (a fault that starts
    then raises no new alarm: it is masked, not missed)."""
    state: dict[tuple[str, str], bool] = {}
    for v in validity:
        if v["t"] > t:
            break
        if v.get("by") == "diagnostic":
            state[(v.get("kind", ""), v.get("source") or "*")] = bool(v.get("valid", True))
    return any(not ok and sensor in _sensors_of(f"{k}/{src}") for (k, src), ok in state.items())


def _lowered(events: list[dict[str, Any]], row: Truth) -> float | None:
    for ev in events:
        if ev.get("kind") != "diagnostic.trust" or ev["t"] < row.start:
            continue
        data = ev.get("data") or {}
        if row.sensor in _sensors_of(str(data.get("stream", ""))) and (data.get("trust") or 1.0) < 0.5:
            return float(ev["t"])
    return None


def judge_run(scn: Scenario, out: RunOutput, grace: float = 2.5) -> Verdict:
    until = out.sim_time if math.isfinite(out.sim_time) else scn.until
    rows, false, explained = judge(scn.truth, out.events, out.validity, until, grace, out.excuses, scn.vehicle)
    return Verdict(scn.key, scn.vehicle, scn.manoeuvre, scn.fault_class, scn.seed, until, out.status, out.error,
                   out.wall_s, rows, false, len(perception_warnings(out.events)), explained, out.excuses,
                   invalid_time(out.validity, until))


def invalid_time(validity: list[dict[str, Any]], until: float) -> float:
    """The time (s) during which the diagnostic agent held at least one representation invalid."""
    state: dict[tuple[str, str], bool] = {}
    since: float | None = None
    total = 0.0
    for v in validity:
        if v.get("by") != "diagnostic":
            continue
        state[(v.get("kind", ""), v.get("source") or "*")] = bool(v.get("valid", True))
        bad = not all(state.values())
        if bad and since is None:
            since = float(v["t"])
        elif not bad and since is not None:
            total += float(v["t"]) - since
            since = None
    if since is not None:
        total += max(0.0, until - since)
    return total


def load_verdicts(path: Path) -> list[Verdict]:
    """The verdicts of a --json file, with each row's bound computed again (as ``judge`` does today)."""
    verdicts = []
    for d in json.loads(path.read_text())["verdicts"]:
        rows = []
        for r in d["rows"]:
            row = RowVerdict(**r)
            if row.detected and row.latency is None and not row.wrong:  # raised only by alarms that are not this
                row.detected, row.blame_right = False, None  # fault's (files written before judge() said so)
            truth = Truth(row.sensor, row.fault_class, row.type, row.start, row.end, row.magnitude, row.channel)
            row.bound, row.bound_source = bound_of(truth, d["vehicle"])
            row.within_bound = None if row.bound is None else (row.latency is not None and row.latency <= row.bound)
            rows.append(row)
        d = dict(d, rows=rows, excuses={k: [tuple(x) for x in v] for k, v in d.get("excuses", {}).items()})
        verdicts.append(Verdict(**d))
    return verdicts
