"""The obstacle danger: a forward sonar, obstacle-from-sonar and the diagnostic agent, from mission files.

``missions/diagnostics-obstacle.yaml`` (a torpedo with a DVL towards a sphere, a fish echo on the
way, a turn away) and ``missions/diagnostics-obstacle-wall.yaml`` (an OpenROV without a DVL
towards a wall, backing off) run through the CLI as real processes, each on its own loopback
port, with the first mission once more without its obstacle. The latencies are measured against
the truth: the range along the sonar's axis to the obstacle (the same ray geometry the plant
uses, from ``eaauvs._environment``), and the time to collision at the true surge speed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from eaauvs._recording import read_json
from eaauvs._environment import Sphere, VerticalWall

from agents.diagnostic import DiagnosticParams

from conftest import MISSIONS, run_missions_in_parallel

P = DiagnosticParams()
SLOW = 0.5  # s, the slow loop
PING = 0.1  # s, the forward sonar's ping interval (10 Hz)
BOUND = P.obstacle_persist + SLOW + PING  # s from the true crossing of a threshold to the event
SPHERE = Sphere((50.0, 1.0, 10.0), 2.0)  # as in diagnostics-obstacle.yaml
WALL = VerticalWall((12.0, -20.0), (12.0, 20.0), 0.0, 15.0)  # as in diagnostics-obstacle-wall.yaml
NOSE = {"auv1": 0.6, "rov1": 0.2}  # the sonar's lever arm along body x (vehicles/torpedo.py, openrov.py)


class Run:
    def __init__(self, record: Path, stdout: str) -> None:
        self.result = json.loads(stdout)
        self.events: list[dict[str, Any]] = []
        self.truth: list[tuple[float, list[float], list[float]]] = []
        self.obstacle: list[dict[str, Any]] = []
        for topic, _, msg in read_json(record):
            category = topic.split("/")[2]
            if category == "event":
                self.events.append(msg)
            elif category == "truth":
                self.truth.append((msg["t"], msg["eta"], msg["nu"]))
            elif category == "rep" and topic.split("/")[3] == "obstacle":
                self.obstacle.append(msg)

    def dangers(self, severity: str | None = None) -> list[dict[str, Any]]:
        return [e for e in self.events if e["source"] == "diagnostic" and e["kind"] == "danger.obstacle"
                and (severity is None or e["severity"] == severity)]

    def cleared(self) -> list[dict[str, Any]]:
        return [e for e in self.events if e["kind"] == "danger.obstacle_cleared"]

    def true_ahead(self, obstacle: Any, nose: float) -> list[tuple[float, float | None, float | None]]:
        """(t, range along the sonar's axis, time to collision at the true surge speed) from the truth."""
        out = []
        for t, eta, nu in self.truth:
            psi, theta = eta[5], eta[4]
            d = np.array((math.cos(psi) * math.cos(theta), math.sin(psi) * math.cos(theta), -math.sin(theta)))
            origin = np.array(eta[:3]) + nose * d
            rng = obstacle.ray(origin, d)
            u = nu[0]
            out.append((t, rng, rng / u if rng is not None and u > 0.02 else None))
        return out


def _crossing(ahead: list[tuple[float, float | None, float | None]], range_m: float, ttc_s: float) -> float:
    return next(t for t, r, ttc in ahead if r is not None and (r <= range_m or (ttc is not None and ttc <= ttc_s)))


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Run]:
    tmp = tmp_path_factory.mktemp("obstacle")
    text = (MISSIONS / "diagnostics-obstacle.yaml").read_text()
    free = [line for line in text.splitlines() if "obstacles:" not in line and "type: sphere" not in line]
    assert len(free) == len(text.splitlines()) - 2
    (tmp / "free.yaml").write_text("\n".join(free).replace("name: diagnostics-obstacle", "name: obstacle-free") + "\n")
    paths = {"sphere": MISSIONS / "diagnostics-obstacle.yaml", "wall": MISSIONS / "diagnostics-obstacle-wall.yaml",
             "free": tmp / "free.yaml"}
    return {name: Run(record, stdout)
            for name, (record, stdout) in run_missions_in_parallel(paths, tmp, timeout=200).items()}


@pytest.mark.mission
@pytest.mark.timeout(240)
@pytest.mark.parametrize("mission, obstacle, nose", [("sphere", SPHERE, "auv1"), ("wall", WALL, "rov1")])
def test_danger_raised_within_its_bound_then_escalated_then_cleared(runs, mission, obstacle, nose):
    run = runs[mission]
    ahead = run.true_ahead(obstacle, NOSE[nose])
    warning, critical = run.dangers("warning"), run.dangers("critical")
    assert len(warning) == 1 and len(critical) == 1  # raised once each: persistence and hysteresis hold
    t_warn = _crossing(ahead, P.obstacle_warning_range_m, P.obstacle_warning_ttc_s)
    t_crit = _crossing(ahead, P.obstacle_critical_range_m, P.obstacle_critical_ttc_s)
    assert -PING <= warning[0]["t"] - t_warn <= BOUND, (warning[0]["t"], t_warn)
    assert -PING <= critical[0]["t"] - t_crit <= BOUND, (critical[0]["t"], t_crit)
    data = warning[0]["data"]
    assert data["range_m"] == pytest.approx(dict((t, r) for t, r, _ in ahead)[round(data["echo_t"], 6)], abs=0.3)
    assert data["bearing_rad"] == 0.0 and data["time_to_collision_s"] <= P.obstacle_warning_ttc_s * 1.1
    # both levels clear once the obstacle is no longer ahead: no echo within (1 + hysteresis) x their
    # thresholds (after obstacle_hold_s when the echoes stop) for obstacle_clear_s; published at the next tick
    cleared = run.cleared()
    assert len(cleared) == 2 and all(c["t"] > critical[0]["t"] for c in cleared)
    for c in cleared:
        level = "critical" if "critical" in c["data"]["subject"] else "warning"
        range_m, ttc_s = getattr(P, f"obstacle_{level}_range_m"), getattr(P, f"obstacle_{level}_ttc_s")
        k = 1.0 + P.obstacle_hysteresis
        last = max(r["context"]["stamp"] for r in run.obstacle if r["value"]["range"] is not None and (
            r["value"]["range"] <= k * range_m or (r["value"]["time_to_collision"] or math.inf) <= k * ttc_s))
        after = c["t"] - last
        assert P.obstacle_clear_s <= after <= P.obstacle_hold_s + P.obstacle_clear_s + SLOW + PING, (level, after)


@pytest.mark.mission
def test_the_torpedo_takes_its_closing_speed_from_the_dvl_and_the_rov_from_the_echoes(runs):
    sources = {name: {r["value"]["closing_from"] for r in runs[name].obstacle if r["value"]["range"] is not None}
               for name in ("sphere", "wall")}
    assert sources == {"sphere": {"velocity"}, "wall": {"range_rate", None}}
    # the echoes' slope agrees with the ROV's true surge speed while it approaches at a steady 0.63 m/s
    rov = runs["wall"]
    u = {round(t, 6): nu[0] for t, _, nu in rov.truth}
    echoes = [r for r in rov.obstacle if 8.0 <= r["context"]["stamp"] <= 15.0 and r["value"]["range"] is not None]
    steady = [(r["value"]["closing_speed"], u[round(r["context"]["stamp"], 6)]) for r in echoes
              if r["value"]["closing_speed"] is not None and round(r["context"]["stamp"], 6) in u]
    assert len(steady) >= 0.9 * len(echoes) > 0
    assert all(abs(est - true) < 0.05 for est, true in steady)


@pytest.mark.mission
def test_one_fish_echo_raises_nothing(runs):
    run = runs["sphere"]
    fish = [r for r in run.obstacle if abs(r["context"]["stamp"] - 15.0) < 1e-6]
    assert fish and fish[0]["value"]["range"] < 12.0  # the spike fault put a fish 25 m short of the float
    assert fish[0]["confidence"] <= 0.2  # one echo among ten that disagree with it
    assert not [e for e in run.dangers() if e["t"] < 20.0]


@pytest.mark.mission
def test_no_obstacle_no_danger(runs):
    free = runs["free"]
    assert free.result["status"] == "succeeded"
    assert all(r["value"]["range"] is None and r["valid"] is True for r in free.obstacle if r["context"]["stamp"]
               != 15.0)  # open water ahead: valid, nothing within 50 m (the fault has nothing to offset)
    assert not [e for e in free.events if e["kind"].startswith("danger.")]
    assert not [e for e in free.events if e["severity"] in ("warning", "error", "critical")]


@pytest.mark.mission
def test_the_torpedo_misses_the_float(runs):
    run = runs["sphere"]
    centre = np.array(SPHERE.center)
    clearance = min(float(np.linalg.norm(np.array(eta[:3]) - centre)) for _, eta, _ in run.truth) - SPHERE.radius
    assert clearance > 0.5  # the hull is 0.19 m across
