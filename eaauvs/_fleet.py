"""Several vehicles in one process: one mission each, on one simulated clock and one Zenoh session.

Each mission runs in its own :class:`~eaauvs._runtime.Runtime` (its vehicle's
key space ``eaauvs/<vehicle>/...``, its agents, its recording), and they
share the clock, so the vehicles live in the same simulated time, and the
session, so they share one set of Zenoh threads. No vehicle starts before
every runtime has set up all its agents. Vehicle names must differ.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from ._clock import SimClock
from ._errors import MissionError
from ._keys import vehicle_root
from ._mission import Mission, NetworkSpec
from ._network import open_session
from ._registry import Registry
from ._runtime import MissionResult, Runtime

__all__ = ["run_fleet", "renamed"]


def renamed(mission: Mission, vehicle: str) -> Mission:
    """The same mission for a vehicle of another name (for fleets of copies)."""
    return mission.model_copy(update={"vehicle": mission.vehicle.model_copy(update={"name": vehicle})})


def _record_path(m: Mission, record_dir: Path | None) -> Path | None:
    """``record_dir/<vehicle>.mcap``; else the mission's own recording with the vehicle's name added, so that
    copies of one mission never write one file."""
    if record_dir is not None:
        return record_dir / f"{m.vehicle.name}.mcap"
    if m.record is None:
        return None
    path = Path(m.record.path)
    return path.with_name(f"{path.stem}-{m.vehicle.name}{path.suffix}")


async def run_fleet(missions: list[Mission], registry: Registry, *, network: NetworkSpec | None = None,
                    record_dir: Path | None = None, **overrides: Any) -> list[MissionResult]:
    """Run the missions together on one simulated clock; results in the order given."""
    names = [m.vehicle.name for m in missions]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise MissionError([f"two missions of the fleet drive a vehicle named {twice[0]!r}; "
                            "each vehicle needs its own name"])
    if any(m.clock.mode == "realtime" for m in missions) or overrides.get("realtime"):
        raise MissionError(["a fleet runs on the simulated clock; remove 'clock: {mode: realtime}'"])
    clock = SimClock()
    session = open_session(network or missions[0].network, guarded_roots=[vehicle_root(n) for n in names])
    started = 0
    clock.activity.enter()  # time stands still until every runtime has set up

    def on_started(_runtime: Runtime) -> None:
        nonlocal started
        started += 1
        if started == len(missions):
            clock.activity.leave()

    runtimes = [Runtime(m, registry, clock=clock, session=session, handle_signals=False, on_started=on_started,
                        record=_record_path(m, record_dir), **overrides) for m in missions]
    driver = asyncio.get_running_loop().create_task(clock.drive(), name="fleet-clock")
    try:
        return list(await asyncio.gather(*(r.run() for r in runtimes)))
    finally:
        clock.stop()
        driver.cancel()
        try:
            await driver
        except asyncio.CancelledError:
            pass
        session.close()
