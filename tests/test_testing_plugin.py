"""The pytest plug-in ``eaauvs.testing``: found through its ``pytest11`` entry point by a pytest run in a
process of its own, its fixtures running real missions (real Zenoh on loopback, the simulated clock), its
assertions failing with sentences; and its mission builder checking what it builds.
"""

from __future__ import annotations

import importlib.metadata as md
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from eaauvs import MissionError, load_mission
from eaauvs.testing import agent, behaviour, fault, mission, task, to_yaml, with_faults, write_mission

from conftest import REPO

PLUGIN_TESTS = '''
    """Tests a plug-in author writes: they import nothing from the project's own test suite."""

    import pytest
    from pydantic import Field

    from eaauvs import Agent, Params
    from eaauvs.testing import agent, assert_differs, assert_identical, behaviour, fault, mission, task


    class PingParams(Params):
        at: float = Field(1.0, description="s")


    class Pinger(Agent):
        """A plug-in of the test: one 'test.ping' event at its parameter's time."""

        Params = PingParams
        loop = 10.0

        def step(self) -> None:
            if abs(self.ctx.now() - self.params.at) < 1e-9:
                self.ctx.event("test.ping", f"ping at {self.ctx.now():g} s", at=self.params.at)


    def dive(**sections):
        return mission(vehicle="openrov", vehicle_name="rov1", until=8, seed=1, plugins={"pinger": Pinger},
                       agents=["depth-from-pressure", "heading-from-imu", agent("depth-hold", target=3.0),
                               agent("heading-hold", heading_deg=90, thrust=4.0), agent("pinger", at=2.5)],
                       **sections)


    def test_a_mission_runs_headless_and_is_asserted_on(eaauvs_mission):
        run = eaauvs_mission(dive(), plugins={"pinger": Pinger})
        run.assert_succeeded()
        assert run.sim_time == 8.0 and run.vehicle == "rov1"
        assert [(e.t, e.source) for e in run.assert_event("test.ping")] == [(2.5, "pinger")]
        run.assert_no_event("agent.crashed")
        assert [c.value for c in run.actuators("thrust")][:3] == [4.0, 4.0, 4.0]
        assert len(run.reps("depth")) == 81 and all(r.source == "depth-from-pressure" for r in run.reps("depth"))
        run.assert_rep("depth", "depth", 0.0, 3.5)
        run.assert_truth("z", 1.0, 3.5, after=6.0)
        assert len(run.truth()) == 81 and run.truth()[0].eta[2] == 0.0
        assert run.agent("pinger").steps == 81 and run.recording.exists()
        assert "rep/heading/heading-from-imu" in run.keys


    def test_a_plan_gives_decisions_and_setpoints(eaauvs_mission):
        run = eaauvs_mission(dive(plan=[task("dive", behaviour("hold-depth", depth=2.0),
                                             behaviour("hold-heading", heading_deg=45), until=4.0)],
                                  clock={"linger": 1.0}), plugins={"pinger": Pinger})
        run.assert_event("plan.completed", min=1, max=1, after=4.0, before=5.0)
        assert run.sim_time < 8.0  # the mission ended with its plan, 1 s later
        assert run.decisions()[0].task == "dive"
        run.assert_setpoint("depth", 2.0)
        assert run.setpoints("heading")[0].value == pytest.approx(0.7853981633974483)


    def test_a_fault_is_injected(eaauvs_mission):
        clean = eaauvs_mission(dive(), plugins={"pinger": Pinger})
        stuck = eaauvs_mission(dive(faults=[fault("pressure", "stuck", 4.0)]), plugins={"pinger": Pinger})
        late = [r.value["depth"] for r in stuck.reps("depth") if r.stamp > 4.5]
        assert late and max(late) - min(late) < 0.05  # the sensor reads what it read at 4 s
        assert [r.value for r in clean.reps("depth") if r.stamp < 4.0] == \\
               [r.value for r in stuck.reps("depth") if r.stamp < 4.0]


    def test_a_replay_into_the_same_agents_is_identical(eaauvs_mission, eaauvs_replay):
        run = eaauvs_mission(dive(), plugins={"pinger": Pinger})
        assert_identical(eaauvs_replay(run, plugins={"pinger": Pinger}))
        moved = eaauvs_replay(run, dive().model_copy(update={"agents": [
            *dive().agents[:4], dive().agents[4].model_copy(update={"params": {"at": 3.0}})]}),
            plugins={"pinger": Pinger})
        d = assert_differs(moved, "event/test", first_t=2.5)
        assert d.count == 2 and moved.comparison.difference("rep/depth/depth-from-pressure") is None


    def test_a_failure_reads_as_a_sentence(eaauvs_mission):
        run = eaauvs_mission(dive(), plugins={"pinger": Pinger})
        run.assert_event("camera.dark", after=1.0)
'''


def pytest_in_a_process(directory: Path, *args: str, env: dict[str, str] | None = None,
                        timeout: float = 400) -> subprocess.CompletedProcess[str]:
    """``python -m pytest ARGS`` in ``directory``, outside this suite's configuration."""
    full_env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "COV_"))}
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-W", "error", *args],
                          cwd=directory, capture_output=True, text=True, timeout=timeout, env=full_env,
                          stdin=subprocess.DEVNULL)


def test_the_plugin_is_an_entry_point_of_the_distribution():
    points = [ep for ep in md.entry_points(group="pytest11") if ep.name == "eaauvs"]
    assert [ep.value for ep in points] == ["eaauvs.testing"]
    assert points[0].dist is not None and points[0].dist.name == "eaauvs"


@pytest.mark.mission
@pytest.mark.slow
@pytest.mark.timeout(420)
def test_a_plugin_authors_tests_use_the_fixtures_through_the_entry_point(tmp_path):
    """This file's plug-in tests, and the example of docs/testing.md, in a pytest process of their own."""
    (tmp_path / "test_my_plugin.py").write_text(textwrap.dedent(PLUGIN_TESTS).lstrip())
    example = re.search(r"```python\n(.*?)```", (REPO / "docs" / "testing.md").read_text(), re.S)
    assert example is not None
    (tmp_path / "test_dive.py").write_text(example.group(1))
    proc = pytest_in_a_process(tmp_path, "-rA", "test_my_plugin.py", "test_dive.py")
    out = proc.stdout + proc.stderr
    assert "plugins: " in out and "eaauvs-" in out.split("plugins: ", 1)[1].splitlines()[0], out
    assert "1 failed, 7 passed" in out and "PASSED test_dive.py::test_a_replay_reproduces" in out, out
    assert proc.returncode == 1, out
    # the one failing test says what it expected and what happened, and hides the helper's own frames
    failure = out.split(" FAILURES ", 1)[1].split(" PASSES ", 1)[0]
    assert "expected at least 1 'camera.dark' event from t = 1 s, found 0; the events were:" in failure, out
    assert "2.500 s  info     test.ping  (pinger) ping at 2.5 s" in failure, out
    assert "_run.py" not in failure, out


def test_without_the_entry_point_there_are_no_fixtures(tmp_path):
    (tmp_path / "test_uses.py").write_text("def test_uses(eaauvs_mission):\n    pass\n")
    listed = pytest_in_a_process(tmp_path, "--fixtures", "-q", timeout=120)
    assert "eaauvs_mission" in listed.stdout and "eaauvs_replay" in listed.stdout, listed.stdout + listed.stderr
    alone = pytest_in_a_process(tmp_path, "-q", "test_uses.py", env={"PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1"},
                                timeout=120)
    assert alone.returncode == 1 and "fixture 'eaauvs_mission' not found" in alone.stdout, alone.stdout


def test_the_builder_checks_what_it_builds_as_a_file_is_checked(registry):
    m = mission(vehicle="openrov", until=12, agents=["depth-from-pressure", agent("depth-hold", target=4.0)],
                faults=[fault("pressure", "bias", 2.0, 6.0, magnitude=50.0)],
                plan=[task("dive", behaviour("hold-depth", depth=4.0), until=10)], registry=registry)
    assert m.clock.until == 12 and m.agents[1].params == {"target": 4.0}
    assert m.vehicle.faults[0].magnitude == 50.0 and m.plan.tasks[0].until.time == 10
    with pytest.raises(MissionError) as refused:
        mission(agents=[agent("depth-hold", targt=4.0), "no-such-agent"], registry=registry)
    problems = refused.value.problems
    assert any(p.startswith("agents[0].params.targt: ") for p in problems), problems
    assert any(p.startswith("agents[1].type: unknown agent type 'no-such-agent'") for p in problems), problems
    with pytest.raises(ValueError, match=r"^fault\('pressure', 'bias', 1\.0\): .*magnitude 0 does nothing"):
        fault("pressure", "bias", 1.0)


def test_a_built_mission_is_a_mission_file(tmp_path, registry):
    m = with_faults(mission(vehicle="openrov", agents=["depth-from-pressure"], registry=registry),
                    fault("pressure", "dropout", 3.0, 4.0))
    path = write_mission(m, tmp_path / "built.yaml")
    assert load_mission(path, registry) == m
    assert "dropout" in to_yaml(m) and path.read_text() == to_yaml(m)
