"""The Searazor action agents and the setpoint profile, through the real runtime on loopback.

A test-local agent plays the decision layer: it publishes good and bad setpoints, then the safety
envelope's all-stop, at fixed simulated times; the recording then shows what the action agents did.
"""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest

from eaauvs import Agent, Mission, Params, Runtime
from eaauvs._messages import SafetyState, Setpoint
from eaauvs._plot import load_signals
from eaauvs._recording import read_json
from agents.action.setpoint_profile import ProfileParams

from conftest import endpoint

GOOD_THETA = 0.3  # rad
ALL_STOP_AT = 4.0  # s


class Script(Agent):
    """Publishes theta_surface and hull_speed setpoints; a NaN at 1 s, out of range at 2 s; all-stop at 4 s."""

    Params = Params
    loop = "fast"

    def step(self) -> None:
        ctx, now = self.ctx, self.ctx.now()
        theta = math.nan if abs(now - 1.0) < 1e-6 else (5.0 if abs(now - 2.0) < 1e-6 else GOOD_THETA)
        ctx.publish("setpoint/theta_surface", Setpoint(t=now, variable="theta_surface", value=theta, source="script"))
        ctx.publish("setpoint/hull_speed", Setpoint(t=now, variable="hull_speed",
                                                    value=-math.inf if abs(now - 1.5) < 1e-6 else 0.1,
                                                    source="script"))
        if now >= ALL_STOP_AT - 1e-9:
            ctx.publish("safety/state", SafetyState(t=now, level="all_stop", reasons=["test"]))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from eaauvs import Registry

    registry = Registry.from_entry_points()
    registry.register("agents", "test-script", Script)
    path = tmp_path_factory.mktemp("action") / "action.mcap"
    mission = Mission.model_validate({
        "name": "searazor-action", "vehicle": {"type": "searazor", "name": "crawler1", "params": {
            "thrust": 6.0, "ballast_n": 5.5, "r_b": [0.163, 0.0, 0.0], "truth_hz": 100,
            "sensors": {"camera": {"enabled": False}}}},
        "environment": {"seed": 3, "hull": {"inclination_deg": 90, "origin": [0.0, 0.0, 0.0]}},
        "clock": {"until": 6.0}, "network": {"listen": [endpoint()]},
        "agents": [{"type": "hull-attitude"}, {"type": "wheel-odometry"},
                   {"type": "searazor-attitude", "params": {"kp": 4.0, "ki": 1.5, "kd": 0.8}},
                   {"type": "searazor-wheels"}, {"type": "test-script"}],
    })
    result = asyncio.run(Runtime(mission, registry, record=path).run())
    return result, path, load_signals(path)


@pytest.mark.mission
def test_nan_and_out_of_range_setpoints_are_refused_with_an_event_and_the_last_value_held(run):
    result, path, sig = run
    events = [d for topic, _, d in read_json(path) if "/event/setpoint" in topic]
    refused = [e for e in events if e["kind"] == "setpoint.refused"]
    by_var = {(e["data"]["variable"], round(e["t"], 2)) for e in refused}
    assert ("theta_surface", 1.0) in by_var and ("theta_surface", 2.0) in by_var and ("hull_speed", 1.5) in by_var
    nan = next(e for e in refused if e["data"]["variable"] == "theta_surface" and round(e["t"], 2) == 1.0)
    assert nan["severity"] == "warning" and "holding 0.3 rad" in nan["text"] and "nan" in nan["text"]
    assert all(e["source"] == "searazor-attitude" for e in refused if e["data"]["variable"] == "theta_surface")
    # the commands stayed finite and the crawler kept tracking the last valid 0.3 rad
    for name in ("actuator.thruster_angle_rad", "actuator.wheel_left_torque_nm", "actuator.wheel_right_torque_nm"):
        assert np.all(np.isfinite(sig.get(name)[1])), name
    t, theta = sig.get("state.theta_surface_rad")
    held = theta[(t > 2.5) & (t < ALL_STOP_AT)]
    assert np.abs(held - GOOD_THETA).max() < math.radians(3.0)
    tw, w = sig.get("state.wheel_left_speed_rad_s")
    assert abs(np.mean(w[(tw > 2.0) & (tw < ALL_STOP_AT)]) - 0.1 / 0.048) < 0.3  # hull_speed 0.1 m/s held


@pytest.mark.mission
def test_all_stop_puts_every_actuator_to_its_safe_value(run):
    result, path, sig = run
    for name in ("actuator.thruster_angle_rad", "actuator.wheel_left_torque_nm", "actuator.wheel_right_torque_nm"):
        t, v = sig.get(name)
        before = v[(t > 2.5) & (t < ALL_STOP_AT - 0.05)]
        after = v[t >= ALL_STOP_AT + 0.02]  # the envelope's message arrives at 4.0 s; the next tick obeys
        assert np.any(before != 0.0), name
        assert after.size > 50 and np.all(after == 0.0), name
    t, cmd = sig.get("state.thruster_angle_cmd_rad")
    assert np.all(cmd[t >= ALL_STOP_AT + 0.05] == 0.0)  # the plant received the safe value


def test_wheel_references_from_hull_speed_and_turn_rate_and_direct_speeds_take_precedence():
    from agents.action.searazor import SearazorWheels, SearazorWheelsParams

    class Inputs:
        def __init__(self, values):
            self.values = values

        def get(self, var):
            return self.values.get(var)

    agent = object.__new__(SearazorWheels)
    agent.params = SearazorWheelsParams()
    agent.setpoints = Inputs({"hull_speed": 0.3, "turn_rate": 0.5})  # turning to starboard
    refs = agent.references()
    assert refs["left"] == pytest.approx((0.3 + 0.5 * 0.15) / 0.048)
    assert refs["right"] == pytest.approx((0.3 - 0.5 * 0.15) / 0.048)
    agent.setpoints = Inputs({"hull_speed": 0.3, "wheel_right_speed": 2.0})
    assert agent.references() == {"left": pytest.approx(0.3 / 0.048), "right": 2.0}
    agent.setpoints = Inputs({})
    assert agent.references() == {"left": None, "right": None}


def test_profile_constants_steps_and_ramps():
    p = ProfileParams.model_validate({"profile": {
        "a": 1.5, "b": {"steps": [[1.0, 2.0], [3.0, -1.0]]}, "c": {"points": [[0.0, 0.0], [2.0, 4.0]], "end": 5.0}}})
    from agents.action.setpoint_profile import SetpointProfile

    agent = object.__new__(SetpointProfile)
    agent.profile = dict(p.profile)
    assert agent.values(0.5) == {"a": 1.5, "c": 1.0}
    assert agent.values(1.0) == {"a": 1.5, "b": 2.0, "c": 2.0}
    assert agent.values(4.0) == {"a": 1.5, "b": -1.0, "c": 4.0}
    assert agent.values(6.0) == {"a": 1.5, "b": -1.0}


@pytest.mark.parametrize("bad, says", [
    ({"x": {"points": [[1.0, 0.0], [0.5, 1.0]]}}, "times must increase strictly"),
    ({"x": {"points": [[0.0, 0.0]], "steps": [[0.0, 1.0]]}}, "exactly one of 'steps' or 'points'"),
    ({"x": {"points": []}}, "at least one"),
    ({"x": {"steps": [[-1.0, 0.0]]}}, ">= 0 s"),
])
def test_profile_mistakes_are_refused_with_a_sentence(bad, says):
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match=says):
        ProfileParams.model_validate({"profile": bad})
