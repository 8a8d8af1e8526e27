"""What the console knows of each vehicle, fed the same way live (Zenoh) and in replay (a recording).

One :class:`VehicleState` per vehicle keeps the latest of each stream the page shows (telemetry, truth,
representations, health, the decision, the safety state, the authority, the camera frame) and bounded,
append-only histories (plot samples, the track, events, replies, reached waypoints). Every history item
has a sequence number and every "latest" field a version, so each page connection receives only what
changed since its last frame (:class:`Cursor`).

:func:`route` maps a key to the model that decodes it; :meth:`VehicleState.ingest` takes the decoded
message. Plot and track samples are kept at most every :data:`SAMPLE_DT_S` of the vehicle's clock, the
same decimation live and in replay, so a replayed run draws what the live one drew.
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

from .._messages import Decision, Event, Health, Message, OperatorReply, Representation, SafetyState, Truth
from ..operator_messages import AuthorityState, CameraImage, PlanChart, Telemetry

__all__ = ["route", "VehicleState", "Cursor", "vehicle_of", "SAMPLE_DT_S", "HISTORY", "SUBSCRIBED"]

SAMPLE_DT_S = 0.1  # s of vehicle time between two kept plot/track samples of one series
HISTORY = {"est": 12000, "truth": 12000, "events": 2000, "replies": 500, "waypoints": 500}
VALUE_CHARS = 400  # a representation's value is shown when its JSON is at most this long
QUIET_COMMANDS = frozenset({"axes", "heartbeat"})  # sent many times a second: not in the command log

#: What the console subscribes to under ``eaauvs/<vehicle>/``.
SUBSCRIBED = ("telemetry/**", "rep/**", "event/**", "health/**", "behaviour/decision", "safety/state", "truth",
              "operator/reply")


def vehicle_of(key: str) -> str:
    parts = key.split("/")
    return parts[1] if len(parts) > 2 and parts[0] == "eaauvs" else ""


def route(key: str) -> tuple[str, type[Message]] | None:
    """``(what, model)`` for a key the console shows, else None."""
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != "eaauvs":
        return None
    cat, rest = parts[2], parts[3:]
    if cat == "telemetry":
        if not rest:
            return "telemetry", Telemetry
        if rest == ["camera"]:
            return "camera", CameraImage
        if rest == ["authority"]:
            return "authority", AuthorityState
        if rest == ["chart"]:
            return "chart", PlanChart
        if rest == ["decision"]:  # the latest decision again, once a second, for a console that joins late
            return "decision", Decision
        return None
    if cat == "rep" and len(rest) == 2:
        return "rep", Representation
    if cat == "event" and rest:
        return "event", Event
    if cat == "health" and len(rest) == 1:
        return "health", Health
    if cat == "behaviour" and rest == ["decision"]:
        return "decision", Decision
    if cat == "safety" and rest == ["state"]:
        return "safety", SafetyState
    if cat == "truth" and not rest:
        return "truth", Truth
    if cat == "operator" and rest == ["reply"]:
        return "reply", OperatorReply
    return None


def _finite(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None


def _r(x: float | None, nd: int = 4) -> float | None:
    return None if x is None else round(x, nd)


class _History:
    """An append-only, bounded list whose items carry increasing sequence numbers."""

    def __init__(self, maxlen: int) -> None:
        self.items: deque[tuple[int, Any]] = deque(maxlen=maxlen)
        self.seq = 0

    def append(self, item: Any) -> None:
        self.seq += 1
        self.items.append((self.seq, item))

    def since(self, seq: int) -> list[Any]:
        if seq >= self.seq:
            return []
        n = min(self.seq - seq, len(self.items))
        return [item for _, item in list(self.items)[-n:]]

    def last(self) -> Any:
        return self.items[-1][1] if self.items else None


@dataclass
class Cursor:
    """What one page has been sent of one vehicle."""

    seqs: dict[str, int] = field(default_factory=dict)
    versions: dict[str, int] = field(default_factory=dict)


class VehicleState:
    """One vehicle as the console sees it. ``now`` is the console's clock (monotonic live, the replay's
    position in replay), used for the age of the last message (the link)."""

    LATEST = ("telemetry", "truth", "reps", "health", "decision", "safety", "authority", "camera", "vehicle_type",
              "chart")

    def __init__(self, name: str, now: Callable[[], float]) -> None:
        self.name = name
        self._now = now
        self.last_rx: float | None = None
        self.t: float | None = None  # the vehicle's latest mission time
        self.latest: dict[str, Any] = {"reps": {}, "health": {}, "vehicle_type": ""}
        self.versions: dict[str, int] = {k: 0 for k in self.LATEST}
        self.hist = {k: _History(n) for k, n in HISTORY.items()}
        self._last_sample_t: dict[str, int] = {}  # series -> the last slot kept
        self.counts: dict[str, int] = {}

    # -- ingestion ---------------------------------------------------------------------------------

    def _set(self, what: str, value: Any) -> None:
        self.latest[what] = value
        self.versions[what] += 1

    def ingest(self, what: str, key: str, msg: Message, at: float | None = None) -> None:
        """One decoded message; ``at``: when it arrived on the console's clock (default: now)."""
        self.last_rx = self._now() if at is None else at
        self.counts[what] = self.counts.get(what, 0) + 1
        t = getattr(msg, "t", None)
        if isinstance(msg, Representation):
            t = msg.stamp
        if isinstance(t, (int, float)):
            self.t = t if self.t is None else max(self.t, t)
        getattr(self, f"_on_{what}")(key, msg)

    def _on_telemetry(self, key: str, m: Telemetry) -> None:
        d = m.model_dump(mode="json")
        self._set("telemetry", d)
        if m.vehicle_type and m.vehicle_type != self.latest["vehicle_type"]:
            self._set("vehicle_type", m.vehicle_type)
        pos, att = m.position, m.attitude
        speed = m.speed
        if speed is None and m.velocity is not None:
            speed = math.hypot(m.velocity[0], m.velocity[1])
        depth = m.depth if m.depth is not None else (pos[2] if pos is not None else None)
        self._sample("est", m.t, pos, att, depth, speed)

    def _on_chart(self, key: str, m: PlanChart) -> None:
        d = m.model_dump(mode="json", exclude={"t"})
        if d != self.latest.get("chart"):  # the same chart again every few seconds: sent to pages once
            self._set("chart", d)

    def _on_truth(self, key: str, m: Truth) -> None:
        self._set("truth", {"t": m.t, "eta": list(m.eta), "nu": list(m.nu)})
        eta, nu = m.eta, m.nu
        self._sample("truth", m.t, eta[:3], eta[3:], eta[2], math.hypot(nu[0], nu[1]))

    def _sample(self, series: str, t: float, pos: Any, att: Any, depth: float | None, speed: float | None) -> None:
        # one sample per SAMPLE_DT_S slot: a wall-clock stream's times jitter about the period, and skipping
        # every sample closer than the period to the last one kept dropped a third of them
        slot = math.floor(t / SAMPLE_DT_S + 0.5)
        last = self._last_sample_t.get(series)
        if last is not None and slot == last:
            return
        self._last_sample_t[series] = slot
        deg = 180.0 / math.pi
        item = {
            "t": round(t, 4),
            "n": _r(_finite(pos[0])) if pos is not None else None,
            "e": _r(_finite(pos[1])) if pos is not None else None,
            "d": _r(_finite(depth)),
            "roll": _r(_finite(att[0] * deg), 3) if att is not None else None,
            "pitch": _r(_finite(att[1] * deg), 3) if att is not None else None,
            "yaw": _r(_finite(att[2] * deg), 3) if att is not None else None,
            "u": _r(_finite(speed)),
        }
        self.hist[series].append(item)

    def _on_rep(self, key: str, m: Representation) -> None:
        value = m.value
        text = json.dumps(value, separators=(",", ":"), default=str)
        shown: Any = value if len(text) <= VALUE_CHARS else {"fields": sorted(value)[:12]}
        reps = dict(self.latest["reps"])
        reps[f"{m.kind}/{m.source}"] = {"kind": m.kind, "source": m.source, "stamp": m.stamp,
                                        "confidence": m.confidence, "valid": m.valid, "reason": m.reason,
                                        "value": shown}
        self._set("reps", reps)

    def _on_event(self, key: str, m: Event) -> None:
        self.hist["events"].append(m.model_dump(mode="json"))
        if m.kind == "behaviour.waypoint":
            n, e = _finite(m.data.get("north")), _finite(m.data.get("east"))
            if n is not None and e is not None:
                self.hist["waypoints"].append({"t": m.t, "n": n, "e": e})

    def _on_health(self, key: str, m: Health) -> None:
        health = dict(self.latest["health"])
        health[m.agent] = m.model_dump(mode="json")
        self._set("health", health)

    def _on_decision(self, key: str, m: Decision) -> None:
        self._set("decision", m.model_dump(mode="json"))

    def _on_safety(self, key: str, m: SafetyState) -> None:
        self._set("safety", m.model_dump(mode="json"))

    def _on_authority(self, key: str, m: AuthorityState) -> None:
        self._set("authority", m.model_dump(mode="json"))

    def _on_camera(self, key: str, m: CameraImage) -> None:
        self._set("camera", m.model_dump(mode="json"))

    def _on_reply(self, key: str, m: OperatorReply) -> None:
        if m.accepted and m.command in QUIET_COMMANDS:  # 25 a second while teleoperating: counted, not listed
            return
        self.add_reply({**m.model_dump(mode="json"), "origin": "vehicle"})

    def add_reply(self, reply: dict[str, Any]) -> None:
        """A reply to show in the command log: the vehicle's, or the console's own (not sent, no answer)."""
        self.hist["replies"].append(reply)

    # -- frames ------------------------------------------------------------------------------------

    def age_s(self) -> float | None:
        return None if self.last_rx is None else max(0.0, self._now() - self.last_rx)

    def delta(self, cursor: Cursor) -> dict[str, Any]:
        """What changed since ``cursor`` (and advance it): the page's per-vehicle part of a frame."""
        out: dict[str, Any] = {"age_s": self.age_s(), "t": self.t}
        for what in self.LATEST:
            v = self.versions[what]
            if cursor.versions.get(what) != v:
                cursor.versions[what] = v
                out[what] = self.latest.get(what)
        for name, h in self.hist.items():
            seq = cursor.seqs.get(name, 0)
            if seq > h.seq:  # the history was reset under this page (replay seek)
                seq = 0
            items = h.since(seq)
            cursor.seqs[name] = h.seq
            if items:
                out.setdefault("append", {})[name] = items
        return out

    def series(self, name: str) -> Iterator[dict[str, Any]]:
        return (item for _, item in self.hist[name].items)
