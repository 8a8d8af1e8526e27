"""Replaying a recording into agents from a test (:mod:`eaauvs._replay`), and asserting on the comparison."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._mission import Mission
from .._registry import Registry
from .._replay import KeyDifference, ReplayResult
from .._replay import replay_async as _replay_async
from ._build import load, registry_with
from ._run import MissionRun

__all__ = ["replay", "replay_async", "assert_identical", "assert_differs"]


def _sources(recording: Path | str | MissionRun, agents: Mission | Mapping[str, Any] | Path | str | None,
             registry: Registry, directory: Path | None) -> tuple[Path, Mission]:
    if isinstance(recording, MissionRun):
        path = recording.recording
        if agents is None:
            agents = recording.mission
    else:
        path = Path(recording)
    if agents is None:
        raise TypeError("name the agents to replay into: a mission file, a Mission, or a MissionRun to replay")
    return path, load(agents, registry, directory)


async def replay_async(recording: Path | str | MissionRun,
                        agents: Mission | Mapping[str, Any] | Path | str | None = None, *,
                        registry: Registry | None = None, plugins: Mapping[str, type] | None = None,
                        directory: Path | None = None, **options: Any) -> ReplayResult:
    """:func:`replay` in a running event loop."""
    registry = registry_with(plugins, registry)
    path, mission = _sources(recording, agents, registry, directory)
    return await _replay_async(path, mission, registry=registry, **options)


def replay(recording: Path | str | MissionRun, agents: Mission | Mapping[str, Any] | Path | str | None = None, *,
           registry: Registry | None = None, plugins: Mapping[str, type] | None = None,
           directory: Path | None = None, **options: Any) -> ReplayResult:
    """Replay ``recording`` (a file, or a :class:`MissionRun`) into ``agents`` (a mission file, a
    :class:`Mission` or its tree; default: the run's own mission), open loop on the simulated clock, and
    compare the outputs with the recorded ones.

    ``plugins`` (name -> class) add a test's own agents; the options are :func:`eaauvs._replay.replay_async`'s
    (``until``, ``record``, ``with_reps``, ``compare``).
    """
    from .._event_loop import run

    return run(replay_async(recording, agents, registry=registry, plugins=plugins, directory=directory, **options))


def assert_identical(result: ReplayResult) -> None:
    """The replay reproduced every compared output exactly; else fail with the per-key report."""
    __tracebackhide__ = True
    if result.comparison is None:
        raise AssertionError("the replay was not compared (compare=False)")
    if not result.identical:
        raise AssertionError(f"the replay differs from the recording:\n{result.format()}")


def assert_differs(result: ReplayResult, key: str, *, first_t: float | None = None, tol: float = 1e-9) -> KeyDifference:
    """The replay's outputs on ``key`` (relative to the vehicle, or full) differ from the recorded ones, first at
    ``first_t`` (s, within ``tol``) if given; returns the difference."""
    __tracebackhide__ = True
    if result.comparison is None:
        raise AssertionError("the replay was not compared (compare=False)")
    d = result.comparison.difference(key)
    if d is None:
        others = "; ".join(x.sentence(result.comparison.root) for x in result.comparison.differences) or "none"
        raise AssertionError(f"expected the outputs on {key} to differ, but they are identical; the differences "
                             f"were: {others}")
    if first_t is not None and abs(d.first_t - first_t) > tol:
        raise AssertionError(f"expected the first difference on {key} at t = {first_t:g} s; {d.sentence()}")
    return d
