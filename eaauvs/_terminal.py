"""Terminal output of ``eaauvs run``: the progress bar and the summary."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

__all__ = ["ProgressDisplay", "format_result"]


class ProgressDisplay:
    """Simulated time against the end time, and the real-time factor: from the first frame the mission's own
    end time (``until``), and at the end the time the mission ended, as 100 % unless it was aborted."""

    def __init__(self, *, enabled: bool, title: str, until: float) -> None:
        self.enabled = enabled
        self._progress: Progress | None = None
        self._task: Any = None
        self._title = title
        self._until = until

    def __enter__(self) -> "ProgressDisplay":
        if self.enabled:
            self._progress = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(),
                TextColumn("{task.completed:.1f}/{task.total:.1f} s"), TextColumn("x{task.fields[rtf]:.0f} real time"),
                TimeElapsedColumn(), console=Console(stderr=True), transient=True)
            self._task = self._progress.add_task(self._title, total=self._until, rtf=0.0)
            self._progress.__enter__()
        return self

    def update(self, sim_t: float, until: float, rtf: float) -> None:
        if self._progress is not None:
            self._progress.update(self._task, completed=sim_t, total=until, rtf=rtf)

    def finish(self, result: Any) -> None:
        """The last frame: where the mission ended."""
        if self._progress is not None:
            end = result.sim_time
            self._progress.update(self._task, completed=end, total=self._until if result.status == "aborted" else end,
                                  rtf=result.real_time_factor)
            self._progress.refresh()

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.__exit__(None, None, None)


def format_result(result: Any) -> str:
    lines = [
        f"mission    {result.mission}: {result.status.upper()}",
        f"duration   {result.sim_time:.2f} s simulated in {result.wall_time:.2f} s wall"
        f" (x{result.real_time_factor:.1f} real time)",
        f"deadlines  {result.deadline_misses} missed",
        "events     " + (", ".join(f"{n} {sev}" for sev, n in sorted(result.events.items())) or "none"),
    ]
    if result.recorded is not None:
        lines.append(f"recording  {result.recorded} messages written to {result.record_path}")
    for c in result.criteria:
        lines.append(f"criterion  [{'pass' if c.passed else 'FAIL'}] {c.name}: {c.detail}")
    for reason in result.reasons:
        lines.append(f"reason     {reason}")
    for stall in getattr(result, "stalls", ()):
        lines.append(f"stall      {stall}")
    crashed = [a for a in result.agents if a.restarts or a.error]
    for a in crashed:
        lines.append(f"agent      {a.name}: {a.state}, {a.restarts} restarts, last error: {a.error}")
    return "\n".join(lines)
