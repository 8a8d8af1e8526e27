"""The torpedo autopilot on the torpedo plant, through noisy sensors and the perception agents.

Each run is the real runtime (simulated clock, a Zenoh peer on its own loopback port) with the
``torpedo`` plant, ``depth-from-pressure``, ``attitude-from-imu``, ``velocity-from-dvl`` and the
autopilot; the setpoints come from :class:`ScriptedSetpoints` below, which can also publish what a
broken behaviour would (NaN, out of range) and fall silent. Everything is measured from the recording:
truth for the responses, the autopilot's own commands and events for the rest.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from pydantic import Field

from agents.action.torpedo_autopilot import STEADY_RPM_PER_MPS
from eaauvs import RateLoop
from eaauvs import Agent, Params, Registry, Runtime
from eaauvs._messages import Setpoint
from eaauvs._mission import Mission
from eaauvs._recording import read_json

from conftest import endpoint

# -- the setpoint source --------------------------------------------------------------------------------------


class ScriptParams(Params):
    steps: dict[str, list[tuple[float, float | str]]] = Field(
        default_factory=dict, description="variable -> [[t (s), value], ...], each held from its t; a value "
                                          "'nan', 'inf' or '-inf' publishes that non-finite number")
    end: dict[str, float] = Field(default_factory=dict, description="variable -> s after which it falls silent")


class ScriptedSetpoints(Agent):
    """Publishes ``Setpoint``s at 4 Hz (the slow loop's rate of a decision agent), as a behaviour would."""

    Params = ScriptParams
    loop = 4.0

    def step(self) -> None:
        p: ScriptParams = self.params  # type: ignore[assignment]
        now = self.ctx.now()
        for var, table in p.steps.items():
            if now > p.end.get(var, math.inf) + 1e-9:
                continue
            current = [v for t, v in table if t <= now + 1e-9]
            if current:
                value = float(current[-1])
                self.ctx.publish(f"setpoint/{var}", Setpoint(t=now, variable=var, value=value, behaviour="script"))


def registry() -> Registry:
    reg = Registry.from_entry_points()
    reg.register("agents", "scripted-setpoints", ScriptedSetpoints, __name__)
    return reg


def simulate(tmp: Path, vehicle: dict[str, Any], agents: list[dict[str, Any]], until: float, *,
             environment: dict[str, Any] | None = None, seed: int = 3) -> SimpleNamespace:
    """Run a mission in this process; return the recording, decoded."""
    mission = Mission.model_validate({
        "name": "autopilot-test", "vehicle": {"name": "v1", **vehicle},
        "environment": {"seed": seed, **(environment or {})},
        "clock": {"until": until, "fast_hz": 50}, "network": {"listen": [endpoint()]}, "agents": agents})
    record = tmp / "run.mcap"
    result = asyncio.run(Runtime(mission, registry(), record=record).run())
    assert result.status == "succeeded", result.reasons
    truth, events, commands = [], [], {}
    for topic, _, msg in read_json(record):
        kind = topic.split("/")[2]
        if kind == "truth":
            truth.append(msg)
        elif kind == "event":
            events.append(msg)
        elif kind == "actuator":
            commands.setdefault(topic.split("/")[3], []).append(msg)
    return SimpleNamespace(
        t=np.array([d["t"] for d in truth]), eta=np.array([d["eta"] for d in truth]),
        nu=np.array([d["nu"] for d in truth]), state=[d["state"] for d in truth], events=events,
        commands=commands)


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float) -> float:
    """The first time after which |y - target| stays within band (inf if it never does)."""
    outside = np.nonzero(np.abs(y - target) > band)[0]
    if len(outside) == 0:
        return float(t[0])
    return float(t[outside[-1] + 1]) if outside[-1] + 1 < len(t) else math.inf


def events_of(run: SimpleNamespace, kind: str, source: str = "autopilot") -> list[dict[str, Any]]:
    return [e for e in run.events if e["kind"] == kind and e["source"] == source]


PERCEPTION = [{"type": "depth-from-pressure"}, {"type": "attitude-from-imu"}, {"type": "velocity-from-dvl"}]
TORPEDO = {"type": "torpedo", "params": {"initial": {"position": [0, 0, 5], "nu": [1.5, 0, 0, 0, 0, 0]}}}
# Prestero's REMUS is 9 N buoyant: to hold depth it flies about 4 deg nose down with the planes near -8 deg,
# whose drag caps its speed near 1.24 m/s even at 1525 rpm. The step responses at 1.5 m/s are therefore
# measured on the neutral hull (buoyancy: null), as are the fault runs; test_buoyant_hull_holds_depth
# runs the buoyant default.
NEUTRAL_TORPEDO = {"type": "torpedo", "params": {**TORPEDO["params"], "buoyancy": None}}
SEA = {"bottom_depth": 60.0}  # within the DVL's 80 m: bottom lock all along
DEPTH_STEP_AT, HEADING_STEP_AT = 10.0, 70.0


@pytest.fixture(scope="module")
def steps(tmp_path_factory):
    """Cruise at 1.5 m/s and 5 m (neutral hull); a 10 m depth step at 10 s; a 90 deg heading step at 70 s."""
    script = {"speed": [(0.0, 1.5)], "depth": [(0.0, 5.0), (DEPTH_STEP_AT, 15.0)],
              "heading": [(0.0, 0.0), (HEADING_STEP_AT, math.pi / 2)]}
    return simulate(tmp_path_factory.mktemp("steps"), NEUTRAL_TORPEDO,
                    [*PERCEPTION, {"type": "torpedo-autopilot", "name": "autopilot"},
                     {"type": "scripted-setpoints", "params": {"steps": script}}], 110.0, environment=SEA)


@pytest.mark.mission
def test_depth_step_settles_without_overshoot(steps):
    window = (steps.t >= DEPTH_STEP_AT) & (steps.t < HEADING_STEP_AT)
    t, z = steps.t[window], steps.eta[window, 2]
    overshoot = z.max() - 15.0
    settle = settling_time(t, z, 15.0, 0.2) - DEPTH_STEP_AT
    print(f"depth step 5 -> 15 m: overshoot {overshoot:.3f} m, settled within 0.2 m after {settle:.1f} s")
    assert overshoot < 0.5  # the autopilot's specified bound
    assert overshoot < 0.15  # what it does (about 0.05 m)
    assert settle < 30.0  # about 23 s: 10 m at 1.5 m/s sin(20 deg) takes 20 s
    pitch = np.degrees(steps.eta[window, 4])
    assert pitch.min() > -20.0 - 3.0  # the pitch command's limit, plus the inner loop's lag
    tail = (steps.t >= 60.0) & (steps.t < HEADING_STEP_AT)
    assert np.max(np.abs(steps.eta[tail, 2] - 15.0)) < 0.05  # held


@pytest.mark.mission
def test_heading_step_settles_within_thirty_seconds(steps):
    window = steps.t >= HEADING_STEP_AT
    t = steps.t[window]
    psi = np.degrees(np.unwrap(steps.eta[window, 5]))
    overshoot = psi.max() - 90.0
    settle = settling_time(t, psi, 90.0, 2.0) - HEADING_STEP_AT
    print(f"heading step 0 -> 90 deg: overshoot {overshoot:.2f} deg, settled within 2 deg after {settle:.1f} s")
    assert overshoot < 5.0
    assert settle < 30.0
    assert abs(np.mean(psi[t >= HEADING_STEP_AT + 30.0]) - 90.0) < 0.5
    assert np.max(np.abs(steps.eta[window, 2] - 15.0)) < 0.5  # depth held through the turn


@pytest.mark.mission
def test_turns_the_right_way_with_prestero_rudder_sign(steps):
    k = np.searchsorted(steps.t, HEADING_STEP_AT + 3.0)
    assert steps.state[k]["rudder_rad"] < -math.radians(5.0)  # negative rudder: bow to starboard
    assert steps.nu[k, 5] > 0.0  # turning to starboard, towards 90 deg


@pytest.mark.mission
def test_speed_tracks_and_rpm_within_limits(steps):
    # the shaft starts at rest (1 s lag): 0.14 m/s lost, won back at full rpm, with little thrust to spare
    cruise = (steps.t >= 8.0) & (steps.t < DEPTH_STEP_AT)
    assert np.max(np.abs(steps.nu[cruise, 0] - 1.5)) < 0.04
    assert np.min(steps.nu[:, 0]) > 1.2  # the dive's extra drag (full rpm), won back by the PI
    held = (steps.t >= 50.0) & (steps.t < HEADING_STEP_AT)  # (the turn costs speed at full rpm)
    assert np.mean(steps.nu[held, 0]) == pytest.approx(1.5, abs=0.01)
    rpm = np.array([c["value"] for c in steps.commands["n_rpm"] if c["source"] == "autopilot"])
    assert rpm.max() <= 1525.0 and rpm.min() >= 0.0


@pytest.mark.mission
def test_fins_quiet_and_within_limits(steps):
    limit = math.radians(15.0)
    for name in ("rudder_rad", "stern_plane_rad"):
        values = np.array([c["value"] for c in steps.commands[name] if c["source"] == "autopilot"])
        assert np.max(np.abs(values)) <= limit + 1e-12, name
    held = (steps.t >= 50.0) & (steps.t < HEADING_STEP_AT)
    for name in ("rudder_rad", "stern_plane_rad"):
        fin = np.array([s[name] for s, h in zip(steps.state, held) if h])
        assert math.degrees(np.std(fin)) < 1.0, name  # sensor noise through the gains; no limit cycle


@pytest.mark.mission
def test_commands_every_step_and_safe_last(steps):
    for name in ("n_rpm", "rudder_rad", "stern_plane_rad"):
        cmds = [c for c in steps.commands[name] if c["source"] == "autopilot"]
        assert len(cmds) >= 110 * 50
        assert cmds[-1]["value"] == 0.0 and cmds[-1]["t"] == pytest.approx(110.0)


# -- refusal, staleness, missing measurements -------------------------------------------------------------


@pytest.fixture(scope="module")
def faults(tmp_path_factory):
    """Depth 5 m; from 15 s NaN, 1e6 m and infinity for depth (refused: 5 m held), 5 m again from 19.5 s,
    within the 5 s setpoint timeout; heading goes silent at 20 s; no velocity-from-dvl agent: speed on
    the feed-forward alone."""
    script = {"speed": [(0.0, 1.0)],
              "depth": [(0.0, 5.0), (15.0, "nan"), (16.5, 1.0e6), (18.0, "inf"), (19.5, 5.0)],
              "heading": [(0.0, 0.3)]}
    return simulate(tmp_path_factory.mktemp("faults"), NEUTRAL_TORPEDO,
                    [{"type": "depth-from-pressure"}, {"type": "attitude-from-imu"},
                     {"type": "torpedo-autopilot", "name": "autopilot"},
                     {"type": "scripted-setpoints", "params": {"steps": script, "end": {"heading": 20.0}}}],
                    40.0, environment=SEA)


@pytest.mark.mission
def test_non_finite_and_out_of_range_setpoints_refused_and_last_held(faults):
    refused = events_of(faults, "setpoint.refused")
    assert {e["data"]["variable"] for e in refused} == {"depth"}
    assert refused[0]["t"] == pytest.approx(15.0, abs=0.3)
    assert "holding 5 m" in refused[0]["text"]
    assert [str(e["data"]["value"]) for e in refused] == ["nan", "nan", "1000000.0", "inf", "inf"]  # 1 a second
    assert refused[-1]["data"]["count"] >= 17  # 4 Hz from 15 to 19.25 s: every one refused
    assert not [e for e in events_of(faults, "setpoint.stale") if e["data"]["variable"] == "depth"]
    after = faults.t >= 15.0
    assert np.max(np.abs(faults.eta[after, 2] - 5.0)) < 0.1  # 5 m held throughout


@pytest.mark.mission
def test_stale_heading_setpoint_puts_the_rudder_to_zero(faults):
    stale = events_of(faults, "setpoint.stale")
    assert [e["data"]["variable"] for e in stale] == ["heading"]
    t_stale = stale[0]["t"]
    assert t_stale == pytest.approx(20.0 + 5.0, abs=0.3)  # the last one at 20 s, the 5 s timeout
    rudder = [c for c in faults.commands["rudder_rad"] if c["source"] == "autopilot"]
    before = [c["value"] for c in rudder if 10.0 < c["t"] < 20.0]
    assert max(abs(v) for v in before) > 0.0  # it was steering
    assert all(c["value"] == 0.0 for c in rudder if c["t"] >= t_stale)


@pytest.mark.mission
def test_without_a_surge_measurement_speed_by_feed_forward_said_once(faults):
    ff = events_of(faults, "autopilot.feedforward_only")
    assert len(ff) == 1 and ff[0]["t"] == pytest.approx(0.0, abs=0.05)
    rpm = [c["value"] for c in faults.commands["n_rpm"] if c["source"] == "autopilot" and 1.0 < c["t"] < 40.0]
    assert rpm == pytest.approx([STEADY_RPM_PER_MPS * 1.0] * len(rpm))
    steady = faults.t >= 30.0
    assert np.mean(faults.nu[steady, 0]) == pytest.approx(1.0, abs=0.02)  # the plant's steady relation


@pytest.mark.mission
def test_measurement_stale_goes_to_safe_output_and_back(tmp_path):
    """The pressure sensor drops out for 5 s (and no navigation estimate runs): the depth loop says so, flies
    level on the pitch loop alone, and resumes."""
    vehicle = {**NEUTRAL_TORPEDO, "faults": [{"sensor": "pressure", "type": "dropout", "start": 10.0, "end": 15.0}]}
    run = simulate(tmp_path, vehicle, [*PERCEPTION, {"type": "torpedo-autopilot", "name": "autopilot"},
                                       {"type": "scripted-setpoints",
                                        "params": {"steps": {"speed": [(0.0, 1.5)], "depth": [(0.0, 5.0)]}}}],
                   25.0, environment=SEA)
    stale = events_of(run, "autopilot.measurement_stale")
    resumed = events_of(run, "autopilot.resumed")
    assert [e["data"]["loop"] for e in stale] == ["depth"] and [e["data"]["loop"] for e in resumed] == ["depth"]
    assert 10.0 < stale[0]["t"] <= 10.0 + 0.5 + 0.1 + 0.05  # max_age_depth after the last sample
    assert 15.0 <= resumed[0]["t"] < 15.3
    blind = (run.t >= stale[0]["t"]) & (run.t < resumed[0]["t"])
    assert np.max(np.abs(np.degrees(run.eta[blind, 4]))) < 3.0  # level, not wherever the trim takes it
    assert np.max(np.abs(run.eta[blind, 2] - 5.0)) < 0.5
    assert np.max(np.abs(run.eta[run.t >= 20.0, 2] - 5.0)) < 0.3


@pytest.mark.mission
def test_buoyant_hull_holds_depth_with_its_trim(tmp_path):
    """Prestero's 9 N of buoyancy: a 5 m step at 1.2 m/s; the integrals find the trim, and it holds."""
    script = {"speed": [(0.0, 1.2)], "depth": [(0.0, 5.0), (5.0, 10.0)], "heading": [(0.0, 0.0)]}
    run = simulate(tmp_path, TORPEDO, [*PERCEPTION, {"type": "torpedo-autopilot", "name": "autopilot"},
                                       {"type": "scripted-setpoints", "params": {"steps": script}}],
                   70.0, environment=SEA)
    z = run.eta[:, 2]
    assert z.max() - 10.0 < 0.5
    held = run.t >= 50.0
    assert np.max(np.abs(z[held] - 10.0)) < 0.1
    assert np.mean(run.nu[held, 0]) == pytest.approx(1.2, abs=0.03)
    stern = np.degrees(np.mean([s["stern_plane_rad"] for s, h in zip(run.state, held) if h]))
    pitch = np.degrees(np.mean(run.eta[held, 4]))
    assert -12.0 < stern < -4.0 and -8.0 < pitch < -2.0  # nose down, planes up: the trim that sinks 9 N


# -- the loop alone ------------------------------------------------------------------------------------------


def test_rate_loop_saturates_and_does_not_wind_up():
    loop = RateLoop(kp=1.0, ki=1.0, kd=0.5, out_min=-1.0, out_max=1.0)
    for _ in range(1000):  # a large error for 10 s: saturated, the integral must not grow
        assert loop.update(10.0, 0.0, 0.0, 0.01) == 1.0
    assert loop.integral == pytest.approx(0.0)
    y = 0.0
    for _ in range(2000):  # a first-order plant y' = u - 0.1: the integral takes up the offset
        y += 0.01 * (loop.update(0.5, y, 0.0, 0.01) - 0.1)
    assert y == pytest.approx(0.5, abs=1e-3) and loop.ki * loop.integral == pytest.approx(0.1, abs=1e-3)
    wrap = RateLoop(kp=1.0, ki=0.0, kd=0.0, out_min=-10.0, out_max=10.0, wrap=True)
    assert wrap.update(math.radians(179.0), math.radians(-179.0), 0.0, 0.01) == pytest.approx(math.radians(-2.0))
    assert loop.update(math.nan, 0.0, 0.0, 0.01) == loop.output  # refused: the last command
