"""The DVL's bottom lock: lost for ``lock_persist`` s, ``dvl.no_bottom_lock`` invalidates what the DVL produces.
From the ``velocity`` representation (velocity-from-dvl says "no bottom lock"), or from the raw DVL while no
velocity representation arrives."""

from __future__ import annotations

from typing import Any, Callable

from eaauvs import Representation

from ..alarm import Alarm, Target
from ..params import DiagnosticParams
from .base import Check, Evidence, Findings

__all__ = ["BottomLockCheck"]


class BottomLockCheck(Check):
    kinds = frozenset({"velocity"})
    roles = frozenset({"dvl"})

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm],
                 targets: Callable[[str], Callable[[], tuple[Target, ...]]],
                 rep_fresh: Callable[[str, float], bool]) -> None:
        self.alarm = make_alarm("dvl.no_bottom_lock", "dvl", p.lock_persist, 5.0, targets=targets("dvl"),
                                sensor="dvl")
        self.rep_fresh = rep_fresh

    def on_rep(self, t: float, arrival: float, rep: Representation) -> Findings:
        yield Evidence(self.alarm, t, not rep.valid and "lock" in rep.reason)

    def on_sample(self, role: str, name: str, arrival: float, sample: Any) -> Findings:
        if not self.rep_fresh("velocity", arrival):
            yield Evidence(self.alarm, sample.t, not sample.bottom_lock)
