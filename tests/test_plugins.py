"""Plug-ins through real entry points: a distribution on the path, as pip would install it."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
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


@pytest.mark.mission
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
    from eaauvs._recording import read_json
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
from eaauvs._behaviour import Behaviour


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


@pytest.mark.mission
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


BROKEN = '''
from typing import Any

from pydantic import BaseModel, Field

from eaauvs import ActionAgent, Agent, Behaviour, Params, PerceptionAgent, PressureSample, Vehicle


class NoControl(ActionAgent):
    """Declares its actuators but no control law."""

    actuators = {"heave": 0.0}

    def setpoint_ranges(self):
        return {}


class NoOnSample(PerceptionAgent):
    kinds = ("depth",)
    sensor = "pressure"
    sample_model = PressureSample


class SpeedParams(Params):
    speed: float = Field(5.0, le=2.0, description="m/s")


class BadDefault(Agent):
    Params = SpeedParams

    def step(self):
        pass


class Plain:
    speed = 1.0


class NotPydantic(Agent):
    Params = Plain


class OpaqueParams(Params):
    model_config = {"extra": "forbid", "arbitrary_types_allowed": True}
    thing: Plain = Field(default_factory=Plain)


class Opaque(Agent):
    Params = OpaqueParams


class Mistuned(Agent):
    tunable = {"gian": (0.0, 1.0)}


class FastFloat(Vehicle):
    loop = "fast"


class Float(Vehicle):
    loop = 10.0


class Hover(Behaviour):
    uses = {"depth": 1.0}
    proposes = ("depth",)

    def propose(self):
        return {"depth": 1.0}
'''

BROKEN_IMPORT = '''
import a_dependency_that_is_not_installed  # noqa: F401
'''

ORIGIN = "(entry point '{ep}' of distribution 'myplug 0.1')"


@pytest.mark.parametrize(("entry_points", "module", "sentence"), [
    ("[eaauvs.agents]\nnoctl = myplug:NoControl\n", BROKEN,
     "plug-in 'noctl' in agents {origin} does not implement control(), its control law"),
    ("[eaauvs.agents]\nmute = myplug:NoOnSample\n", BROKEN,
     "plug-in 'mute' in agents {origin} does not implement on_sample(sample), what it does with each sample "
     "(or override run())"),
    ("[eaauvs.agents]\nfast = myplug:BadDefault\n", BROKEN,
     "plug-in 'fast' in agents {origin} has an invalid default for its parameter 'speed': Input should be less "
     "than or equal to 2 (got 5.0)"),
    ("[eaauvs.agents]\nplain = myplug:NotPydantic\n", BROKEN,
     "plug-in 'plain' in agents {origin} lacks a Params class derived from pydantic.BaseModel (derive it from "
     "eaauvs.Params)"),
    ("[eaauvs.agents]\nopaque = myplug:Opaque\n", BROKEN,
     "plug-in 'opaque' in agents {origin} has a Params model with no JSON Schema, so missions cannot be checked "
     "against it (PydanticInvalidForJsonSchema: "),
    ("[eaauvs.agents]\nmistuned = myplug:Mistuned\n", BROKEN,
     "plug-in 'mistuned' in agents {origin} declares the tunable parameter 'gian', which its Params model lacks "
     "(it has: none)"),
    ("[eaauvs.vehicles]\nfloat = myplug:FastFloat\n", BROKEN,
     "plug-in 'float' in vehicles {origin} declares loop='fast'; a vehicle runs periodically: give its rate in Hz"),
    ("[eaauvs.vehicles]\nhover = myplug:Hover\n", BROKEN,
     "plug-in 'hover' in vehicles {origin} is not a subclass of eaauvs.Vehicle"),
    ("[eaauvs.behaviours]\nhover = myplug:Plain\n", BROKEN,
     "plug-in 'hover' in behaviours {origin} is not a subclass of eaauvs.Behaviour"),
    ("[eaauvs.behaviours]\nhover = myplug:SPEED\n", BROKEN,
     "cannot load plug-in 'hover' in behaviours {origin}: AttributeError: module 'myplug' has no attribute "
     "'SPEED'"),
    ("[eaauvs.vehicles]\nsub = myplug:Sub\n", BROKEN_IMPORT,
     "cannot load plug-in 'sub' in vehicles {origin}: ModuleNotFoundError: No module named "
     "'a_dependency_that_is_not_installed'"),
    ("[eaauvs.behaviours]\nwaypoints = myplug:Hover\n", BROKEN,
     "two plug-ins are named 'waypoints' in behaviours: entry point 'waypoints = agents.behaviours.marine:Waypoints'"
     " of distribution 'eaauvs 0.1.0', and entry point 'waypoints = myplug:Hover' of distribution 'myplug 0.1'; "
     "rename one of them"),
    ("[eaauvs.vehicles]\nidle = myplug:Float\n", BROKEN,
     "two plug-ins are named 'idle' in vehicles: entry point 'idle = myplug:Float' of distribution 'myplug "
     "0.1', and entry point 'idle = vehicles.idle:IdleVehicle' of distribution 'eaauvs 0.1.0'; rename one of them"),
])
def test_a_broken_plugin_is_refused_with_one_sentence_naming_its_entry_point(tmp_path, entry_points, module, sentence):
    env = make_dist(tmp_path / "site", entry_points, module)
    ep = entry_points.splitlines()[1]
    proc = run_cli("agents", env=env)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert proc.stderr.startswith("eaauvs: " + sentence.format(origin=ORIGIN.format(ep=ep))), proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and proc.stdout == "", proc.stderr


@pytest.mark.parametrize(("entry_points", "module", "sentence"), [
    ("[eaauvs.vehicles]\nsub = myplug:Sub\n", BROKEN_IMPORT, "eaauvs: cannot load plug-in 'sub' in vehicles "
     "(entry point 'sub = myplug:Sub' of distribution 'myplug 0.1'): ModuleNotFoundError: No module named "
     "'a_dependency_that_is_not_installed'\n"),
    ("[eaauvs.agents]\nnoctl = myplug:NoControl\n", BROKEN, "eaauvs: plug-in 'noctl' in agents (entry point "
     "'noctl = myplug:NoControl' of distribution 'myplug 0.1') does not implement control(), its control law\n"),
])
def test_run_and_validate_refuse_a_broken_plugin_before_anything_starts(tmp_path, entry_points, module, sentence):
    """Even a mission that does not use the broken plug-in: an installed plug-in that cannot register is an error."""
    env = make_dist(tmp_path / "site", entry_points, module)
    mission = tmp_path / "m.yaml"
    mission.write_text("name: p\nvehicle: {type: idle}\nclock: {until: 1}\nagents: [{type: counter}]\n")
    for args in (("run", str(mission), "--no-progress"), ("validate", str(mission))):
        proc = run_cli(*args, env=env)
        assert (proc.returncode, proc.stdout, proc.stderr) == (2, "", sentence), args


def test_registration_in_code_is_checked_as_through_an_entry_point():
    import types

    from eaauvs import PluginError, Registry

    mod = types.ModuleType("broken_plugins")
    exec(compile(BROKEN, __file__, "exec", dont_inherit=True), mod.__dict__)  # noqa: S102 - the test's own source
    r = Registry()
    with pytest.raises(PluginError, match=r"^plug-in 'noctl' in agents \(registered by code\) does not implement "
                                          r"control\(\), its control law$"):
        r.register("agents", "noctl", mod.NoControl)
    with pytest.raises(PluginError, match=r"^plug-in 'bad name' in behaviours \(registered by code\) has a name "
                                          "missions cannot use"):
        r.register("behaviours", "bad name", mod.Hover)
    with pytest.raises(PluginError, match="is not a class but function"):
        r.register("agents", "fn", lambda: None)
    assert r.register("behaviours", "hover", mod.Hover).origin == "registered by code"


PLUGINS_MD = Path(__file__).resolve().parent.parent / "docs" / "plugins.md"


def test_the_public_api_is_what_docs_plugins_md_lists():
    import re

    import eaauvs

    text = PLUGINS_MD.read_text()
    section = text.split("## The public API", 1)[1].split("\n## ", 1)[0]
    listed = {name for name in re.findall(r"`([A-Za-z_][A-Za-z0-9_]*)`", section)
              if name[0].isupper() or name in eaauvs.__all__}  # the classes and constants, and the functions
    assert listed == set(eaauvs.__all__), (sorted(listed - set(eaauvs.__all__)),
                                           sorted(set(eaauvs.__all__) - listed))
    assert "Counter" not in eaauvs.__all__  # a benchmark message, not for plug-ins
    assert all(hasattr(eaauvs, name) for name in eaauvs.__all__)


def test_importing_eaauvs_loads_neither_opencv_nor_numba_nor_the_plants():
    import subprocess
    import sys

    code = ("import sys, eaauvs; from eaauvs import *; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'cv2', 'numba', 'vehicles', 'agents', "
            "'matplotlib', 'scipy'}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "[]", proc.stdout + proc.stderr


@pytest.mark.mission
def test_the_examples_of_docs_plugins_md_make_their_mission_together():
    import asyncio
    import re
    import types

    import yaml

    from eaauvs import Mission, Registry, Runtime

    text = PLUGINS_MD.read_text()
    mod = types.ModuleType("plugins_md_examples")
    for block in re.findall(r"```python\n(.*?)```", text, flags=re.S):
        exec(compile(block, str(PLUGINS_MD), "exec", dont_inherit=True), mod.__dict__)  # noqa: S102 - as written
    mission = yaml.safe_load(next(b for b in re.findall(r"```yaml\n(.*?)```", text, flags=re.S)
                                  if b.startswith("name: plugins-example")))
    registry = Registry.from_entry_points()
    registry.register("agents", "gauge-depth", mod.GaugeDepth)
    registry.register("behaviours", "dive", mod.Dive)
    registry.register("vehicles", "bob", mod.Bob)
    result = asyncio.run(Runtime(Mission.model_validate(mission), registry).run())
    assert result.status == "succeeded", (result.reasons, result.criteria)
    assert result.sim_time < 60 and all(c.passed for c in result.criteria)
