"""Resources: the perception processes' declared loads (``process/**``) against ``load_budget``
(``resources.overload``), and which of them to inhibit (``control/<agent>``) because no active behaviour
(``behaviour/active``) needs their kinds, or to activate again when one does."""

from __future__ import annotations

from typing import Callable, Iterable

from eaauvs import ActiveBehaviours, Control, Message, ProcessReport

from ..alarm import Alarm
from ..params import DiagnosticParams
from .base import Check, Evidence, Findings

__all__ = ["ResourcesCheck", "Resources"]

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


class ResourcesCheck(Check):
    """The overload alarm and the control messages of :class:`Resources`."""

    messages = (ProcessReport, ActiveBehaviours)

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm], by: str) -> None:
        self.p = p
        self.by = by  # the diagnostic agent's name, as the control messages' sender
        self.resources = Resources()
        self.overload = make_alarm("resources.overload", "perception load", p.overload_persist, 5.0,
                                   clear_event="resources.nominal")

    def on_message(self, arrival: float, msg: Message) -> Findings:
        if isinstance(msg, ProcessReport):
            self.resources.reports[msg.agent] = msg
        else:
            self.resources.behaviours = msg  # type: ignore[assignment]
        return ()

    def suspended(self, agent: str) -> bool:
        """True for a process that reports itself inactive or that was told to stop: its silence is no fault."""
        return self.resources.suspended(agent)

    def tick(self, now: float) -> Findings:
        p = self.p
        load, loads = self.resources.load(now)
        yield Evidence(self.overload, now, load > p.load_budget, {"load": load, "budget": p.load_budget,
                                                                  "loads": loads})
        for agent, action, why in self.resources.decide(now, p.keep_kinds, p.inhibit_after):
            yield Control(t=now, agent=agent, action=action, reason=why, by=self.by)
