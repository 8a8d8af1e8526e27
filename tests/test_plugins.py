"""Plug-ins through real entry points: a distribution on the path, as pip would install it."""

from __future__ import annotations

import json
import os
from pathlib import Path

from conftest import endpoint, run_cli

PLUGIN = '''
from pydantic import Field
from eaauvs import Agent, Counter, Params


class EchoParams(Params):
    gain: float = Field(2.0, description="multiplier")


class Echo(Agent):
    """Publishes n * gain on bench/echo every slow-loop tick."""

    Params = EchoParams
    loop = "slow"

    async def setup(self):
        self.n = 0

    def step(self):
        self.ctx.publish("bench/echo", Counter(t=self.ctx.now(), n=int(self.n * self.params.gain)))
        self.n += 1


class Loose(Agent):
    class Params(Params):
        model_config = {"extra": "allow"}
'''


def make_dist(root: Path, entry_points: str, module: str = PLUGIN) -> dict[str, str]:
    (root / "myplug").mkdir(parents=True)
    (root / "myplug" / "__init__.py").write_text(module)
    info = root / "myplug-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: myplug\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(entry_points)
    return {"PYTHONPATH": os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH", "")]))}


def test_a_third_party_agent_registers_and_runs(tmp_path):
    env = make_dist(tmp_path / "site", "[eaauvs.agents]\necho = myplug:Echo\n")
    proc = run_cli("agents", "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    echo = json.loads(proc.stdout)["agents"]["echo"]
    assert "distribution 'myplug 0.1'" in echo["origin"] and echo["loop"] == "slow"
    assert echo["params"]["properties"]["gain"]["default"] == 2.0
    mission = tmp_path / "m.yaml"
    mission.write_text(f"name: p\nvehicle: {{type: idle}}\nclock: {{until: 5}}\n"
                       f"network: {{listen: ['{endpoint()}']}}\n"
                       "agents:\n  - {type: echo, params: {gain: 3}}\n")
    record = tmp_path / "p.mcap"
    proc = run_cli("run", str(mission), "--record", str(record), "--no-progress", env=env)
    assert proc.returncode == 0, proc.stderr
    from eaauvs.recording import read_json
    assert [d["n"] for _, _, d in read_json(record, ["eaauvs/auv1/bench/echo"])] == [3 * k for k in range(11)]
    bad = tmp_path / "bad.yaml"
    bad.write_text(mission.read_text().replace("gain: 3", "gian: 3"))
    proc = run_cli("validate", str(bad), env=env)
    assert proc.returncode == 2 and "agents[0].params.gian: unknown field 'gian'; expected one of: gain" in proc.stderr


def test_two_plugins_with_one_name_is_an_error_naming_both(tmp_path):
    env = make_dist(tmp_path / "site", "[eaauvs.agents]\ncounter = myplug:Echo\n")
    proc = run_cli("agents", env=env)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "two plug-ins are named 'counter' in agents" in proc.stderr
    assert "agents.counter:CounterAgent" in proc.stderr and "myplug:Echo" in proc.stderr


def test_a_broken_plugin_is_named_with_what_it_lacks(tmp_path):
    env = make_dist(tmp_path / "a", "[eaauvs.agents]\nloose = myplug:Loose\n")
    proc = run_cli("agents", env=env)
    assert proc.returncode == 2 and "plug-in 'loose' in agents" in proc.stderr and "extra='forbid'" in proc.stderr
    env = make_dist(tmp_path / "b", "[eaauvs.agents]\ngone = myplug:Missing\n")
    proc = run_cli("agents", env=env)
    assert proc.returncode == 2 and "cannot load plug-in 'gone'" in proc.stderr and "myplug 0.1" in proc.stderr
    env = make_dist(tmp_path / "c", "[eaauvs.vehicles]\nwrong = myplug:Echo\n")
    proc = run_cli("agents", env=env)
    assert proc.returncode == 2 and "is not a subclass of eaauvs.Vehicle" in proc.stderr


BEHAVIOUR_PLUGIN = '''
from pydantic import Field
from eaauvs import Params
from eaauvs.behaviour import Behaviour


class DriftParams(Params):
    depth: float = Field(2.0, ge=0.0, description="m")


class Drift(Behaviour):
    """Sits at a depth and lets the current carry it."""

    Params = DriftParams
    uses = {"depth": 1.0}
    proposes = ("depth",)

    def propose(self):
        return {"depth": self.params.depth}


class NoLaw(Behaviour):
    Params = DriftParams
    uses = {"depth": 1.0}
    proposes = ("depth",)
'''


def test_a_third_party_behaviour_registers_and_is_checked(tmp_path):
    env = make_dist(tmp_path / "site", "[eaauvs.behaviours]\ndrift = myplug:Drift\n", BEHAVIOUR_PLUGIN)
    proc = run_cli("agents", "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    drift = json.loads(proc.stdout)["behaviours"]["drift"]
    assert drift["uses"] == {"depth": 1.0} and drift["proposes"] == ["depth"] and "myplug 0.1" in drift["origin"]
    mission = tmp_path / "m.yaml"
    mission.write_text(f"name: drift\nvehicle: {{type: openrov, params: {{thruster_inputs: true}}}}\n"
                       f"clock: {{until: 30}}\nnetwork: {{listen: ['{endpoint()}']}}\n"
                       "agents: [{type: depth-from-pressure}, {type: ahrs}, {type: rov-autopilot}]\n"
                       "plan:\n  - name: drift\n    behaviours: [{type: drift, params: {depth: 2.0}}]\n"
                       "success: [{name: at 2 m, truth: z, min: 1.7, max: 2.3, from: 20}]\n")
    proc = run_cli("run", str(mission), "--no-progress", env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text(mission.read_text().replace("depth: 2.0}", "dpeth: 2.0}"))
    proc = run_cli("validate", str(bad), env=env)
    assert proc.returncode == 2 and "plan[0].behaviours[0].params.dpeth: unknown field 'dpeth'" in proc.stderr
    env = make_dist(tmp_path / "b", "[eaauvs.behaviours]\nnolaw = myplug:NoLaw\n", BEHAVIOUR_PLUGIN)
    proc = run_cli("agents", env=env)
    assert proc.returncode == 2 and "plug-in 'nolaw' in behaviours" in proc.stderr and "propose()" in proc.stderr
