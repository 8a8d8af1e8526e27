"""An alarm of the diagnostic agent: one fault condition of one subject, debounced by a
:class:`~eaauvs.Persistence` (raise after ``on`` s, clear after ``off`` s), with DUNE-style flap damping: every
raise within ``flap_window`` doubles the clearing window, up to ``max_off``; and a probation (``hold``) that
keeps a raised alarm from clearing until the cross checks confirm its sensor.

The checks (``agents/diagnostic/checks/``) find the conditions, as :class:`~.checks.base.Evidence`; the agent
turns each alarm's transitions into events, invalidations and restorations.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable

from eaauvs import Persistence

__all__ = ["Alarm", "Target"]

Target = tuple[str, "str | None"]  # (kind, source); source None names every source of the kind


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
