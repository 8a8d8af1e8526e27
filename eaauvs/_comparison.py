"""Comparing a replay's outputs with a recording's, key by key (for :mod:`eaauvs._replay`).

Which messages are compared is decided per message by who published it (:class:`Scope`): the vehicle's
samples, truth and events are inputs, as are (when fed) the representations of recorded agents a replay
does not run; what a participant the replay does not run published is left out; everything else the
vehicle's process published is an output. On each key the messages of one instant are paired in order, and
a pair differs when its JSON does, wall-clock costs aside.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._clock import NS_PER_S, to_ns
from ._recording import iter_messages, summarize

__all__ = ["Comparison", "KeyDifference", "Scope", "compare_recordings", "WALL_FIELDS"]

WALL_FIELDS = frozenset({"step_wall_mean_s", "wall_mean_s", "wall_max_s"})  # wall-clock costs: never outputs
VEHICLE_CATEGORIES = frozenset({"sensor", "truth"})
REP_CATEGORIES = frozenset({"rep", "validity"})


@dataclass(frozen=True)
class Scope:
    """Which recorded messages are inputs (fed to the agents) and which are outputs (compared)."""

    root: str  # eaauvs/<vehicle>
    vehicle: str
    replayed: frozenset[str]  # the agents the replay runs
    absent: frozenset[str]  # the recording's participants the replay does not run (the vehicle among them)
    with_reps: bool

    def relative(self, topic: str) -> str | None:
        prefix = self.root + "/"
        return topic[len(prefix):] if topic.startswith(prefix) else (None if topic != self.root else "")

    def owner(self, rel: str, payload: Any) -> str | None:
        """The participant that published a message: the vehicle for samples and truth, else the payload's
        ``source`` or ``by``, else the name a key ends with (``rep/<kind>/<name>``, ``health/<name>``,
        ``process/<name>``); None when nothing says."""
        category, _, rest = rel.partition("/")
        if category in VEHICLE_CATEGORIES:
            return self.vehicle
        if isinstance(payload, dict):
            for name in ("source", "by"):
                value = payload.get(name)
                if isinstance(value, str) and value:
                    return value
        if category == "rep" and rest.count("/") >= 1:
            return rest.rsplit("/", 1)[1]
        if category in ("health", "process") and rest:
            return rest
        return None

    def needs_payload(self, rel: str) -> bool:
        return rel.partition("/")[0] not in VEHICLE_CATEGORIES

    def fed(self, rel: str, payload: Any) -> bool:
        owner = self.owner(rel, payload)
        if owner == self.vehicle:
            return True
        return self.with_reps and rel.partition("/")[0] in REP_CATEGORIES and owner not in self.replayed

    def compared(self, rel: str, payload: Any) -> bool:
        return not self.fed(rel, payload) and self.owner(rel, payload) not in self.absent


@dataclass(frozen=True)
class KeyDifference:
    """Where one key's new outputs differ from the recorded ones.

    ``count`` messages differ: paired messages (same key, same time, same rank at that time) whose payloads
    differ, and messages on one side only. ``max_abs`` is the largest absolute difference between numeric
    fields of paired messages (None when no numeric field differs), at ``field`` (e.g. ``value.depth``).
    """

    key: str
    first_t: float  # s
    count: int
    recorded: int
    replayed: int
    max_abs: float | None
    field: str | None
    first_field: str | None  # the first field that differs in the first differing pair; None: a missing message

    def sentence(self, root: str = "") -> str:
        key = self.key[len(root) + 1:] if root and self.key.startswith(root + "/") else self.key
        what = f"{self.count} of {max(self.recorded, self.replayed)} messages differ"
        if self.recorded != self.replayed:
            what += f" ({self.recorded} recorded, {self.replayed} replayed)"
        text = f"{key}: {what}, the first at t = {self.first_t:.3f} s"
        if self.first_field:
            text += f" (in {self.first_field})"
        if self.max_abs is not None:
            text += f"; largest numeric difference {self.max_abs:.6g} in {self.field}"
        return text


@dataclass(frozen=True)
class Comparison:
    """The per-key comparison of a replay's outputs with the recorded ones, up to ``until``."""

    root: str
    keys: list[str]  # compared
    differences: list[KeyDifference]
    skipped: list[str] = field(default_factory=list)  # keys not compared, each with why
    until: float = 0.0  # s
    inclusive: bool = True  # whether messages at ``until`` itself were compared

    @property
    def identical(self) -> bool:
        return not self.differences

    def difference(self, key: str) -> KeyDifference | None:
        """The difference on ``key`` (full, or relative to the vehicle), or None if it is identical."""
        full = key if key.startswith("eaauvs/") else f"{self.root}/{key}"
        return next((d for d in self.differences if d.key == full), None)

    def format(self) -> str:
        upto = f"{'up to' if self.inclusive else 'before'} t = {self.until:.3f} s"
        if self.identical:
            lines = [f"compared {len(self.keys)} keys {upto}: identical"]
        else:
            n = len(self.differences)
            lines = [f"compared {len(self.keys)} keys {upto}: {n} differ{'s' if n == 1 else ''}"]
            lines += [f"  {d.sentence(self.root)}" for d in self.differences]
        lines += [f"  not compared: {s}" for s in self.skipped]
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        return {"identical": self.identical, "keys": self.keys, "until_s": self.until, "inclusive": self.inclusive,
                "skipped": self.skipped,
                "differences": [{"key": d.key, "first_t_s": d.first_t, "count": d.count, "recorded": d.recorded,
                                 "replayed": d.replayed, "max_abs_diff": d.max_abs, "field": d.field,
                                 "first_field": d.first_field} for d in self.differences]}


_Msg = tuple[int, bytes, Any]  # log time (ns), payload, decoded JSON (None for a sample not decoded)


def _outputs(path: Path, scope: Scope, end_ns: int, inclusive: bool) -> dict[str, list[_Msg]]:
    out: dict[str, list[_Msg]] = {}
    for m in iter_messages(path):
        if m.origin or m.log_time_ns > end_ns or (not inclusive and m.log_time_ns == end_ns):
            continue
        rel = scope.relative(m.topic)
        if rel is None or not scope.needs_payload(rel):
            continue
        try:
            payload = json.loads(m.data)
        except ValueError:
            payload = None
        if scope.compared(rel, payload):
            out.setdefault(m.topic, []).append((m.log_time_ns, m.data, payload))
    return out


def _leaves(value: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, f"{path}.{k}" if path else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, value


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _pair(a: _Msg, b: _Msg) -> tuple[bool, str | None, float | None, str | None]:
    """Whether two messages differ; the first field that does; the largest numeric difference and its field."""
    if a[1] == b[1]:
        return False, None, None, None
    pa, pb = a[2], b[2]
    if isinstance(pa, dict) and isinstance(pb, dict):
        pa = {k: v for k, v in pa.items() if k not in WALL_FIELDS}
        pb = {k: v for k, v in pb.items() if k not in WALL_FIELDS}
        if json.dumps(pa, sort_keys=True) == json.dumps(pb, sort_keys=True):
            return False, None, None, None
    la, lb = dict(_leaves(pa)), dict(_leaves(pb))
    first = next((p for p in la if p not in lb or json.dumps(la[p]) != json.dumps(lb[p])),
                 next((p for p in lb if p not in la), None))
    largest: float | None = None
    where = None
    for p, x in la.items():
        y = lb.get(p)
        if not (_number(x) and _number(y)) or x == y:
            continue
        d = abs(float(y) - float(x))
        if math.isnan(d):
            d = 0.0 if (math.isnan(float(x)) and math.isnan(float(y))) else math.inf
        if d > 0 and (largest is None or d > largest):
            largest, where = d, p
    return True, first or None, largest, where


def _compare_key(key: str, rec: list[_Msg], new: list[_Msg]) -> KeyDifference | None:
    count = 0
    first_t: int | None = None
    first_field: str | None = None
    largest: float | None = None
    where: str | None = None
    i = j = 0
    while i < len(rec) or j < len(new):
        t = min(rec[i][0] if i < len(rec) else math.inf, new[j][0] if j < len(new) else math.inf)
        i2, j2 = i, j
        while i2 < len(rec) and rec[i2][0] == t:
            i2 += 1
        while j2 < len(new) and new[j2][0] == t:
            j2 += 1
        a, b = rec[i:i2], new[j:j2]
        for k in range(max(len(a), len(b))):
            if k < len(a) and k < len(b):
                differs, fld, d, at = _pair(a[k], b[k])
            else:
                differs, fld, d, at = True, None, None, None
            if not differs:
                continue
            count += 1
            if first_t is None:
                first_t, first_field = int(t), fld
            if d is not None and (largest is None or d > largest):
                largest, where = d, at
        i, j = i2, j2
    if not count:
        return None
    assert first_t is not None
    return KeyDifference(key, first_t / NS_PER_S, count, len(rec), len(new), largest, where, first_field)


def compare_recordings(recorded: Path | str, replayed: Path | str, *, vehicle: str, agents: Iterable[str],
                       participants: Iterable[str] | None = None, with_reps: bool = False,
                       until: float | None = None, inclusive: bool = True) -> Comparison:
    """Compare, per key, what ``agents`` published in ``replayed`` with what was recorded in ``recorded``.

    Compared are the vehicle's own messages that no absent participant published: ``participants`` are
    the recording's (by default, every name with a ``health/<name>`` key), and those not in ``agents`` are
    absent, the vehicle always. The inputs (samples, truth, the vehicle's events; with ``with_reps`` the
    absent agents' representations) are not compared, nor wall-clock costs (``step_wall_mean_s``,
    ``wall_mean_s``, ``wall_max_s``). ``until`` (s; default: the end of ``recorded``) bounds the window,
    messages at ``until`` itself only if ``inclusive``.
    """
    recorded, replayed = Path(recorded), Path(replayed)
    root = f"eaauvs/{vehicle}"
    summary = summarize(recorded)
    summarize(replayed)
    if participants is None:
        participants = {c.topic.rsplit("/", 1)[1] for c in summary.channels
                        if not c.origin and c.topic.startswith(f"{root}/health/")}
    agents = frozenset(agents) - {vehicle}
    absent = frozenset(participants) - agents | {vehicle}
    scope = Scope(root, vehicle, agents, absent, with_reps)
    end_ns = to_ns(until) if until is not None else summary.end_ns
    old = _outputs(recorded, scope, end_ns, inclusive)
    new = _outputs(replayed, scope, end_ns, inclusive)
    partial = bool(absent - {vehicle})
    keys, skipped, differences = [], [], []
    for key in sorted(old.keys() | new.keys()):
        if partial and key not in new and all(scope.owner(scope.relative(key) or "", p) is None
                                              for _, _, p in old[key]):
            skipped.append(f"{key[len(root) + 1:]}: only in the recording, published by an agent the replay "
                           "does not run, or by one that no longer publishes it (its messages do not say which)")
            continue
        keys.append(key)
        d = _compare_key(key, old.get(key, []), new.get(key, []))
        if d is not None:
            differences.append(d)
    differences.sort(key=lambda d: (d.first_t, d.key))
    return Comparison(root, keys, differences, skipped, end_ns / NS_PER_S, inclusive)
