"""What every check of the diagnostic agent is: what it observes, and what it returns.

A :class:`Check` declares what it observes: representation ``kinds``, the ``roles`` of raw sensors (as the
sensors declare them, ``agents/diagnostic/sensors.py``) and other message types (``messages``). The agent
dispatches each representation, raw sample and message to the checks that observe it, and ticks every check
once per slow step, in the order of its list. Each hook returns the check's findings:

- :class:`Evidence`: a fault condition of one alarm at an instant, with the numbers that go with it; the
  agent feeds it to the alarm, whose persistence decides when it is raised or cleared (full evidence);
- :class:`Note`: an info event the check asks for (a sample rejected), at most one a second per stream;
- a :class:`~eaauvs.Control` message for a process (``control/<agent>``).

A hook may be a generator: the agent applies each finding as it is yielded, so what a check reads after a
yield is the state its finding made (an alarm raised, its probation ended). Partial evidence, which never
invalidates, is a check's bound on a stream's trust (:meth:`Check.trust`).
"""

from __future__ import annotations

from abc import ABC
from dataclasses import dataclass, field
from typing import Any, ClassVar, Iterable, Union

from eaauvs import Control, Message, Representation

from ..alarm import Alarm

__all__ = ["Check", "Evidence", "Note", "Finding", "Findings"]


@dataclass(frozen=True, slots=True)
class Evidence:
    """Whether a fault condition of one alarm holds at ``t``, and its numbers (None: the alarm keeps those it
    has, as a lost ping keeps the last echo's)."""

    alarm: Alarm
    t: float
    condition: bool
    detail: dict[str, Any] | None = None

    def apply(self) -> None:
        if self.detail is not None:
            self.alarm.detail = self.detail
        self.alarm.update(self.t, self.condition)


@dataclass(frozen=True, slots=True)
class Note:
    """An info event of ``kind`` with its sentence and data; with ``per``, at most one a second for that stream."""

    kind: str
    text: str
    data: dict[str, Any] = field(default_factory=dict)
    per: str | None = None


Finding = Union[Evidence, Note, Control]
Findings = Iterable[Finding]


class Check(ABC):
    """One check: what it observes (``kinds``, ``roles``, ``messages``), what it finds (its hooks' findings), and
    how far it trusts a stream it holds only partial evidence against (:meth:`trust`)."""

    kinds: ClassVar[frozenset[str]] = frozenset()  # representation kinds observed
    roles: ClassVar[frozenset[str]] = frozenset()  # roles of the raw sensors observed
    messages: ClassVar[tuple[type[Message], ...]] = ()  # other messages observed (predictions, process reports)

    def on_rep(self, t: float, arrival: float, rep: Representation) -> Findings:
        """A representation of one of ``kinds``, acquired at ``t`` (its context's stamp)."""
        return ()

    def on_sample(self, role: str, name: str, arrival: float, sample: Any) -> Findings:
        """A raw sample of sensor ``name``, whose declared ``role`` is one of ``roles``."""
        return ()

    def on_message(self, arrival: float, msg: Message) -> Findings:
        """A message of one of ``messages``."""
        return ()

    def tick(self, now: float) -> Findings:
        """The slow step, after every queued sample has been observed."""
        return ()

    def trust(self, kind: str, source: str, sensor: str | None) -> float:
        """The largest trust in the stream (kind, source), whose faults are ``sensor``'s, this check allows."""
        return 1.0
