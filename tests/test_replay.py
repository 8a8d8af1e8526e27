"""``eaauvs replay``: a recording's sensor samples into agents, open loop, and the comparison of their outputs.

A shipped mission is recorded by ``eaauvs run`` in a process of its own; replaying it into the same agents
must reproduce every output byte for byte (the comparison says so, and so do the files, read here without
the comparison's code); into a changed agent the comparison names the key and the first time that differ.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from agents.perception.depth import DepthFromPressure
from eaauvs import Agent, Event
from eaauvs._cli import main
from eaauvs._recording import Recorder, iter_messages
from eaauvs._replay import RecordingReplayError, replay
from eaauvs.testing import agent, assert_differs, assert_identical, behaviour, mission, task, write_mission
from eaauvs.testing import replay as replay_into
from eaauvs.testing import run as run_headless

from conftest import MISSIONS, endpoint, run_cli

pytestmark = [pytest.mark.mission, pytest.mark.slow, pytest.mark.timeout(300)]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> dict[str, Path]:
    """The hull inspection (camera, sonar, diagnostics, the decision agent) and the default dive, 20 s each,
    recorded by ``eaauvs run``."""
    out = {}
    directory = tmp_path_factory.mktemp("recorded")
    for name in ("hull-inspection", "default"):
        record = directory / f"{name}.mcap"
        proc = run_cli("run", str(MISSIONS / f"{name}.yaml"), "--until", "20", "--record", str(record),
                       "--listen", endpoint(), "--no-progress", "--json", timeout=280)
        assert proc.returncode in (0, 1) and record.exists(), proc.stdout + proc.stderr  # 20 s: criteria may fail
        out[name] = record
    return out


def outputs(path: Path, topics: set[str]) -> dict[str, list[tuple[int, bytes]]]:
    """What was recorded on ``topics``, as (time, payload), read without the replay module."""
    found: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics}
    for m in iter_messages(path, topics):
        found[m.topic].append((m.log_time_ns, m.data))
    return found


def test_a_replay_into_the_same_agents_reproduces_their_outputs_exactly(recorded):
    rec = recorded["hull-inspection"]
    proc = run_cli("replay", str(rec), "--agents", str(MISSIONS / "hull-inspection.yaml"), "--compare", "--json")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = json.loads(proc.stdout)
    out = rec.with_name("hull-inspection.replay.mcap")  # beside the recording, by default
    assert result["output"] == str(out) and out.exists()
    assert result["comparison"]["identical"] and result["comparison"]["differences"] == []
    assert result["agents"] == ["hull-attitude", "wheel-odometry", "camera-edges", "altitude-from-sonar",
                                "diagnostic", "searazor-attitude", "searazor-wheels", "decision"]
    assert result["until_s"] == 20.0 and result["status"] == "succeeded" and not result["notes"]
    root = "eaauvs/crawler1"
    compared = set(result["comparison"]["keys"])
    for key in ("rep/hull_edges/camera-edges", "rep/range/altitude-from-sonar", "validity", "event/camera",
                "behaviour/decision", "setpoint/hull_speed", "actuator/wheel_left_torque_nm",
                "health/diagnostic", "process/camera-edges"):
        assert f"{root}/{key}" in compared, key
    # the files agree message for message, read without the comparison's code
    assert f"{root}/sensor/camera" not in compared and f"{root}/health/crawler1" not in compared
    old, new = outputs(rec, compared), outputs(out, compared)
    assert old == new
    assert sum(len(v) for v in old.values()) > 5000

    text = run_cli("replay", str(rec), "--agents", str(MISSIONS / "hull-inspection.yaml"), "--compare",
                   "--until", "8", "--record", str(rec.with_name("first8.mcap")))
    assert text.returncode == 0, text.stdout + text.stderr
    assert re.search(r"^compared \d+ keys before t = 8\.000 s: identical$", text.stdout, re.M), text.stdout


def test_a_changed_parameter_is_reported_with_its_key_and_first_time(recorded, tmp_path):
    changed = tmp_path / "changed.yaml"
    changed.write_text((MISSIONS / "default.yaml").read_text().replace("thrust: 4.0", "thrust: 3.0"))
    proc = run_cli("replay", str(recorded["default"]), "--agents", str(changed), "--compare",
                   "--record", str(tmp_path / "changed.mcap"))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "compared 10 keys up to t = 20.000 s: 1 differs" in proc.stdout, proc.stdout
    # every step's surge command but the last one (the safe state, 0 N either way)
    assert ("actuator/thrust: 1001 of 1002 messages differ, the first at t = 0.000 s (in value); largest numeric "
            "difference 1 in value") in proc.stdout, proc.stdout
    assert "Traceback" not in proc.stderr


class LateBias(DepthFromPressure):
    """depth-from-pressure whose pressure reads 200 Pa high from t = 5 s: a plug-in of this test."""

    def on_sample(self, sample) -> None:
        if sample.t >= 5.0:
            sample = sample.model_copy(update={"pressure": sample.pressure + 200.0})
        super().on_sample(sample)


def default_agents(**replace) -> list:
    specs = [agent("depth-from-pressure"), agent("heading-from-imu"), agent("depth-hold", target=5.0),
             agent("heading-hold", heading_deg=90, thrust=4.0, kp=0.6, kd=0.5, limit=1.2)]
    return [replace.get(s["type"], s) for s in specs]


def default_like(agents: list, plugins: dict | None = None, **sections) -> object:
    """The default mission's vehicle, environment and agents, built in code."""
    return mission(vehicle="openrov", vehicle_name="rov1", name="default", until=60, seed=1, agents=agents,
                   plugins={"late-bias": LateBias, **(plugins or {})},
                   environment={"current": {"speed": 0.05, "direction_deg": 30}}, **sections)


def test_a_changed_agent_is_reported_from_where_it_changed(recorded, tmp_path):
    biased = default_like(default_agents(**{"depth-from-pressure": agent("late-bias", name="depth-from-pressure")}))
    result = replay_into(recorded["default"], biased, plugins={"late-bias": LateBias}, record=tmp_path / "b.mcap")
    d = assert_differs(result, "rep/depth/depth-from-pressure", first_t=5.0)
    assert d.count == 151 and d.recorded == d.replayed == 201  # every depth from 5 s on, at 10 Hz
    assert d.first_field == "value.depth" and d.max_abs is not None and d.max_abs > 0.0
    assert result.comparison.difference("rep/heading/heading-from-imu") is None
    heave = result.comparison.difference("actuator/heave")
    assert heave is not None and heave.first_t > 5.0  # the depth hold reacts after the depth changed
    assert result.comparison.difference("health/depth-from-pressure").first_field == "type"


def test_representations_feed_the_agents_the_file_runs_without_their_producers(recorded, tmp_path):
    actions = default_like(default_agents()[2:])
    fed = replay(recorded["default"], actions, with_reps=True, record=tmp_path / "fed.mcap")
    assert_identical(fed)
    assert fed.agents == ["depth-hold", "heading-hold"]
    assert fed.comparison is not None and "eaauvs/rov1/actuator/heave" in fed.comparison.keys
    assert not any("rep/" in k or "depth-from-pressure" in k for k in fed.comparison.keys)
    starved = replay(recorded["default"], actions, record=tmp_path / "starved.mcap")
    assert not starved.identical and starved.comparison.difference("actuator/yaw") is not None


def test_a_mission_that_ends_with_its_plan_ends_there_again(tmp_path, registry):
    """Its plan ends it before its ``until``: the replay reproduces the end, at the same instant."""
    m = mission(vehicle="openrov", vehicle_name="rov1", until=30, seed=3, clock={"linger": 0.75},
                agents=default_agents(), registry=registry,
                plan=[task("dive", behaviour("hold-depth", depth=2.0), until=3.3)])
    path = write_mission(m, tmp_path / "plan.yaml")
    record = tmp_path / "plan.mcap"
    proc = run_cli("run", str(path), "--record", str(record), "--listen", endpoint(), "--no-progress", "--json")
    assert json.loads(proc.stdout)["sim_time_s"] < 5.0, proc.stdout + proc.stderr
    result = replay(record, path, record=tmp_path / "again.mcap")
    assert_identical(result)
    assert result.status == "succeeded" and "eaauvs/rov1/behaviour/decision" in result.comparison.keys


class FailsAt(Agent):
    """Raises at 3 s: with ``on_crash: fail`` it ends the mission there."""

    loop = 10.0

    def step(self) -> None:
        if self.ctx.now() >= 3.0:
            raise RuntimeError("out of its depth")


def test_a_mission_an_agent_failed_ends_there_again(tmp_path):
    """The crash ends the mission at the instant it happens; the replay's clock must not end it first."""
    m = default_like([*default_agents(), agent("fails-at", on_crash="fail")], plugins={"fails-at": FailsAt})
    run = run_headless(m, record=tmp_path / "crash.mcap", plugins={"fails-at": FailsAt})
    assert run.status == "failed" and run.sim_time == 3.0
    result = replay_into(run, plugins={"fails-at": FailsAt}, record=tmp_path / "again.mcap")
    assert_identical(result)
    assert result.status == "failed" and "eaauvs/rov1/event/agent" in result.comparison.keys
    assert any("agent 'fails-at' crashed: RuntimeError: out of its depth" in r for r in result.reasons)


def test_bad_input_is_a_sentence_and_exit_2(recorded, tmp_path, capsys):
    agents_file = str(MISSIONS / "default.yaml")
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("not a recording\n")
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text((MISSIONS / "default.yaml").read_text().replace("type: heading-hold", "type: heading-hodl"))
    for args, sentences in [
        ((str(not_mcap), "--agents", agents_file), [f"eaauvs: {not_mcap} is not an MCAP file"]),
        ((str(recorded["default"]), "--agents", str(unknown)),
         ["agents[3].type: unknown agent type 'heading-hodl'", "eaauvs: the mission file is invalid (1 problem)"]),
    ]:
        proc = run_cli("replay", *args, "--compare")
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        assert all(s in proc.stderr for s in sentences) and "Traceback" not in proc.stderr, (args, proc.stderr)

    quiet = tmp_path / "events-only.mcap"
    with Recorder(quiet) as rec:
        data = Event(t=0.0, kind="test.note", source="t", text="no samples").model_dump_json().encode()
        rec.write("eaauvs/rov1/event/test", Event, data, 0)
    for args, sentence in [
        ((str(tmp_path / "missing.mcap"), "--agents", agents_file), "missing.mcap does not exist"),
        ((str(quiet), "--agents", agents_file), "holds no sensor samples to replay"),
        ((str(recorded["default"]), "--agents", agents_file, "--record", str(recorded["default"])),
         "would overwrite the recording"),
        ((str(recorded["default"]), "--agents", agents_file, "--record", str(tmp_path)), "is a directory"),
    ]:
        assert main(["replay", *args, "--compare"]) == 2, args
        err = capsys.readouterr().err
        assert err.startswith("eaauvs: ") and sentence in err and err.count("\n") == 1, (args, err)
    with pytest.raises(RecordingReplayError, match="holds no sensor samples"):
        replay(quiet, MISSIONS / "default.yaml", record=tmp_path / "x.mcap")
