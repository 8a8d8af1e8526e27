"""Internal coupling: each behaviour's ``Prediction`` (``behaviour/prediction/**``) against what is perceived at
its t_for, interpolated between the valid samples around it; residuals beyond the prediction's tolerance for
``coupling_on`` s are ``behaviour.abnormal`` (cleared, ``behaviour.normal``, after ``coupling_off`` s)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable

from eaauvs import Message, Prediction

from ..alarm import Alarm
from ..params import REP_POLICIES, DiagnosticParams, merge_policy
from ..values import getter, interpolate_between
from .base import Check, Evidence, Findings

__all__ = ["CouplingCheck", "Coupling", "ANGLE_FIELDS", "MAX_PENDING_PREDICTIONS"]

# Fields that are angles (rad) whatever the kind: a prediction of one is compared modulo 2 pi.
ANGLE_FIELDS = frozenset({"heading", "psi", "phi", "theta", "theta_surface", "yaw"})
MAX_PENDING_PREDICTIONS = 1024
BRACKET_S = 1.0  # s before t_for within which the perceived samples are looked for


@dataclass
class Coupling:
    """Internal coupling of one behaviour: its predictions against the perception at t_for."""

    behaviour: str
    alarm: Alarm
    residuals: deque[float] = field(default_factory=lambda: deque(maxlen=20))
    checked: int = 0
    unverifiable: int = 0

    def judge(self, t_for: float, residual: float, tolerance: float) -> Evidence:
        self.checked += 1
        self.residuals.append(residual)
        return Evidence(self.alarm, t_for, abs(residual) > tolerance, {
            "behaviour": self.behaviour, "residual": residual, "tolerance": tolerance,
            "rms": math.sqrt(sum(r * r for r in self.residuals) / len(self.residuals))})


class CouplingCheck(Check):
    """The predictions waiting for their t_for, and one :class:`Coupling` per behaviour that predicts."""

    messages = (Prediction,)

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm], reps: Any) -> None:
        self.p = p
        self.make_alarm = make_alarm
        self.reps = reps  # the representation database: bracket(kind, t, since, until, read)
        self.predictions: list[Prediction] = []
        self.couplings: dict[str, Coupling] = {}

    def on_message(self, arrival: float, msg: Message) -> Findings:
        if len(self.predictions) < MAX_PENDING_PREDICTIONS:
            self.predictions.append(msg)  # type: ignore[arg-type]
        return ()

    def tick(self, now: float) -> Findings:
        p = self.p
        keep: list[Prediction] = []
        for pred in self.predictions:
            if pred.t_for > now:
                keep.append(pred)
                continue
            policy = merge_policy(REP_POLICIES.get(pred.kind), p.streams.get(pred.kind))
            # the perception at t_for: interpolated between the valid samples around it (of the last second)
            before, after = self.reps.bracket(pred.kind, pred.t_for, pred.t_for - BRACKET_S, now, getter(pred.field))
            angular = policy.angular or pred.field in ANGLE_FIELDS
            value = interpolate_between(before, after, pred.t_for, angular)
            coupling = self.couplings.get(pred.behaviour)
            if coupling is None:
                coupling = self.couplings[pred.behaviour] = Coupling(pred.behaviour, self.make_alarm(
                    "behaviour.abnormal", f"behaviour {pred.behaviour}", p.coupling_on, p.coupling_off,
                    clear_event="behaviour.normal"))
            if value is None:
                if now - pred.t_for <= p.prediction_max_wait:
                    keep.append(pred)
                else:
                    coupling.unverifiable += 1
                continue
            residual = math.remainder(value - pred.value, math.tau) if angular else value - pred.value
            yield coupling.judge(pred.t_for, residual, pred.tolerance)
        self.predictions = keep
