"""What a mission's run comes to: its status, the reasons, each agent's report, the criteria's results."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from ._criteria import CriterionResult

__all__ = ["AgentReport", "MissionResult", "MissionStatus"]

MissionStatus = Literal["succeeded", "failed", "aborted"]


@dataclass
class AgentReport:
    name: str
    type: str
    state: str
    steps: int
    restarts: int
    deadline_misses: int
    error: str
    stalls: int = 0


@dataclass
class MissionResult:
    mission: str
    status: MissionStatus
    reasons: list[str]
    sim_time: float
    wall_time: float
    agents: list[AgentReport]
    events: dict[str, int]
    criteria: list[CriterionResult]
    record_path: Path | None = None
    recorded: int | None = None
    stalls: list[str] = field(default_factory=list)  # the watchdog's sentences, one per stall that ended
    listen: list[str] | None = None  # the endpoints its session listened on; None when given a session

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("inf")

    @property
    def deadline_misses(self) -> int:
        return sum(a.deadline_misses for a in self.agents)
