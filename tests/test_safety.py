"""The safety envelope, on real missions through the runtime (real Zenoh on loopback, recorded, no mocks).

Each mission drives a vehicle across a limit with an open-loop driver written
here that is deaf to the envelope (every shipped actuating agent obeys it, so
none could push a vehicle through the envelope's later stages), with
``constant-commands``, or with a small action agent written here, perceives it with the real
perception agents, and acknowledges from an operator agent written here that
publishes :class:`Acknowledge` on ``command/ack`` at given times (in the process, where the
interface agent puts a verified operator acknowledgement; tests/test_ack.py sends real signed ones). The
assertions are read back from the MCAP recording: every level change with
its time, the events, the overrides, the actuator commands and the truth.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any

import pytest
from pydantic import Field, ValidationError

from eaauvs import Agent, Params, Registry, Runtime
from eaauvs._action import ActionAgent, ActionParams, SetpointRange
from eaauvs._messages import Acknowledge, Setpoint, make_command
from eaauvs._mission import Mission
from eaauvs._recording import read_json

from agents.action.constant import ConstantParams
from agents.safety import MaxDepth, Region, SafetyEnvelope, SafetyParams

from conftest import endpoint, run_cli

REP_PERIOD = 0.1  # s: the pressure sensor (so the depth representation) at 10 Hz


# -- agents used by the missions ---------------------------------------------------------------------

class AckAt(Params):
    at: float = Field(ge=0.0, description="s")
    limits: list[str] = Field(default_factory=list)


class OperatorParams(Params):
    acks: list[AckAt] = Field(default_factory=list)


class Operator(Agent):
    """An operator who acknowledges at given times, as the interface agent passes on a verified one."""

    Params = OperatorParams
    loop = 20.0

    async def setup(self) -> None:
        self.pending = sorted(self.params.acks, key=lambda a: a.at)  # type: ignore[attr-defined]

    def step(self) -> None:
        now = self.ctx.now()
        while self.pending and self.pending[0].at <= now + 1e-9:
            ack = self.pending.pop(0)
            self.ctx.publish("command/ack", Acknowledge(t=now, by="test-operator", limits=ack.limits))


class SetpointsParams(Params):
    variable: str = "depth"
    values: list[float] = Field(min_length=1, description="proposed in turn, each for period_s")
    period_s: float = Field(1e9, gt=0.0)


class Setpoints(Agent):
    """A script that keeps proposing setpoints, as a decision agent would: ``values`` in turn."""

    Params = SetpointsParams
    loop = "slow"

    def step(self) -> None:
        p: SetpointsParams = self.params  # type: ignore[assignment]
        now = self.ctx.now()
        value = p.values[int(now / p.period_s + 1e-9) % len(p.values)]
        self.ctx.publish(f"setpoint/{p.variable}", Setpoint(t=now, variable=p.variable, value=value, source="script"))


class PilotParams(ActionParams):
    kp: float = Field(8.0, description="N/m")
    kd: float = Field(20.0, description="N s/m")
    limit: float = Field(8.0, description="N")


class DepthPilot(ActionAgent):
    """A tiny depth autopilot on the OpenROV's heave demand (PD on the best depth representation)."""

    Params = PilotParams
    actuators = {"heave": 0.0}

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        return {"depth": SetpointRange(0.0, 100.0, "m")}

    def control(self, now: float, dt: float) -> dict[str, float]:
        p: PilotParams = self.params  # type: ignore[assignment]
        target = self.setpoints.get("depth")
        rep = self.ctx.reps.best("depth", max_age=1.0)
        if target is None or rep is None:
            return dict(self.actuators)
        error = target - float(rep.value["depth"])  # type: ignore[arg-type]
        heave = p.kp * error - p.kd * float(rep.value["rate"])  # type: ignore[arg-type]
        return {"heave": max(-p.limit, min(p.limit, heave))}


class DeafCommands(Agent):
    """Fixed actuator commands (and timed steps), as ``constant-commands`` gives them, but deaf to the envelope:
    a faulty driver that carries the vehicle through every stage of a limit. Not an action agent, so a mission
    file with a safety section would refuse it."""

    Params = ConstantParams
    loop = "fast"
    actuates = True

    async def setup(self) -> None:
        self.current = dict(self.params.commands)  # type: ignore[attr-defined]
        self.pending = sorted(self.params.steps, key=lambda s: s.at)  # type: ignore[attr-defined]

    def step(self) -> None:
        now = self.ctx.now()
        while self.pending and self.pending[0].at <= now + 1e-9:
            self.current.update(self.pending.pop(0).commands)
        for name, value in self.current.items():
            self.ctx.publish(f"actuator/{name}", make_command(now, float(value), self.ctx.name))


class StreamParams(Params):
    values: list[Any] = Field(default_factory=list)


class BadDepth(Agent):
    """Depth representations whose value is missing, not a number, then a real depth beyond the limit."""

    Params = StreamParams
    loop = 10.0

    async def setup(self) -> None:
        self.k = 0

    def step(self) -> None:
        values = self.params.values  # type: ignore[attr-defined]
        self.ctx.represent("depth", {"depth": values[self.k % len(values)], "rate": 0.0}, 0.9)
        self.k += 1


@pytest.fixture(scope="module")
def safety_registry() -> Registry:
    registry = Registry.from_entry_points()
    for name, cls in (("test-operator", Operator), ("test-setpoints", Setpoints), ("test-depth-pilot", DepthPilot),
                      ("test-bad-depth", BadDepth), ("test-deaf-commands", DeafCommands)):
        registry.register("agents", name, cls)
    return registry


# -- running and reading back ------------------------------------------------------------------------

class Run:
    """One recorded mission: safety states, events, truth, representations, samples, actuators."""

    def __init__(self, record: Path, result: Any) -> None:
        self.result = result
        self.states: list[dict[str, Any]] = []
        self.events: list[dict[str, Any]] = []
        self.truth: list[tuple[float, list[float]]] = []
        self.reps: dict[str, list[dict[str, Any]]] = {}
        self.samples: dict[str, list[dict[str, Any]]] = {}
        self.actuators: dict[str, list[dict[str, Any]]] = {}
        for topic, _, msg in read_json(record):
            parts = topic.split("/")
            category = parts[2]
            if category == "safety":
                self.states.append(msg)
            elif category == "event":
                self.events.append(msg)
            elif category == "truth":
                self.truth.append((msg["t"], msg["eta"]))
            elif category == "rep":
                self.reps.setdefault(parts[3], []).append(msg)
            elif category == "sensor":
                self.samples.setdefault(parts[3], []).append(msg)
            elif category == "actuator":
                self.actuators.setdefault(parts[3], []).append(msg)

    def transitions(self) -> list[tuple[float, str]]:
        out: list[tuple[float, str]] = []
        for s in self.states:
            if not out or out[-1][1] != s["level"]:
                out.append((s["t"], s["level"]))
        return out

    def first(self, level: str) -> dict[str, Any]:
        return next(s for s in self.states if s["level"] == level)

    def level_at(self, t: float) -> str:
        return [s for s in self.states if s["t"] <= t + 1e-9][-1]["level"]

    def safety(self, kind: str) -> list[dict[str, Any]]:
        return [e for e in self.events if e["kind"] == kind]

    def z(self, t: float) -> float:
        return min(self.truth, key=lambda x: abs(x[0] - t))[1][2]


def run_mission(tmp_path: Path, registry: Registry, spec: dict[str, Any], name: str = "safety") -> Run:
    record = tmp_path / f"{name}.mcap"
    mission = Mission.model_validate({"name": name, "network": {"listen": [endpoint()]}, "record": str(record),
                                      **spec})
    result = asyncio.run(Runtime(mission, registry).run())
    assert result.status == "succeeded", result.reasons
    assert all(a.restarts == 0 and not a.error for a in result.agents), [(a.name, a.error) for a in result.agents]
    return Run(record, result)


def onset(reps: list[dict[str, Any]], exceeded: Any, after: float = 0.0) -> float:
    """The stamp of the first representation of the run of exceeding ones that ends in a response."""
    start = None
    for r in reps:
        if r["stamp"] < after:
            continue
        if exceeded(r):
            start = r["stamp"] if start is None else start
        else:
            start = None
        if start is not None and r["stamp"] - start >= 1.0 - 1e-9:
            return start
    raise AssertionError("never exceeded for 1 s")


def rov(**params: Any) -> dict[str, Any]:
    return {"type": "openrov", "name": "rov1", **({"params": params} if params else {})}


# -- max depth: graded, persistent, latched, acknowledged --------------------------------------------

DEPTH_LIMIT = 3.0  # m; warn at 2.7 (90 %), hold at 3.0, surface at 4.0 (+1 m margin), clear below 2.5 / 2.2


@pytest.fixture(scope="module")
def depth_run(tmp_path_factory: pytest.TempPathFactory, safety_registry: Registry) -> Run:
    # down at 6 N (0.31 m/s) until 15 s, then up: beyond 2.7, 3 and 4 m, back through 2.5 m at about 23 s
    return run_mission(tmp_path_factory.mktemp("depth"), safety_registry, {
        "vehicle": rov(), "clock": {"until": 32},
        "agents": [
            {"type": "test-deaf-commands", "params": {"commands": {"heave": 6.0},
                                                      "steps": [{"at": 15.0, "commands": {"heave": -6.0}}]}},
            {"type": "depth-from-pressure"}, {"type": "heading-from-imu"},
            {"type": "test-operator", "params": {"acks": [{"at": 19.0, "limits": ["max_depth"]}, {"at": 28.0}]}}],
        "safety": {"max_depth": DEPTH_LIMIT}}, "depth")


@pytest.mark.mission
def test_max_depth_responds_in_grades_after_its_persistence(depth_run):
    run = depth_run
    depth = run.reps["depth"]
    levels = [level for _, level in run.transitions()]
    assert levels[:4] == ["nominal", "warn", "hold", "surface"]
    for level, threshold in (("warn", 2.7), ("hold", 3.0), ("surface", 4.0)):
        start = onset(depth, lambda r, x=threshold: r["value"]["depth"] >= x)
        state = run.first(level)
        # the response comes at the sample that completes the 1 s window, not at the next 2 Hz tick
        assert state["t"] == pytest.approx(start + 1.0, abs=1e-6), (level, state["t"], start)
        event = next(e for e in run.safety("safety.max_depth") if e["data"]["level"] == level)
        assert event["t"] == state["t"] and event["data"]["onset"] == pytest.approx(start)
        assert event["severity"] == ("warning" if level == "warn" else "critical")
    assert run.first("hold")["latched"] == ["max_depth"]


@pytest.mark.mission
def test_max_depth_overrides_hold_inside_the_envelope_then_surface(depth_run):
    hold, surface = depth_run.first("hold"), depth_run.first("surface")
    heading = hold["override"]["heading"]
    assert hold["override"] == {"depth": DEPTH_LIMIT - 2 * 0.5, "heading": heading, "speed": 0.0}
    assert abs(heading) < 0.1  # the OpenROV starts facing north and nothing turns it
    assert surface["override"] == {"depth": 0.0, "heading": heading, "speed": 0.0}  # the held heading is kept


@pytest.mark.mission
def test_max_depth_stays_latched_until_cleared_and_acknowledged(depth_run):
    run = depth_run
    # the condition clears only past the hysteresis band: every stage in force is back below 3.0 - 0.5 m
    (cleared,) = [e for e in run.safety("safety.cleared") if e["data"].get("awaiting_ack")]
    below_clear = next(r["stamp"] for r in run.reps["depth"] if r["stamp"] > 15.0 and r["value"]["depth"] < 2.5)
    assert cleared["t"] == pytest.approx(below_clear, abs=1e-6) and cleared["data"]["level"] == "surface"
    # the ack at 19 s names max_depth while it is still deeper than 2.5 m: refused, with the reason
    assert run.z(19.0) > 3.0
    (refused,) = run.safety("safety.ack_refused")
    assert refused["t"] == 19.0 and "max_depth: the condition still holds, depth" in refused["text"]
    assert refused["text"].endswith("it clears below 2.5 m")
    assert below_clear < 27.0 and run.level_at(19.0) == run.level_at(27.95) == "surface"  # latched after clearing
    # the ack at 28 s (no limits named: every cleared one) releases it
    (ack,) = run.safety("safety.acknowledged")
    assert ack["t"] == 28.0 and ack["data"]["limits"] == ["max_depth"]
    released = [s for s in run.states if s["t"] == 28.0][-1]  # published at once, after that tick's state
    assert released["level"] == "nominal" and released["latched"] == [] and released["override"] == {}
    assert {s["level"] for s in run.states if s["t"] > 28.0} == {"nominal"}


@pytest.mark.mission
def test_a_value_hovering_at_a_threshold_does_not_flap(tmp_path, safety_registry):
    # the depth hovers across the warning depth (setpoints 2.6 and 2.8 m in turn, every 4 s); the warning
    # has no persistence here, so only the hysteresis (0.5 m) keeps it from following every crossing of 2.7 m
    run = run_mission(tmp_path, safety_registry, {
        "vehicle": rov(), "clock": {"until": 45},
        "agents": [{"type": "depth-from-pressure"},
                   {"type": "test-setpoints", "params": {"values": [2.6, 2.8], "period_s": 4.0}},
                   {"type": "test-depth-pilot"}],
        "safety": {"max_depth": {"limit_m": DEPTH_LIMIT, "persist_s": 0.0}}}, "hover")
    depth = [(r["stamp"], r["value"]["depth"]) for r in run.reps["depth"] if r["stamp"] >= 15.0]
    crossings = sum(1 for (_, a), (_, b) in zip(depth, depth[1:]) if (a < 2.7) != (b < 2.7))
    assert crossings >= 5 and min(d for _, d in depth) > 2.2 and max(d for _, d in depth) < DEPTH_LIMIT
    assert [level for _, level in run.transitions()] == ["nominal", "warn"]
    assert len(run.safety("safety.max_depth")) == 1 and not run.safety("safety.cleared")


# -- leak: a glitch does nothing; a leak surfaces within its persistence --------------------------------

@pytest.mark.mission
@pytest.mark.parametrize("source", ["sensor", "danger-event"])
def test_leak_surfaces_within_its_persistence_and_a_glitch_does_nothing(tmp_path, safety_registry, source):
    leak = {"sensor": True, "events": False} if source == "sensor" else {"sensor": False, "events": True}
    run = run_mission(tmp_path, safety_registry, {
        "vehicle": {**rov(sensors={"leak": {"housing": {"leak_start_s": 12.0}},
                                   "internal_pressure": {"housing": {"leak_start_s": 12.0}}}),
                    "faults": [{"sensor": "leak", "type": "spike", "start": 5.0, "end": 5.5, "magnitude": 3.0}]},
        "clock": {"until": 20},
        "agents": [{"type": "constant-commands", "params": {"commands": {"heave": 4.0}}},
                   {"type": "depth-from-pressure"}, {"type": "heading-from-imu"}, {"type": "diagnostic"}],
        "safety": {"leak": leak}}, f"leak-{source}")
    wet = [s["t"] for s in run.samples["leak"] if s["detected"]]
    assert wet[0] == 5.0 and wet[1] >= 13.0  # one glitch sample, then the real leak
    surface = run.first("surface")
    if source == "sensor":
        # two wet samples of the 1 Hz detector: 1.0 s of persistence; the glitch was one sample
        assert surface["t"] == pytest.approx(wet[1] + 1.0)
    else:
        (danger,) = [e for e in run.events if e["kind"] == "danger.leak"]
        assert surface["t"] == danger["t"]  # debounced by the diagnostic agent: acted on at once
    assert [level for _, level in run.transitions()] == ["nominal", "surface"]
    assert surface["override"]["depth"] == 0.0 and surface["latched"] == ["leak"]
    (event,) = run.safety("safety.leak")
    assert event["severity"] == "critical" and event["t"] == surface["t"]


# -- battery: warn, surface, then the critical response -------------------------------------------------

@pytest.mark.mission
def test_battery_grades_on_state_of_charge(tmp_path, safety_registry):
    # soc(t) = 0.325 - 0.01 t (60 W from 1.667 Wh), sampled at 1 Hz without gauge noise
    run = run_mission(tmp_path, safety_registry, {
        "vehicle": rov(sensors={"battery": {"initial_soc": 0.325, "capacity_wh": 60.0 / 36.0, "soc_noise": 0.0}}),
        "clock": {"until": 30},
        "agents": [{"type": "depth-from-pressure"}],
        "safety": {"battery": {"critical_response": "all_stop"}}}, "battery")
    # first samples below 0.3, 0.2 and 0.1 at 3, 13 and 23 s; 5 s of persistence each
    assert run.transitions() == [(0.0, "nominal"), (8.0, "warn"), (18.0, "surface"), (28.0, "all_stop")]
    assert run.first("all_stop")["override"] == {}
    assert [e["data"]["level"] for e in run.safety("safety.battery")] == ["warn", "surface", "all_stop"]


@pytest.mark.mission
def test_the_diagnostic_agents_battery_alarm_does_not_move_the_envelopes_thresholds(tmp_path, safety_registry):
    """The diagnostic agent raises danger.low_battery below its own 0.25; the envelope surfaces below its 0.2
    all the same (the event's state of charge is read against the envelope's stages), not at 0.25."""
    # soc(t) = 0.325 - 0.005 t: below 0.25 from 15 s (the diagnostic's alarm 5 s later, at soc 0.22), at the
    # envelope's 0.2 at 25 s: it surfaces after its own 5 s (it did at the diagnostic's alarm, 21 s, before)
    run = run_mission(tmp_path, safety_registry, {
        "vehicle": rov(sensors={"battery": {"initial_soc": 0.325, "capacity_wh": 60.0 / 18.0, "soc_noise": 0.0}}),
        "clock": {"until": 40},
        "agents": [{"type": "depth-from-pressure"}, {"type": "diagnostic"}],
        "safety": {"battery": {}}}, "battery")
    alarm = next(e for e in run.events if e["kind"] == "danger.low_battery")
    assert 21.0 <= alarm["t"] <= 22.0 and 0.21 < alarm["data"]["soc"] < 0.225
    assert run.transitions() == [(0.0, "nominal"), (10.0, "warn"), (30.0, "surface")]


# -- an action agent obeys the override and all_stop end to end -----------------------------------------

@pytest.mark.mission
def test_an_action_agent_surfaces_on_the_override_and_stops_at_all_stop(tmp_path, safety_registry):
    run = run_mission(tmp_path, safety_registry, {
        "vehicle": rov(sensors={"leak": {"housing": {"leak_start_s": 15.0}}}), "clock": {"until": 45},
        "agents": [{"type": "depth-from-pressure"}, {"type": "heading-from-imu"},
                   {"type": "test-setpoints", "params": {"values": [4.0]}},
                   {"type": "test-depth-pilot", "name": "pilot"}],
        "safety": {"leak": True, "mission_time": {"limit_s": 40.0, "response": "all_stop"}}}, "obey")
    surface, stop = run.first("surface"), run.first("all_stop")
    assert 15.0 < surface["t"] <= 15.0 + 0.5 + 1.0 + 1.0  # probe wet after 0.5 s, two 1 Hz samples
    assert abs(run.z(surface["t"]) - 4.0) < 0.2  # it was holding the script's 4 m
    assert run.z(stop["t"]) < 0.3  # the override beat the script's 4 m: it surfaced
    assert stop["t"] == 40.0 and any(r.startswith("mission_time: all_stop") for r in stop["reasons"])
    heave = run.actuators["heave"]
    assert min(c["value"] for c in heave if surface["t"] < c["t"] < surface["t"] + 2.0) < -1.0  # up
    after = [c["value"] for c in heave if c["t"] >= stop["t"]]
    assert after and all(v == 0.0 for v in after)  # the pilot's safe state, nothing else


# -- depth on the remaining estimate; the operating region (torpedo) ------------------------------------

@pytest.fixture(scope="module")
def torpedo_run(tmp_path_factory: pytest.TempPathFactory, safety_registry: Registry) -> Run:
    return run_mission(tmp_path_factory.mktemp("torpedo"), safety_registry, {
        "vehicle": {"type": "torpedo", "name": "auv1", "rate_hz": 20,
                    "params": {"initial": {"position": [0, 0, 3]}, "sensors": {"imu": {"rate_hz": 20}}},
                    "faults": [{"sensor": "pressure", "type": "stuck", "start": 8, "end": 60}]},
        "environment": {"seed": 4, "bottom_depth": 40}, "clock": {"until": 36, "fast_hz": 20},
        "agents": [
            {"type": "test-deaf-commands", "params": {"commands": {"n_rpm": 1500, "rudder_rad": 0.0,
                                                                   "stern_plane_rad": 0.08}}},
            {"type": "depth-from-pressure"}, {"type": "ahrs"}, {"type": "velocity-from-dvl"},
            {"type": "navigation"}, {"type": "diagnostic"}],
        "safety": {"max_depth": {"limit_m": 6.0, "margin_m": None},
                   "region": {"north_m": [-50.0, 18.0], "east_m": [-50.0, 50.0], "margin_m": 4.0},
                   "hold_speed_m_s": 0.5, "surface_speed_m_s": 1.0, "hold_position": False}}, "torpedo")


@pytest.mark.mission
def test_depth_limit_works_on_navigation_when_the_pressure_sensor_is_stuck(torpedo_run):
    run = torpedo_run
    invalid = [e for e in run.events if e["kind"] == "sensor.stuck"]
    assert invalid and invalid[0]["t"] <= 10.0  # the diagnostic agent invalidated the stuck depth
    stuck = [r["value"]["depth"] for r in run.reps["depth"] if r["stamp"] > 9.0]
    assert max(stuck) < 3.0  # the pressure-derived depth never saw the dive
    (hold,) = [e for e in run.safety("safety.max_depth") if e["data"]["level"] == "hold"]
    assert "navigation" in hold["text"] and "depth invalid" in hold["text"]
    nav = [r for r in run.reps["navigation"] if r["stamp"] > 10.0]
    start = onset(nav, lambda r: r["value"]["z"] >= 6.0)
    assert hold["t"] == pytest.approx(start + 1.0, abs=1e-6)
    assert abs(run.z(start) - 6.0) < 0.2  # the remaining estimate is good to a few cm


@pytest.mark.mission
def test_region_holds_at_the_boundary_then_surfaces_beyond_the_margin(torpedo_run):
    run = torpedo_run
    events = {e["data"]["level"]: e for e in run.safety("safety.region")}
    nav = run.reps["navigation"]
    for level, north in (("warn", 13.0), ("hold", 18.0), ("surface", 22.0)):
        start = onset(nav, lambda r, x=north: r["value"]["x"] >= x)
        assert events[level]["t"] == pytest.approx(start + 1.0, abs=1e-6), level
    surface = run.first("surface")
    assert surface["override"]["depth"] == 0.0 and surface["override"]["speed"] == 1.0
    hold = next(s for s in run.states if s["level"] == "hold")
    assert hold["override"]["speed"] == 0.5 and "north" not in hold["override"]  # steerage speed, no station
    assert hold["override"]["depth"] == 6.0 - 2 * 0.5  # inside the depth envelope
    assert sorted(run.states[-1]["latched"]) == ["max_depth", "region"]


# -- loss of adhesion: all stop -------------------------------------------------------------------------

@pytest.mark.mission
def test_loss_of_adhesion_stops_everything(tmp_path, safety_registry):
    import yaml  # noqa: PLC0415

    from conftest import MISSIONS  # noqa: PLC0415

    spec = yaml.safe_load((MISSIONS / "diagnostics-adhesion.yaml").read_text())
    for key in ("name", "network", "description"):
        spec.pop(key, None)
    run = run_mission(tmp_path, safety_registry, {**spec, "safety": {"adhesion": True}}, "adhesion")
    (danger,) = [e for e in run.events if e["kind"] == "danger.adhesion"]
    stop = run.first("all_stop")
    assert stop["t"] == danger["t"] and stop["override"] == {} and stop["latched"] == ["adhesion"]
    assert run.transitions() == [(0.0, "nominal"), (danger["t"], "all_stop")]


# -- bad input and parameters ---------------------------------------------------------------------------

def test_malformed_representation_values_are_no_measurement(tmp_path, safety_registry):
    run = run_mission(tmp_path, safety_registry, {
        "vehicle": {"type": "idle"}, "clock": {"until": 6},
        "agents": [{"type": "test-bad-depth", "params": {"values": [None, "deep", [1, 2], 9.0]}}],
        "safety": {"max_depth": {"limit_m": 5.0, "persist_s": 0.0, "lost_s": None}}}, "bad")
    assert run.first("surface")["t"] == 0.3  # the first real value (9 m, beyond 5 + 1 m) acts; the rest is ignored
    assert len(run.states) >= 12  # published on every 2 Hz tick and on change


def test_safety_params_shorthands_and_refusals():
    p = SafetyParams.model_validate({"max_depth": 30, "leak": True, "battery": False, "mission_time": 600})
    assert p.max_depth == MaxDepth(limit_m=30.0) and p.leak is not None and p.battery is None
    assert p.mission_time is not None and p.mission_time.limit_s == 600.0
    for bad in ({"max_depth": {"limit_m": 10, "warn_m": 12}}, {"region": {"north_m": [0, 10], "radius_m": 5}},
                {"region": {"centre_m": [0, 0]}}, {"max_depth": True}, {"leak": {"nosuch": 1}},
                {"battery": {"low_soc": 0.05}}):
        with pytest.raises(ValidationError):
            SafetyParams.model_validate(bad)
    circle = Region(centre_m=(10.0, 0.0), radius_m=5.0)
    assert circle.distance(10.0, 8.0) == pytest.approx(3.0) and circle.distance(10.0, 0.0) == pytest.approx(-5.0)
    box = Region(north_m=(-10.0, 10.0))
    assert box.distance(12.0, 1e6) == pytest.approx(2.0) and box.distance(7.0, 0.0) == pytest.approx(-3.0)


def test_a_mission_file_with_bad_safety_limits_is_refused_with_the_field(write_mission):
    path = write_mission("""
        name: bad-safety
        vehicle: {type: openrov}
        clock: {until: 5}
        safety: {max_depth: {limit_m: 30, persist: 2}}
        """)
    proc = run_cli("validate", str(path))
    assert proc.returncode == 2 and "safety" in proc.stderr and "persist" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
    assert math.isfinite(MaxDepth(limit_m=1.0).limit_m)


# -- a crashed envelope keeps its latched responses ---------------------------------------------------

class CrashOnceParams(SafetyParams):
    crash_at: float = Field(18.0, description="s")


class CrashingEnvelope(SafetyEnvelope):
    """The real envelope, made to crash once at ``crash_at`` (the runtime restarts it)."""

    Params = CrashOnceParams

    def step(self) -> None:
        if self.ctx.now() >= self.params.crash_at and not self.ctx.stash.get("crashed"):  # type: ignore[attr-defined]
            self.ctx.stash["crashed"] = True
            raise RuntimeError("injected crash")
        super().step()


@pytest.mark.mission
def test_a_restarted_envelope_keeps_its_latched_responses(tmp_path):
    registry = Registry.from_entry_points()
    registry.register("agents", "crashing-envelope", CrashingEnvelope)
    registry.register("agents", "test-deaf-commands", DeafCommands)
    record = tmp_path / "crash.mcap"
    mission = Mission.model_validate({
        "name": "crash", "network": {"listen": [endpoint()]}, "record": str(record), "vehicle": rov(),
        "clock": {"until": 26},
        "agents": [
            {"type": "test-deaf-commands", "params": {"commands": {"heave": 6.0},
                                                      "steps": [{"at": 15.0, "commands": {"heave": -6.0}}]}},
            {"type": "depth-from-pressure"}, {"type": "heading-from-imu"},
            {"type": "crashing-envelope", "name": "envelope", "params": {"max_depth": DEPTH_LIMIT}}]})
    result = asyncio.run(Runtime(mission, registry).run())
    envelope = next(a for a in result.agents if a.name == "envelope")
    assert envelope.restarts == 1 and "injected crash" in envelope.error
    run = Run(record, result)
    restarted = run.safety("safety.restarted")
    assert len(restarted) == 1 and restarted[0]["data"]["latched"] == ["max_depth"]
    # latched at 'surface' (beyond 4 m) before the crash; the condition clears at about 23 s, and with no
    # acknowledgement the restarted envelope still says surface at the end
    assert run.level_at(17.9) == "surface" and run.level_at(25.9) == "surface"
    assert run.z(25.9) < 2.0


@pytest.mark.mission
def test_an_envelope_gone_silent_is_reported_by_the_action_agents(tmp_path, safety_registry):
    registry = Registry.from_entry_points()
    for name, cls in (("test-setpoints", Setpoints), ("test-depth-pilot", DepthPilot),
                      ("crashing-envelope", CrashingEnvelope)):
        registry.register("agents", name, cls)
    record = tmp_path / "silent.mcap"
    mission = Mission.model_validate({
        "name": "silent", "network": {"listen": [endpoint()]}, "record": str(record), "vehicle": rov(),
        "clock": {"until": 16},
        "agents": [{"type": "depth-from-pressure"}, {"type": "test-setpoints", "params": {"values": [2.0]}},
                   {"type": "test-depth-pilot", "name": "pilot"},
                   {"type": "crashing-envelope", "name": "envelope", "on_crash": "ignore",
                    "params": {"max_depth": 30, "crash_at": 8.0}}]})
    result = asyncio.run(Runtime(mission, registry).run())
    run = Run(record, result)
    silent = run.safety("safety.envelope_silent")
    # the last state was published on the slow tick of 7.5 s; silent once 3 s have passed without one
    assert [e["source"] for e in silent] == ["pilot"] and 10.5 < silent[0]["t"] <= 10.6
    assert silent[0]["severity"] == "error" and silent[0]["data"]["level"] == "nominal"
    assert abs(run.z(15.9) - 2.0) < 0.3  # nominal stays nominal: the pilot goes on holding its depth
