"""Running the adversarial suite's scenarios: each mission in this process on the simulated clock, recorded,
and what the judge needs read back from its recording (events, validity changes, the plant's excuses).

The framework's internals the suite runs on (the mission model, the runtime, the recording's reader, the
event loop) are imported here and nowhere else in the suite.
"""

from __future__ import annotations

import asyncio
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from adversarial_cases import Scenario

REPO = Path(__file__).resolve().parent.parent


@dataclass
class RunOutput:
    """What the judge needs from one run: the diagnostic-relevant events, validity changes, the run's status."""

    status: str
    sim_time: float
    wall_s: float
    events: list[dict[str, Any]]
    validity: list[dict[str, Any]]
    error: str = ""
    # spells, from the plant's truth, in which a sensor's alarm states a real condition, not a fault: 'sonar'
    # (the altimeter) or 'dvl' beyond their range of the bottom, 'encoders' (the odometry) while a wheel slips
    excuses: dict[str, list[tuple[float, float]]] = field(default_factory=dict)


# the ranges (m) beyond which a healthy sensor sees nothing: the altimeter (vehicles/sensors/sonar.py), the DVL's
# bottom lock (vehicles/sensors/dvl.py), each less a margin for noise and the beam's tilt
SONAR_RANGE = (0.3 + 0.5, 30.0 - 1.0)
DVL_RANGE = (0.5 + 0.5, 80.0 - 1.0)


class _Spells:
    """Collects the excuse spells from the truth messages, in time order."""

    def __init__(self) -> None:
        self.open: dict[str, float] = {}
        self.spells: dict[str, list[tuple[float, float]]] = {}

    def _set(self, name: str, t: float, on: bool) -> None:
        if on and name not in self.open:
            self.open[name] = t
        elif not on and name in self.open:
            self.spells.setdefault(name, []).append((self.open.pop(name), t))

    def truth(self, msg: dict[str, Any], bottom: float | None) -> None:
        t = float(msg["t"])
        st = msg.get("state") or {}
        if "attached" in st:  # the Searazor
            self._set("encoders", t, bool(st.get("wheel_left_slipping") or st.get("wheel_right_slipping"))
                      or not st.get("attached", 1.0))
        if bottom is not None:
            eta = msg.get("eta") or [0.0] * 6
            altitude = bottom - eta[2]
            tilt = max(1e-3, math.cos(eta[3]) * math.cos(eta[4]))
            rng_ = altitude / tilt
            self._set("sonar", t, not SONAR_RANGE[0] <= rng_ <= SONAR_RANGE[1])
            self._set("dvl", t, not DVL_RANGE[0] <= altitude <= DVL_RANGE[1])

    def close(self) -> dict[str, list[tuple[float, float]]]:
        for name, t0 in self.open.items():
            self.spells.setdefault(name, []).append((t0, math.inf))
        self.open = {}
        return self.spells


def _free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


_REGISTRY = None


def run_scenario(scn: Scenario, workdir: Path, keep: bool = False) -> RunOutput:
    """Run one scenario's mission in this process on the simulated clock, recorded; read back its events."""
    global _REGISTRY
    from eaauvs import Registry
    from eaauvs._mission import Mission
    from eaauvs._recording import read_json, summarize
    from eaauvs._runtime import Runtime

    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    if _REGISTRY is None:
        _REGISTRY = Registry.from_entry_points()
    mission = Mission.model_validate(scn.mission)
    record = workdir / f"{scn.mission['name']}.mcap"
    runtime = Runtime(mission, _REGISTRY, record=record, listen=[f"tcp/127.0.0.1:{_free_port()}"],
                      handle_signals=False)
    wall0 = time.perf_counter()
    try:
        result = _run_loop(runtime.run())
        status, sim_time, error = result.status, float(result.sim_time), ""
    except Exception as exc:  # a crash of the runtime is a finding of its own; it is reported, not fatal
        status, sim_time, error = "crashed", math.nan, f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - wall0
    events: list[dict[str, Any]] = []
    validity: list[dict[str, Any]] = []
    excuses: dict[str, list[tuple[float, float]]] = {}
    if record.exists():
        try:
            topics = [c.topic for c in summarize(record).channels if "/event/" in c.topic
                      or c.topic.endswith("/validity") or c.topic.endswith("/truth")]
            spells = _Spells()
            bottom = (scn.mission.get("environment") or {}).get("bottom_depth")
            for topic, _, msg in read_json(record, topics):
                if topic.endswith("/truth"):
                    spells.truth(msg, bottom)
                    continue
                (validity if topic.endswith("/validity") else events).append(msg)
            excuses = spells.close()
        except Exception as exc:  # an unreadable recording is reported
            error = error or f"recording: {type(exc).__name__}: {exc}"
        if not keep:
            record.unlink(missing_ok=True)
    events.sort(key=lambda e: e["t"])
    validity.sort(key=lambda v: v["t"])
    return RunOutput(status, sim_time, wall, events, validity, error, excuses)


def _run_loop(coro: Any) -> Any:
    try:
        from eaauvs._event_loop import run
    except ImportError:  # pragma: no cover - an older tree
        run = asyncio.run
    return run(coro)
