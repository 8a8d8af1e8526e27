"""The plug-in's fixtures: ``eaauvs_registry``, ``eaauvs_mission`` and ``eaauvs_replay``."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

from .._mission import Mission
from .._registry import Registry
from .._replay import ReplayResult
from ._replay import replay, replay_async
from ._run import MissionRun, run, run_async

__all__ = ["MissionRunner", "Replayer", "eaauvs_registry", "eaauvs_mission", "eaauvs_replay"]

Source = Mission | Mapping[str, Any] | Path | str


class MissionRunner:
    """What ``eaauvs_mission`` gives a test: call it with a mission to run it headless (or ``await
    runner.run_async(...)`` in an async test); each run is recorded under the test's ``tmp_path``."""

    def __init__(self, registry: Registry, directory: Path) -> None:
        self.registry = registry
        self.directory = directory
        self.runs: list[MissionRun] = []

    def _record(self, source: Source) -> Path:
        if isinstance(source, (str, Path)):
            name: Any = Path(source).stem
        else:
            name = source.get("name") if isinstance(source, Mapping) else source.name
        name = re.sub(r"[^A-Za-z0-9_.-]", "_", str(name or "mission"))
        return self.directory / f"{name}-{len(self.runs) + 1}.mcap"

    def __call__(self, source: Source, **options: Any) -> MissionRun:
        """Run ``source`` (a Mission, a mission file or its tree): ``plugins``, ``seed``, ``until``, ``faults``
        as :func:`eaauvs.testing.run` takes them; ``record`` defaults to ``tmp_path/<name>-<n>.mcap``."""
        options.setdefault("record", self._record(source))
        options.setdefault("directory", self.directory)
        result = run(source, registry=self.registry, **options)
        self.runs.append(result)
        return result

    async def run_async(self, source: Source, **options: Any) -> MissionRun:
        options.setdefault("record", self._record(source))
        options.setdefault("directory", self.directory)
        result = await run_async(source, registry=self.registry, **options)
        self.runs.append(result)
        return result


class Replayer:
    """What ``eaauvs_replay`` gives a test: call it as :func:`eaauvs.testing.replay` (the recording, the agents,
    ``plugins``, ``until``, ``with_reps``); the replay is recorded under the test's ``tmp_path``."""

    def __init__(self, registry: Registry, directory: Path) -> None:
        self.registry = registry
        self.directory = directory
        self.count = 0

    def _options(self, options: dict[str, Any]) -> dict[str, Any]:
        self.count += 1
        options.setdefault("record", self.directory / f"replay-{self.count}.mcap")
        options.setdefault("directory", self.directory)
        options.setdefault("registry", self.registry)
        return options

    def __call__(self, recording: Path | str | MissionRun, agents: Source | None = None,
                 **options: Any) -> ReplayResult:
        return replay(recording, agents, **self._options(options))

    async def run_async(self, recording: Path | str | MissionRun, agents: Source | None = None,
                        **options: Any) -> ReplayResult:
        return await replay_async(recording, agents, **self._options(options))


@pytest.fixture(scope="session")
def eaauvs_registry() -> Registry:
    """The installed plug-ins (the ``eaauvs.*`` entry points), loaded once per test session."""
    return Registry.from_entry_points()


@pytest.fixture
def eaauvs_mission(eaauvs_registry: Registry, tmp_path: Path) -> MissionRunner:
    """Run a mission headless in the test, on the simulated clock: ``run = eaauvs_mission(mission(...))``.

    Returns a :class:`~eaauvs.testing.MissionRun`: ``.status``, ``.events(kind)``, ``.reps(kind)``,
    ``.truth()``, ``.setpoints(variable)``, ``.actuators(name)``, ``.decisions()``, and ``assert_*`` helpers.
    """
    return MissionRunner(eaauvs_registry, tmp_path)


@pytest.fixture
def eaauvs_replay(eaauvs_registry: Registry, tmp_path: Path) -> Replayer:
    """Replay a recording (or a MissionRun) into agents, open loop: ``eaauvs_replay(run, changed_mission)``.

    Returns an :class:`~eaauvs._replay.ReplayResult` whose ``.comparison`` says per key what differs.
    """
    return Replayer(eaauvs_registry, tmp_path)
