"""Success criteria, checked live like a headless mission evaluation.

Each criterion watches one signal (a truth field or a field of a
representation's value) and fails as soon as a sample inside its time window
falls outside [min, max]; it also fails if no sample fell in the window. A
``final`` criterion checks only the last sample. An ``event`` criterion counts
the events of a kind (or of a prefix ending in '.') in its window and checks
the count.

A run that ends before a criterion's window opens (``--until`` short of its
``from``, an abort) has not evaluated it: the criterion is not passed, so the
mission does not succeed on a check it never made, and its detail says that the
window was not reached. A window the run ended inside is checked up to the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._bus import Bus
from ._clock import Clock
from ._mission import TRUTH_FIELDS, Criterion
from ._messages import Event, Representation, Truth

__all__ = ["CriteriaEvaluator", "CriterionResult"]


@dataclass
class CriterionResult:
    name: str
    passed: bool
    detail: str
    evaluated: bool = True  # False: the run ended before the window opened (and the criterion is not passed)


class _Check:
    def __init__(self, spec: Criterion, until: float) -> None:
        self.spec = spec
        self.t1 = spec.to if spec.to is not None else until
        self.samples = 0
        self.failure: str | None = None
        self.lo = math.inf
        self.hi = -math.inf
        self.last: tuple[float, float] | None = None

    def sample(self, t: float, value: float) -> None:
        s = self.spec
        if t < s.from_ or t > self.t1 or self.failure is not None:
            return
        if s.final:
            self.samples = 1
            self.last = (t, value)
            return
        self.samples += 1
        self.lo = min(self.lo, value)
        self.hi = max(self.hi, value)
        if not math.isfinite(value) or (s.min is not None and value < s.min) or (s.max is not None and value > s.max):
            self.failure = f"{value:.4g} at t={t:.2f} s is outside [{s.min}, {s.max}]"

    def count(self, t: float) -> None:
        if self.spec.from_ <= t <= self.t1:
            self.samples += 1

    def result(self, end: float) -> CriterionResult:
        """The verdict of a run that ended at ``end`` s."""
        s = self.spec
        if end < s.from_:
            return CriterionResult(s.name, False, f"not evaluated: the run ended at t={end:g} s, before the window "
                                   f"from t={s.from_:g} s", evaluated=False)
        t1 = min(self.t1, end)
        short = (f" (the run ended at t={end:g} s, before the window's end at t={s.to:g} s)"
                 if s.to is not None and end < s.to else "")
        if s.event is not None:
            n = self.samples
            ok = (s.min is None or n >= s.min) and (s.max is None or n <= s.max)
            what = f"{n} '{s.event}' event{'s' if n != 1 else ''} between t={s.from_:g} s and t={t1:g} s"
            return CriterionResult(s.name, ok, (what if ok else f"{what}; expected [{s.min}, {s.max}]") + short)
        if s.final and self.last is not None:
            t, value = self.last
            ok = math.isfinite(value) and (s.min is None or value >= s.min) and (s.max is None or value <= s.max)
            what = f"final value {value:.4g} at t={t:.2f} s"
            return CriterionResult(s.name, ok, (what if ok else f"{what} is outside [{s.min}, {s.max}]") + short)
        if self.failure is not None:
            return CriterionResult(s.name, False, self.failure)
        if self.samples == 0:
            return CriterionResult(s.name, False, f"no sample between t={s.from_:g} s and t={t1:g} s")
        return CriterionResult(s.name, True, f"{self.samples} samples within [{self.lo:.4g}, {self.hi:.4g}]{short}")


class CriteriaEvaluator:
    def __init__(self, bus: Bus, clock: Clock, root: str, criteria: list[Criterion], until: float) -> None:
        self.clock = clock
        self.checks = [_Check(c, until) for c in criteria]
        self._truth = [(c, c.spec.truth) for c in self.checks if c.spec.truth is not None]
        self._subs = []
        if self._truth:
            self._subs.append(bus.subscribe(f"{root}/truth", Truth, owner="criteria", callback=self._on_truth))
        self._events = [c for c in self.checks if c.spec.event is not None]
        if self._events:
            self._subs.append(bus.subscribe(f"{root}/event/**", Event, owner="criteria", callback=self._on_event))
        for kind in sorted({c.spec.rep for c in self.checks if c.spec.rep is not None}):
            checks = [c for c in self.checks if c.spec.rep == kind]
            self._subs.append(bus.subscribe(
                f"{root}/rep/{kind}/*", Representation, owner="criteria",
                callback=lambda key, rep, checks=checks: self._on_rep(checks, rep)))

    def _on_truth(self, key: str, msg: Truth) -> None:
        for check, name in self._truth:
            if name.startswith("state."):
                value = msg.state.get(name[6:])
                if value is None:
                    continue
            else:
                i = TRUTH_FIELDS.index(name)
                value = msg.eta[i] if i < 6 else msg.nu[i - 6]
            check.sample(msg.t, value)

    def _on_event(self, key: str, ev: Event) -> None:
        for check in self._events:
            want = check.spec.event or ""
            if ev.kind == want or (want.endswith(".") and ev.kind.startswith(want)):
                check.count(ev.t)

    def _on_rep(self, checks: list[_Check], rep: Representation) -> None:
        if not rep.valid:
            return
        for check in checks:
            value = rep.value.get(check.spec.field or "")
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                check.sample(rep.stamp, float(value))

    def results(self, end: float | None = None) -> list[CriterionResult]:
        """The verdicts of a run that ended at ``end`` s (default: now)."""
        end = self.clock.now() if end is None else end
        return [c.result(end) for c in self.checks]

    def close(self) -> None:
        for s in self._subs:
            s.close()
