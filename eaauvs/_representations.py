"""The representation database: what this process knows of the world.

Each process keeps a replica fed from ``eaauvs/<vehicle>/rep/**`` (the
representations) and ``eaauvs/<vehicle>/validity`` (invalidations and
restorations). Streams are keyed by (kind, source); each keeps a bounded
history, and the number of streams is bounded too, so memory stays bounded
over long missions.

A write older than what is stored for its stream (by stamp, then sequence
number) is ignored and counted. Validity is the producer's own verdict AND
the absence of a matching invalidation; queries see the effective validity.
"""

from __future__ import annotations

import math
from collections import OrderedDict, deque
from dataclasses import dataclass
from typing import Any, Callable, Iterable

from ._bus import Bus, Subscription
from ._clock import Clock
from ._mailbox import Mailbox
from ._messages import Representation, Validity

__all__ = ["RepresentationDB", "RepStats"]


@dataclass
class RepStats:
    written: int = 0
    stale_ignored: int = 0
    evicted_streams: int = 0


class _Stream:
    __slots__ = ("latest", "history")

    def __init__(self, history: int) -> None:
        self.latest: Representation | None = None
        self.history: deque[Representation] = deque(maxlen=history)


class RepresentationDB:
    """A replica of the representations of one vehicle.

    ``half_life`` (s) sets how fast freshness decays in :meth:`best`:
    score = confidence * 0.5 ** (age / half_life).
    """

    def __init__(
        self,
        bus: Bus,
        clock: Clock,
        vehicle_root: str,
        *,
        history: int = 256,
        max_streams: int = 1024,
        half_life: float = 1.0,
    ) -> None:
        self.bus = bus
        self.clock = clock
        self.root = vehicle_root
        self.history = history
        self.max_streams = max_streams
        self.half_life = half_life
        self.stats = RepStats()
        self._streams: OrderedDict[tuple[str, str], _Stream] = OrderedDict()
        self._by_kind: dict[str, dict[str, _Stream]] = {}
        self._rules: dict[tuple[str | None, str | None], Validity] = {}
        self._watchers: list[tuple[str | None, Mailbox[Representation]]] = []
        self._subs: list[Subscription[object]] = [
            bus.subscribe(f"{vehicle_root}/rep/**", Representation, owner="repdb", callback=self._on_rep),
            bus.subscribe(f"{vehicle_root}/validity", Validity, owner="repdb", callback=self._on_validity),
        ]

    # -- writes (from the bus) --------------------------------------------

    def _on_rep(self, key: str, rep: Representation) -> None:
        ident = (rep.kind, rep.source)
        stream = self._streams.get(ident)
        if stream is None:
            stream = self._new_stream(ident)
        else:
            last = stream.latest
            # (stamp, seq) <= (last.stamp, last.seq), without building the tuples (stamps are finite)
            if last is not None and (rep.stamp < last.stamp or (rep.stamp == last.stamp and rep.seq <= last.seq)):
                self.stats.stale_ignored += 1
                return
            self._streams.move_to_end(ident)
        stream.latest = rep
        stream.history.append(rep)
        self.stats.written += 1
        if self._watchers:
            for kind, mailbox in self._watchers:
                if kind is None or kind == rep.kind:
                    mailbox.put(self._effective(rep))

    def _new_stream(self, ident: tuple[str, str]) -> _Stream:
        if len(self._streams) >= self.max_streams:
            (old_kind, old_source), _ = self._streams.popitem(last=False)
            self._by_kind[old_kind].pop(old_source, None)
            self.stats.evicted_streams += 1
        stream = self._streams[ident] = _Stream(self.history)
        self._by_kind.setdefault(ident[0], {})[ident[1]] = stream
        return stream

    def _on_validity(self, key: str, change: Validity) -> None:
        ident = (change.kind, change.source)
        if change.valid:
            self._rules.pop(ident, None)
        else:
            self._rules[ident] = change

    # -- validity ---------------------------------------------------------

    def rule_for(self, kind: str, source: str) -> Validity | None:
        """The invalidation that applies to (kind, source), if any."""
        if not self._rules:
            return None
        rules = self._rules
        return rules.get((kind, source)) or rules.get((kind, None)) or rules.get((None, source))

    def _effective(self, rep: Representation) -> Representation:
        rule = self.rule_for(rep.kind, rep.source)
        if rule is None:
            return rep
        return rep.model_copy(update={"valid": False, "reason": rule.reason})

    def is_valid(self, rep: Representation) -> bool:
        return rep.valid and self.rule_for(rep.kind, rep.source) is None

    # -- queries ----------------------------------------------------------

    def kinds(self) -> list[str]:
        return sorted(k for k, s in self._by_kind.items() if s)

    def sources(self, kind: str) -> list[str]:
        return sorted(self._by_kind.get(kind, {}))

    def latest(self, kind: str, source: str | None = None, *, valid_only: bool = False) -> Representation | None:
        """The most recent representation of ``kind`` (from ``source``, if given)."""
        best: Representation | None = None
        for rep in self._latest_each(kind, source):
            if valid_only and not self.is_valid(rep):
                continue
            if best is None or (rep.stamp, rep.seq) > (best.stamp, best.seq):
                best = rep
        return None if best is None else self._effective(best)

    def best(self, kind: str, *, max_age: float | None = None) -> Representation | None:
        """The valid representation of ``kind`` with the highest confidence x freshness."""
        streams = self._by_kind.get(kind)
        if not streams:
            return None
        now = self.clock.now()
        rules = self._rules
        if len(streams) == 1:  # one source: it is the best if it qualifies (its score needs no computing)
            for stream in streams.values():
                rep = stream.latest
                if rep is None or not rep.valid or (rules and self.rule_for(rep.kind, rep.source) is not None):
                    return None
                if max_age is not None and (now - rep.stamp if now > rep.stamp else 0.0) > max_age:
                    return None
                return rep
        half_life = self.half_life
        chosen: Representation | None = None
        chosen_score = -1.0
        for stream in streams.values():  # what _latest_each and is_valid do, inline: this runs per sample
            rep = stream.latest
            if rep is None or not rep.valid or (rules and self.rule_for(rep.kind, rep.source) is not None):
                continue
            age = max(0.0, now - rep.stamp)
            if max_age is not None and age > max_age:
                continue
            score = rep.confidence * math.pow(0.5, age / half_life)
            if score > chosen_score:
                chosen, chosen_score = rep, score
        return chosen

    def score(self, rep: Representation) -> float:
        """Confidence x freshness x validity, the quantity :meth:`best` maximises."""
        if not self.is_valid(rep):
            return 0.0
        age = max(0.0, self.clock.now() - rep.stamp)
        return rep.confidence * math.pow(0.5, age / self.half_life)

    def window(self, kind: str, t0: float, t1: float, source: str | None = None) -> list[Representation]:
        """History of ``kind`` with t0 <= stamp <= t1, oldest first (bounded by ``history``)."""
        streams = self._by_kind.get(kind, {})
        picked = [streams[source]] if source is not None and source in streams else (
            [] if source is not None else list(streams.values()))
        out: list[Representation] = []
        for s in picked:
            # a stream's history is in stamp order (older writes are refused): walk back from the newest
            # and stop below t0, rather than test all of it; same elements, same order
            part = []
            for r in reversed(s.history):
                if r.stamp < t0:
                    break
                if r.stamp <= t1:
                    part.append(self._effective(r))
            part.reverse()
            out += part
        out.sort(key=lambda r: (r.stamp, r.source, r.seq))
        return out

    def bracket(self, kind: str, t: float, t0: float, t1: float, read: Callable[[Any], float | None]
                ) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
        """The (stamp, value) of the valid representations of ``kind`` just before and just after ``t``.

        Among those with t0 <= stamp <= t1 whose ``read(value)`` is a number: the last with stamp <= t and
        the first with stamp > t, in the order of :meth:`window` (stamp, source, seq). The same two
        :meth:`window` would give, found by walking each stream back from its newest only as far as t.
        """
        before: tuple[tuple[float, str, int], float] | None = None
        after: tuple[tuple[float, str, int], float] | None = None
        rules = self._rules
        for source, stream in self._by_kind.get(kind, {}).items():
            for r in reversed(stream.history):
                stamp = r.stamp
                if stamp > t1:
                    continue
                if stamp < t0:
                    break
                if not r.valid or (rules and self.rule_for(r.kind, r.source) is not None):
                    continue
                v = read(r.value)
                if v is None:
                    continue
                key = (stamp, source, r.seq)
                if stamp <= t:
                    if before is None or key > before[0]:
                        before = (key, v)
                    break  # older ones of this stream come before it
                if after is None or key < after[0]:
                    after = (key, v)
        return (None if before is None else (before[0][0], before[1]),
                None if after is None else (after[0][0], after[1]))

    def _latest_each(self, kind: str, source: str | None) -> Iterable[Representation]:
        streams = self._by_kind.get(kind)
        if not streams:
            return ()
        if source is not None:
            s = streams.get(source)
            return () if s is None or s.latest is None else (s.latest,)
        return [s.latest for s in streams.values() if s.latest is not None]

    def watch(self, kind: str | None = None, maxlen: int = 64) -> Mailbox[Representation]:
        """A mailbox that receives every new representation (of ``kind``, or all)."""
        mailbox: Mailbox[Representation] = Mailbox(self.clock.activity, maxlen)
        self._watchers.append((kind, mailbox))
        return mailbox

    def unwatch(self, mailbox: Mailbox[Representation]) -> None:
        self._watchers = [(k, m) for k, m in self._watchers if m is not mailbox]

    def __len__(self) -> int:
        return sum(len(s.history) for s in self._streams.values())

    # -- changing validity (published, so every replica agrees) ------------

    def invalidate(self, *, reason: str, by: str, kind: str | None = None, source: str | None = None) -> None:
        self.bus.publish(f"{self.root}/validity",
                         Validity(t=self.clock.now(), kind=kind, source=source, valid=False, reason=reason, by=by))

    def restore(self, *, reason: str, by: str, kind: str | None = None, source: str | None = None) -> None:
        self.bus.publish(f"{self.root}/validity",
                         Validity(t=self.clock.now(), kind=kind, source=source, valid=True, reason=reason, by=by))

    def close(self) -> None:
        for sub in self._subs:
            sub.close()
