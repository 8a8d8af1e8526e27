"""The safety envelope reaches every actuating agent: depth-hold, heading-hold, the REMUS 100 autopilots and
constant-commands obey its overrides and its all-stop, on real missions through the runtime (real Zenoh on
loopback, recorded, no mocks); a mission whose envelope could not act on an agent is refused at load.

The envelope's stages come from the real ``safety-envelope``: ``max_depth`` for hold, a leak (the housing's
detector, wet from a given time) for surface, ``mission_time`` with ``response: all_stop`` for the all-stop.
Everything asserted is read back from the MCAP recording: the truth, the safety states, the events and the
actuator commands with their sources.
"""

from __future__ import annotations

import asyncio
import copy
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from agents.action.remus_autopilot import rpm_for_speed
from eaauvs import Agent, Registry, Runtime
from eaauvs._messages import SafetyState
from eaauvs._mission import Mission
from eaauvs._recording import read_json

from conftest import MISSIONS, endpoint, run_cli
from test_plugins import make_dist

HYSTERESIS_M = 0.5  # the envelope's max_depth default: the hold depth is limit - 2 x this, the clear depth limit - this


class Run:
    """One recorded mission: safety states, events, truth, actuator commands."""

    def __init__(self, record: Path, result: Any) -> None:
        self.result = result
        self.states: list[dict[str, Any]] = []
        self.events: list[dict[str, Any]] = []
        self.truth: list[tuple[float, list[float]]] = []
        self.actuators: dict[str, list[dict[str, Any]]] = {}
        for topic, _, msg in read_json(record):
            parts = topic.split("/")
            if parts[2] == "safety":
                self.states.append(msg)
            elif parts[2] == "event":
                self.events.append(msg)
            elif parts[2] == "truth":
                self.truth.append((msg["t"], msg["eta"]))
            elif parts[2] == "actuator":
                self.actuators.setdefault(parts[3], []).append(msg)

    def transitions(self) -> list[tuple[float, str]]:
        out: list[tuple[float, str]] = []
        for s in self.states:
            if not out or out[-1][1] != s["level"]:
                out.append((s["t"], s["level"]))
        return out

    def first(self, level: str) -> dict[str, Any]:
        return next(s for s in self.states if s["level"] == level)

    def kind(self, kind: str) -> list[dict[str, Any]]:
        return [e for e in self.events if e["kind"] == kind]

    def z(self, t: float) -> float:
        return min(self.truth, key=lambda x: abs(x[0] - t))[1][2]

    def psi(self, t: float) -> float:
        return min(self.truth, key=lambda x: abs(x[0] - t))[1][5]

    def depths(self, start: float, end: float = math.inf) -> list[float]:
        return [eta[2] for t, eta in self.truth if start <= t <= end]

    def commands(self, actuator: str, start: float = 0.0, end: float = math.inf) -> list[dict[str, Any]]:
        return [c for c in self.actuators.get(actuator, []) if start <= c["t"] <= end]


def run_mission(tmp_path: Path, spec: dict[str, Any], name: str, registry: Registry | None = None) -> Run:
    record = tmp_path / f"{name}.mcap"
    mission = Mission.model_validate({"name": name, "network": {"listen": [endpoint()]}, "record": str(record),
                                      **spec})
    result = asyncio.run(Runtime(mission, registry or Registry.from_entry_points()).run())
    assert result.status == "succeeded", result.reasons
    assert all(a.restarts == 0 and not a.error for a in result.agents), [(a.name, a.error) for a in result.agents]
    return Run(record, result)


def shipped(name: str) -> dict[str, Any]:
    """A shipped mission as a spec, without its name, network, description and success criteria."""
    spec = yaml.safe_load((MISSIONS / f"{name}.yaml").read_text())
    for key in ("name", "network", "description", "success"):
        spec.pop(key, None)
    return spec


def wet_from(t: float) -> dict[str, Any]:
    return {"sensors": {"leak": {"housing": {"leak_start_s": t}}}}


# -- the REMUS 100 told to 30 m under max_depth 20 ----------------------------------------------------------------

REMUS_LIMIT_M = 20.0
REMUS_SPEED_M_S = 1.5  # the hold and surface speed: way on, so that the fins steer
REMUS_LEAK_S = 120.0
REMUS_STOP_S = 230.0


@pytest.fixture(scope="module")
def remus_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    spec = shipped("remus100-depth-heading")  # Fossen's case: dive to 30 m, turn to 50 deg
    spec["vehicle"]["params"].update(wet_from(REMUS_LEAK_S))
    spec["clock"] = {"until": REMUS_STOP_S + 10.0}
    spec["safety"] = {"max_depth": REMUS_LIMIT_M, "leak": True,
                      "mission_time": {"limit_s": REMUS_STOP_S, "response": "all_stop"},
                      "hold_speed_m_s": REMUS_SPEED_M_S, "surface_speed_m_s": REMUS_SPEED_M_S, "hold_position": False}
    assert spec["agents"][-2]["params"] == {"target": 30}
    return run_mission(tmp_path_factory.mktemp("remus"), spec, "remus")


@pytest.mark.mission
def test_a_remus_told_to_30_m_holds_inside_a_20_m_limit(remus_run):
    run = remus_run
    assert [level for _, level in run.transitions()] == ["nominal", "warn", "hold", "surface", "all_stop"]
    hold = run.first("hold")
    t_hold = hold["t"]
    assert hold["override"]["depth"] == REMUS_LIMIT_M - 2 * HYSTERESIS_M
    assert hold["override"]["speed"] == REMUS_SPEED_M_S
    (event,) = [e for e in run.kind("safety.max_depth") if e["data"]["level"] == "hold"]
    assert event["t"] == t_hold and event["severity"] == "critical"
    # it crossed the limit 1 s (the persistence) before the hold, on its way to 30 m at about 0.2 m/s
    assert run.z(t_hold - 1.0) == pytest.approx(REMUS_LIMIT_M, abs=0.05)
    # the hold stops the dive within a few decimetres, never near the surface threshold (limit + 1 m)
    deepest = max(run.depths(0.0, REMUS_LEAK_S))
    assert deepest - run.z(t_hold) < 0.25 and deepest < REMUS_LIMIT_M + 0.5
    # back inside the limit and its hysteresis band within 12 s, so the hold does not escalate to surface
    (cleared,) = run.kind("safety.cleared")
    assert cleared["t"] - t_hold < 12.0 and run.z(cleared["t"]) < REMUS_LIMIT_M - HYSTERESIS_M + 0.05
    assert all(e["data"]["level"] != "surface" for e in run.kind("safety.max_depth"))
    held = run.depths(t_hold + 30.0, REMUS_LEAK_S)
    assert max(held) < REMUS_LIMIT_M - HYSTERESIS_M
    assert sum(held) / len(held) == pytest.approx(REMUS_LIMIT_M - 2 * HYSTERESIS_M, abs=0.15)
    # its propeller at the steady rpm of the hold speed instead of Fossen's 1525
    rpm = {c["value"] for c in run.commands("n_rpm", t_hold + 0.1, REMUS_LEAK_S)}
    assert rpm == {rpm_for_speed(REMUS_SPEED_M_S)} and 850.0 < rpm_for_speed(REMUS_SPEED_M_S) < 950.0
    assert {c["value"] for c in run.commands("n_rpm", 1.0, t_hold - 0.1)} == {1525.0}


@pytest.mark.mission
def test_the_remus_surfaces_on_the_override_and_stops_at_all_stop(remus_run):
    run = remus_run
    surface = run.first("surface")
    assert surface["override"]["depth"] == 0.0 and sorted(surface["latched"]) == ["leak", "max_depth"]
    assert REMUS_LEAK_S < surface["t"] < REMUS_LEAK_S + 3.0
    # the depth override enters at 0.3 m/s (override_rate_m_s): a steady climb, then the surface
    climb = (run.z(surface["t"] + 20.0) - run.z(surface["t"] + 50.0)) / 30.0
    assert climb == pytest.approx(0.3, abs=0.03)
    stop = run.first("all_stop")
    assert stop["t"] == REMUS_STOP_S
    assert run.z(stop["t"]) < 1.0
    for actuator in ("stern_plane_rad", "rudder_rad", "n_rpm"):
        after = run.commands(actuator, stop["t"])
        assert len(after) >= 50 * 9 and {c["value"] for c in after} == {0.0}, actuator
        assert any(c["value"] != 0.0 for c in run.commands(actuator, stop["t"] - 1.0, stop["t"] - 0.01)), actuator


# -- the default mission (OpenROV, depth-hold 5 m, heading-hold east) under max_depth 3 ---------------------------

ROV_LIMIT_M = 3.0
ROV_LEAK_S = 30.0
ROV_STOP_S = 55.0


@pytest.fixture(scope="module")
def rov_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    spec = shipped("default")
    spec["vehicle"]["params"] = wet_from(ROV_LEAK_S)
    spec["clock"]["until"] = 60
    spec["safety"] = {"max_depth": ROV_LIMIT_M, "leak": True,
                      "mission_time": {"limit_s": ROV_STOP_S, "response": "all_stop"}}
    assert [a["type"] for a in spec["agents"]][-2:] == ["depth-hold", "heading-hold"]
    return run_mission(tmp_path_factory.mktemp("rov"), spec, "rov")


@pytest.mark.mission
def test_the_default_mission_rises_to_the_hold_depth(rov_run):
    run = rov_run
    assert [level for _, level in run.transitions()] == ["nominal", "warn", "hold", "surface", "all_stop"]
    hold = run.first("hold")
    t_hold = hold["t"]
    assert hold["override"]["depth"] == ROV_LIMIT_M - 2 * HYSTERESIS_M and hold["override"]["speed"] == 0.0
    assert run.z(t_hold - 1.0) == pytest.approx(ROV_LIMIT_M, abs=0.05)
    # diving towards its 5 m at full heave, it turns within 0.1 m of the hold's onset depth
    assert max(run.depths(0.0, ROV_LEAK_S)) - run.z(t_hold) < 0.1
    assert max(run.depths(0.0, ROV_LEAK_S)) < ROV_LIMIT_M + 0.3
    heave = run.commands("heave", t_hold, t_hold + 1.0)
    assert heave[0]["source"] == "depth-hold" and min(c["value"] for c in heave) == -9.0  # full heave up at once
    held = run.depths(t_hold + 10.0, ROV_LEAK_S)
    assert max(abs(z - 2.0) for z in held) < 0.1
    # the held heading is the heading at the onset; the speed override of 0 stops the surge thrust
    assert max(abs(run.psi(t) - hold["override"]["heading"]) for t in (t_hold + 5.0, ROV_LEAK_S)) < 0.02
    assert {c["value"] for c in run.commands("thrust", t_hold + 0.01, ROV_STOP_S - 0.01)} == {0.0}
    assert {c["value"] for c in run.commands("thrust", 1.0, t_hold - 0.01)} == {4.0}


@pytest.mark.mission
def test_the_default_mission_surfaces_on_the_override_and_stops_at_all_stop(rov_run):
    run = rov_run
    surface = run.first("surface")
    assert ROV_LEAK_S < surface["t"] < ROV_LEAK_S + 3.0 and surface["override"]["depth"] == 0.0
    assert max(run.depths(surface["t"] + 12.0, ROV_STOP_S)) < 0.2
    stop = run.first("all_stop")
    assert stop["t"] == ROV_STOP_S
    for actuator, source in (("heave", "depth-hold"), ("thrust", "heading-hold"), ("yaw", "heading-hold")):
        after = run.commands(actuator, stop["t"])
        assert len(after) >= 50 * 4 and {(c["value"], c["source"]) for c in after} == {(0.0, source)}, actuator
    assert any(c["value"] != 0.0 for c in run.commands("heave", stop["t"] - 1.0, stop["t"] - 0.01))


# -- setpoints, and the mission file's targets as defaults ---------------------------------------------------------

@pytest.mark.mission
def test_setpoints_take_over_and_the_mission_targets_return_when_they_go_stale(tmp_path):
    spec = shipped("default")
    spec["clock"]["until"] = 70
    spec["agents"].append({"type": "setpoint-profile", "params": {"profile": {
        "depth": {"steps": [[0.0, 2.0]], "end": 25.0}, "heading": {"steps": [[0.0, 0.0]], "end": 25.0}}}})
    run = run_mission(tmp_path, spec, "setpoints")
    assert max(abs(z - 2.0) for z in run.depths(20.0, 25.0)) < 0.1  # the setpoint, not the target's 5 m
    assert max(abs(run.psi(t)) for t in (20.0, 25.0)) < 0.05  # north, not the mission's east
    stale = {e["data"]["variable"]: e for e in run.kind("setpoint.stale")}
    assert sorted(stale) == ["depth", "heading"]
    for variable, default in (("depth", "5 m"), ("heading", "1.5708 rad")):
        assert 30.0 <= stale[variable]["t"] <= 30.1  # 5 s after the last one, at 25 s
        assert stale[variable]["text"].endswith(f"that controller returns to its default {default}"), stale[variable]
    assert max(abs(z - 5.0) for z in run.depths(60.0)) < 0.1
    assert abs(run.psi(70.0) - math.pi / 2) < 0.02


# -- constant-commands yields at hold, resumes after, stops at all-stop ---------------------------------------------

@pytest.mark.mission
def test_constant_commands_yield_to_the_hold_and_stop_at_all_stop(tmp_path):
    run = run_mission(tmp_path, {
        "vehicle": {"type": "openrov", "name": "rov1"}, "clock": {"until": 30},
        "agents": [{"type": "constant-commands", "params": {"commands": {"heave": 6.0, "thrust": 2.0}}},
                   {"type": "depth-from-pressure"}],
        "safety": {"max_depth": ROV_LIMIT_M, "mission_time": {"limit_s": 25.0, "response": "all_stop"}}}, "constant")
    hold = run.first("hold")
    (yielded,) = run.kind("action.yielded")
    assert yielded["t"] == hold["t"] and yielded["source"] == "constant-commands"
    assert yielded["severity"] == "warning" and "heave, thrust go to their safe state" in yielded["text"]
    for actuator, value in (("heave", 6.0), ("thrust", 2.0)):
        assert {c["value"] for c in run.commands(actuator, 0.0, hold["t"] - 0.01)} == {value}
        assert {c["value"] for c in run.commands(actuator, hold["t"])} == {0.0}  # hold, then all_stop
    assert run.first("all_stop")["t"] == 25.0
    # yielded, the neutral ROV coasts to a stop about 0.2 m deeper and stays there
    assert run.z(hold["t"]) < run.z(29.9) < run.z(hold["t"]) + 0.3
    assert abs(run.z(29.9) - run.z(20.0)) < 0.02


class EnvelopeScript(Agent):
    """Publishes the safety states a live envelope would, at fixed times: nominal, hold from 1 s, warn from 2 s."""

    loop = "slow"

    def step(self) -> None:
        now = self.ctx.now()
        level = "nominal" if now < 1.0 else "hold" if now < 2.0 else "warn"
        override = {"depth": 1.0} if level == "hold" else {}
        self.ctx.publish("safety/state", SafetyState(t=now, level=level, override=override))


def test_constant_commands_resume_when_the_envelope_releases_them(tmp_path):
    registry = Registry.from_entry_points()
    registry.register("agents", "test-envelope-script", EnvelopeScript)
    run = run_mission(tmp_path, {
        "vehicle": {"type": "idle", "name": "rov1"}, "clock": {"until": 3},
        "agents": [{"type": "test-envelope-script"},
                   {"type": "constant-commands", "params": {"commands": {"heave": 6.0},
                                                            "steps": [{"at": 1.5, "commands": {"heave": 3.0}}]}}]},
        "resume", registry)
    (yielded,) = run.kind("action.yielded")
    (resumed,) = run.kind("action.resumed")
    assert yielded["t"] == 1.0 and resumed["t"] == 2.0 and resumed["data"]["level"] == "warn"
    values = {c["t"]: c["value"] for c in run.commands("heave")}
    assert values[0.98] == 6.0 and values[1.0] == values[1.98] == 0.0
    assert values[2.0] == values[2.98] == 3.0  # the script's step at 1.5 s, taken while it had yielded


# -- refused at load: an actuating agent the envelope cannot reach --------------------------------------------------

PLUGIN = '''
from eaauvs import Agent, ActuatorCommand


class OpenLoop(Agent):
    """Publishes a fixed heave demand, whatever the safety envelope says."""

    loop = "fast"
    actuates = True

    def step(self):
        self.ctx.publish("actuator/heave", ActuatorCommand(t=self.ctx.now(), value=4.0, source=self.ctx.name))
'''


def test_a_mission_whose_envelope_cannot_act_is_refused_at_load(tmp_path):
    env = make_dist(tmp_path / "site", "[eaauvs.agents]\nopen-loop = myplug:OpenLoop\n", PLUGIN)
    base = "name: m\nvehicle: {type: openrov}\nclock: {until: 5}\nagents:\n  - {type: depth-from-pressure}\n"
    files = {
        "section.yaml": base + "  - {type: open-loop, name: pusher}\nsafety: {max_depth: 3}\n",
        "listed.yaml": base + "  - {type: safety-envelope, params: {max_depth: 3}}\n  - {type: open-loop}\n",
        "no-safety.yaml": base + "  - {type: open-loop}\n",
        "obeying.yaml": base + "  - {type: constant-commands, params: {commands: {heave: 4}}}\n"
                               "  - {type: depth-hold, params: {target: 2}}\n  - {type: heading-hold}\n"
                               "safety: {max_depth: 3}\n",
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    proc = run_cli("validate", str(tmp_path / "section.yaml"), str(tmp_path / "listed.yaml"), env=env)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.splitlines()
    tail = ("publishes actuator commands but is not an action agent (eaauvs._action.ActionAgent), so the safety "
            "envelope could not hold, surface or stop the vehicle through it; drive these actuators with an action "
            "agent, or remove the safety envelope from this mission")
    assert f"{tmp_path / 'section.yaml'}:6:6: agents[1].type: agent 'pusher' {tail}" in lines, lines
    assert f"{tmp_path / 'listed.yaml'}:7:6: agents[2].type: agent 'open-loop' {tail}" in lines, lines
    assert lines[-1] == "eaauvs: 2 of 2 mission files are invalid"
    proc = run_cli("validate", str(tmp_path / "no-safety.yaml"), str(tmp_path / "obeying.yaml"), env=env)
    assert proc.returncode == 0, proc.stderr


def test_every_shipped_mission_may_take_a_safety_section(registry, tmp_path):
    """No shipped agent is out of the envelope's reach: each mission with a safety section added still loads."""
    from eaauvs._mission import load_mission

    for path in sorted(MISSIONS.glob("*.yaml")):
        spec = yaml.safe_load(path.read_text())
        spec = copy.deepcopy(spec)
        spec.setdefault("safety", {"max_depth": 50})
        added = tmp_path / path.name
        added.write_text(yaml.safe_dump(spec))
        load_mission(added, registry)
