"""Preflight: a mission is checked against its own safety envelope, its vehicle and its environment before
anything starts; each problem is a positioned sentence and exit 2, or a warning the mission allows."""

from __future__ import annotations

import math
import random
import re
from pathlib import Path

import pytest
import yaml
from pydantic import Field

from conftest import MISSIONS, run_cli
from eaauvs import MissionError, Params, PluginError, Registry, load_mission
from eaauvs._behaviour import Behaviour
from eaauvs.preflight import CHECKS, Limit, Target

LINE = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+):(?P<col>\d+): (?P<field>\S+): (?P<text>.*)$")

TORPEDO = """\
name: case
vehicle:
  type: torpedo
environment:
  bottom_depth: 60
agents:
  - type: depth-from-pressure
  - type: torpedo-autopilot
"""

# missions that break a preflight check: (text, line, field, what the sentence says)
CASES = {
    "plan task below max_depth": (
        TORPEDO + "plan:\n  - name: dive\n    behaviours:\n      - {type: hold-depth, params: {depth: 45}}\n"
        "safety: {max_depth: 30}\n",
        12, "plan[0].behaviours[0].params.depth",
        ["the depth target, 45 m deep, is at or beyond the safety envelope's max_depth of 30 m (safety.max_depth)",
         "[preflight: max_depth]"]),
    "lawnmower leaving the region": (
        TORPEDO + "plan:\n  tasks:\n    - name: survey\n      behaviours:\n"
        "        - {type: lawnmower, params: {origin: [0, 0], length: 150, width: 40, spacing: 20}}\n"
        "safety:\n  region: {north_m: [-20, 100], east_m: [-20, 60]}\n",
        13, "plan.tasks[0].behaviours[0].params.origin",
        ["the lawnmower's corner 2 of 6 (N 150 m, E 0 m) is 50 m outside the safety envelope's region "
         "(north -20 to 100 m, east -20 to 60 m; safety.region)", "and 2 more from this field", "[preflight: region]"]),
    "depth-hold below max_depth": (
        "name: case\nvehicle: {type: openrov}\nagents:\n  - type: depth-hold\n    params: {target: 40}\n"
        "safety: {max_depth: 30}\n",
        5, "agents[0].params.target",
        ["the depth target, 40 m deep, is at or beyond the safety envelope's max_depth of 30 m", "[preflight: max_depth]"]),
    "rudder in degrees": (
        "name: case\nvehicle: {type: torpedo}\nagents:\n  - type: constant-commands\n"
        "    params:\n      commands: {n_rpm: 1000, rudder_rad: 10}\n",
        6, "agents[0].params.commands.rudder_rad",
        ["10 rad is outside the range of the torpedo's actuator 'rudder_rad', [-0.2618, 0.2618] rad (-15 to 15 deg), "
         "and the plant would clip it", "10 looks like degrees given for radians: 10 deg is 0.1745 rad",
         "[preflight: actuator_range]"]),
    "unknown actuator": (
        "name: case\nvehicle: {type: torpedo}\nagents:\n  - type: constant-commands\n"
        "    params:\n      commands: {n_rpm: 1000, rudder_deg: 10}\n",
        6, "agents[0].params.commands.rudder_deg",
        ["commands the actuator 'rudder_deg', which the torpedo does not have: its commands would go to a key nobody "
         "reads; the torpedo's actuators are: n_rpm (rpm), rudder_rad (rad), stern_plane_rad (rad); did you mean "
         "'rudder_rad'?", "[preflight: actuator_name]"]),
    "initial position above the surface": (
        "name: case\nvehicle:\n  type: openrov\n  params:\n    initial: {position: [0, 0, -5]}\n",
        5, "vehicle.params.initial.position",
        ["the initial position is 5 m above the surface (z = -5 m", "[preflight: surface]"]),
}


def problems_by_file(stderr: str) -> dict[str, list[dict[str, str]]]:
    out: dict[str, list[dict[str, str]]] = {}
    for line in stderr.splitlines():
        m = LINE.match(line)
        if m:
            out.setdefault(m["file"], []).append(m.groupdict())
    return out


def test_every_preflight_case_exits_2_with_a_positioned_sentence(tmp_path):
    paths = {}
    for i, (case, (text, *_)) in enumerate(sorted(CASES.items())):
        paths[case] = tmp_path / f"case{i}.yaml"
        paths[case].write_text(text)
    proc = run_cli("validate", *map(str, paths.values()), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert f"{len(CASES)} of {len(CASES)} mission files are invalid" in proc.stderr
    found = problems_by_file(proc.stderr)
    for case, (_, line, field, parts) in CASES.items():
        lines = found.get(str(paths[case]), [])
        assert len(lines) == 1, (case, lines)
        assert int(lines[0]["line"]) == line and lines[0]["field"] == field, (case, lines[0])
        for part in parts:
            assert part in lines[0]["text"], (case, part, lines[0]["text"])


def test_run_refuses_before_anything_starts(tmp_path):
    path = tmp_path / "deep.yaml"
    path.write_text(CASES["depth-hold below max_depth"][0])
    proc = run_cli("run", str(path), "--no-progress", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines()[0].startswith(f"{path}:5:")
    assert "nothing was started" in proc.stderr and "started (" not in proc.stderr and proc.stdout == ""


def test_an_allowed_finding_is_a_warning_with_its_reason(tmp_path):
    path = tmp_path / "allowed.yaml"
    path.write_text(CASES["depth-hold below max_depth"][0] + "preflight:\n  allow:\n"
                    "    - {check: max_depth, at: 'agents[0]', reason: the envelope's hold is what this run tests}\n"
                    "    - {check: region, reason: none}\n    - {check: max_dept, reason: a typo}\n")
    proc = run_cli("validate", str(path), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "valid mission 'case'" in proc.stdout
    lines = proc.stderr.splitlines()
    assert lines[0].startswith(f"{path}:5:14: agents[0].params.target: warning: the depth target, 40 m deep")
    assert lines[0].endswith("[preflight: max_depth; allowed by preflight.allow[0]: the envelope's hold is what "
                             "this run tests]")
    assert lines[1] == f"{path}:10:7: preflight.allow[1]: warning: this allowance matches no finding: nothing " \
                       f"fails the 'region' check"
    assert lines[2].startswith(f"{path}:11:7: preflight.allow[2]: warning: this allowance matches no finding")
    assert "the preflight checks are: max_depth, min_altitude" in lines[2]
    assert len(lines) == 3


def check(tmp_path: Path, registry: Registry, text: str) -> tuple[list[tuple[str, str, str]], list[str]]:
    """Load a mission: its problems as (field, check, sentence), and its warnings."""
    path = tmp_path / "m.yaml"
    path.write_text(text)
    warnings: list[str] = []
    try:
        load_mission(path, registry, warnings)
    except MissionError as exc:
        out = []
        for line in exc.problems:
            m = LINE.match(line)
            assert m, line
            kind = re.search(r"\[preflight: (\w+)\]$", m["text"])
            out.append((m["field"], kind[1] if kind else "", m["text"]))
        return out, warnings
    return [], warnings


def test_an_allowance_is_for_the_field_it_names(tmp_path, registry):
    text = CASES["plan task below max_depth"][0]
    allow = "preflight: {allow: [{check: max_depth, at: 'plan[1]', reason: another task}]}\n"
    problems, warnings = check(tmp_path, registry, text + allow)
    assert [p[:2] for p in problems] == [("plan[0].behaviours[0].params.depth", "max_depth")]
    assert len(warnings) == 1 and "matches no finding" in warnings[0]
    problems, warnings = check(tmp_path, registry, text + allow.replace("plan[1]", "plan[0].behaviours"))
    assert problems == [] and "allowed by preflight.allow[0]: another task" in warnings[0]


def test_the_sea_floor_and_the_minimum_altitude(tmp_path, registry):
    base = TORPEDO + "plan:\n  - name: dive\n    behaviours:\n      - {type: hold-depth, params: {depth: DEPTH}}\n"
    problems, _ = check(tmp_path, registry, base.replace("DEPTH", "61"))
    assert [p[1] for p in problems] == ["seabed"]
    assert "the depth target, 61 m deep, is at or below the sea floor at 60 m (environment.bottom_depth)" in problems[0][2]
    limited = base + "safety: {min_altitude: 5}\n"
    problems, _ = check(tmp_path, registry, limited.replace("DEPTH", "56"))
    assert [p[1] for p in problems] == ["min_altitude"]
    assert ("is 4 m above the sea floor at 60 m, within the safety envelope's min_altitude of 5 m "
            "(safety.min_altitude); keep it shallower than 55 m") in problems[0][2]
    assert check(tmp_path, registry, limited.replace("DEPTH", "54.9"))[0] == []
    assert check(tmp_path, registry, base.replace("bottom_depth: 60", "bottom_depth: null")
                 .replace("DEPTH", "95"))[0] == []  # deep water, no limit


def test_the_initial_state_against_the_environment(tmp_path, registry):
    base = ("name: c\nvehicle:\n  type: torpedo\n  params: {initial: {position: [N, E, Z]}}\n"
            "environment:\n  bottom_depth: 40\n  obstacles:\n    - {type: sphere, center: [50, 0, 10], radius: 3}\n"
            "    - {type: cylinder, center: [0, 30], radius: 2, top: 5}\n"
            "safety: {max_depth: 30, region: {centre_m: [0, 0], radius_m: 100}}\n")

    def at(n, e, z):
        return [p[1] for p in check(tmp_path, registry, base.replace("N", str(n)).replace("E", str(e))
                                    .replace("Z", str(z)))[0]]

    assert at(0, 0, 0) == [] and at(0, 0, 29.9) == [] and at(0, 30, 4) == []
    assert at(0, 0, -0.1) == ["surface"]
    assert at(0, 0, 35) == ["max_depth"]
    assert at(0, 0, 45) == ["max_depth", "seabed"]
    assert at(80, 80, 1) == ["region"]
    assert at(51, 1, 9) == ["obstacle"]
    assert at(0, 31, 6) == ["obstacle"]


def test_a_searazor_starts_where_it_lands_on_the_hull(tmp_path, registry):
    base = ("name: c\nvehicle:\n  type: searazor\n  params: {initial: {position: [2, 0, 6]}}\n"
            "environment: {hull: {inclination_deg: INC, origin: [0, 0, 10]}}\n")
    assert check(tmp_path, registry, base.replace("INC", "90"))[0] == []
    # on a floor 10 m deep, the start (2, 0, 6) is projected down onto it: below a 9 m limit
    problems, _ = check(tmp_path, registry, base.replace("INC", "0") + "safety: {max_depth: 9}\n")
    assert [p[:2] for p in problems] == [("vehicle.params.initial.position", "max_depth")]
    assert "the initial position, 9.9" in problems[0][2]


def test_waypoints_stations_and_circles(tmp_path, registry):
    text = ("name: c\nvehicle: {type: openrov}\nagents:\n  - {type: rov-autopilot, params: {outputs: wrench}}\nplan:\n  - name: go\n"
            "    behaviours:\n      - {type: waypoints, params: {points: [[0, 0], [30, 40], [0, 10]]}}\n"
            "  - name: stay\n    behaviours:\n      - {type: station-keep, params: {position: [-60, 0], depth: 12}}\n"
            "  - name: there\n    behaviours:\n      - {type: go-to-waypoint, params: {point: [10, 10]}}\n"
            "safety: {max_depth: 10, region: {centre_m: [0, 0], radius_m: 45}}\n")
    problems, _ = check(tmp_path, registry, text)
    assert [p[:2] for p in problems] == [
        ("plan[0].behaviours[0].params.points[1]", "region"),
        ("plan[1].behaviours[0].params.position", "region"),
        ("plan[1].behaviours[0].params.depth", "max_depth")]
    assert "waypoint 2 of 3 (N 30 m, E 40 m) is 5 m outside the safety envelope's region (within 45 m of N 0 m, " \
           "E 0 m; safety.region)" in problems[0][2]
    assert "the station (N -60 m, E 0 m) is 15 m outside" in problems[1][2]
    assert "the station's depth, 12 m deep," in problems[2][2]


def test_scripted_setpoints_against_the_action_agents(tmp_path, registry):
    text = ("name: c\nvehicle: {type: openrov}\nagents:\n  - {type: depth-hold, params: {max_depth: 50}}\n"
            "  - type: setpoint-profile\n    params:\n      profile:\n        depht: 3\n"
            "        depth: {points: [[0, 2], [10, 60]]}\n        heading: 7\n")
    problems, _ = check(tmp_path, registry, text)
    assert [p[:2] for p in problems] == [("agents[1].params.profile.depht", "setpoint_name"),
                                         ("agents[1].params.profile.depth.points[1][1]", "setpoint_range"),
                                         ("agents[1].params.profile.heading", "setpoint_name")]
    assert "no action agent of this mission tracks the setpoint 'depht', so it would go to a key nobody reads; " \
           "they track: depth" in problems[0][2]
    assert "the depth setpoint 60 m is outside [0, 50] m, the range agents[0] (depth-hold) accepts" in problems[1][2]


def test_a_behaviour_whose_setpoints_nobody_tracks_or_refuses(tmp_path, registry):
    base = ("name: c\nvehicle: {type: openrov}\nagents:\n  - AGENT\nplan:\n  - name: dive\n    behaviours:\n"
            "      - {type: hold-depth, params: {depth: 80}}\n")

    def found(agent):
        return check(tmp_path, registry, base.replace("AGENT", agent))[0]

    assert found("{type: depth-hold, params: {max_depth: 100}}") == []
    (problem,) = found("{type: depth-hold, params: {max_depth: 50}}")
    assert problem[:2] == ("plan[0].behaviours[0].params.depth", "setpoint_range")
    assert "the depth setpoint 80 m is outside [0, 50] m, the range agents[0] (depth-hold) accepts" in problem[2]
    (problem,) = found("{type: heading-hold}")
    assert problem[:2] == ("plan[0].behaviours[0].type", "setpoint_name")
    assert "the behaviour 'hold-depth' proposes depth, which no action agent of this mission tracks, so it would " \
           "steer nothing; they track: heading, speed" in problem[2]


def test_an_action_agent_driving_an_actuator_the_vehicle_lacks(tmp_path, registry):
    base = "name: c\nvehicle:\n  type: openrov\n  params: {thruster_inputs: INPUTS}\nagents:\n  - AGENT\n"

    def fields(inputs, agent):
        return [p[:2] for p in check(tmp_path, registry, base.replace("INPUTS", inputs).replace("AGENT", agent))[0]]

    assert fields("false", "{type: depth-hold}") == []
    assert fields("true", "{type: depth-hold}") == [("agents[0].params", "actuator_name")]
    assert fields("true", "{type: rov-autopilot}") == []
    assert fields("false", "{type: rov-autopilot}") == [("agents[0].params.outputs", "actuator_name")]
    assert fields("false", "{type: rov-autopilot, params: {outputs: wrench}}") == []
    assert fields("false", "{type: torpedo-autopilot}") == [("agents[0].params", "actuator_name")]


def test_commands_at_the_limits_pass_and_just_beyond_fail(tmp_path, registry):
    base = "name: c\nvehicle: {type: torpedo}\nagents:\n  - {type: constant-commands, params: {commands: {CMD}}}\n"
    edge = math.radians(15)
    assert check(tmp_path, registry, base.replace("CMD", f"rudder_rad: {-edge!r}, n_rpm: 1525"))[0] == []
    problems, _ = check(tmp_path, registry, base.replace("CMD", "stern_plane_rad: 0.3"))
    assert [p[1] for p in problems] == ["actuator_range"] and "degrees" not in problems[0][2]
    problems, _ = check(tmp_path, registry, base.replace("CMD", "n_rpm: 5000"))
    assert "5000 rpm is outside the range of the torpedo's actuator 'n_rpm'" in problems[0][2]


class _SonarParams(Params):
    track: list[tuple[float, float, float]] = Field(description="[north, east, depth] m")
    max_range_m: float = Field(10.0, description="m")


class ThirdPartySurvey(Behaviour):
    """A plug-in's own declarations: its track's points and depths, and a check of its own."""

    Params = _SonarParams
    uses = {"navigation": 1.0}
    proposes = ("heading",)

    def propose(self) -> dict[str, float]:
        return {}

    @classmethod
    def preflight_targets(cls, params):
        return [Target(("track", k), depth=d, position=(n, e), what=f"track point {k + 1}")
                for k, (n, e, d) in enumerate(params.track)]

    @classmethod
    def preflight_check(cls, params, world):
        bottom = world.environment.bottom_depth
        if bottom is not None and params.max_range_m < bottom:
            yield "sonar_range", ("max_range_m",), f"{params.max_range_m:g} m does not reach the floor at {bottom:g} m"


class ChartOnly(Behaviour):
    """A behaviour that only draws its points (chart): they are checked against the region."""

    Params = _SonarParams
    uses = {"navigation": 1.0}
    proposes = ("heading",)

    def propose(self) -> dict[str, float]:
        return {}

    @classmethod
    def chart(cls, params):
        return [(n, e) for n, e, _ in params.track]


def test_a_plug_in_declares_its_targets_and_adds_its_own_checks(tmp_path):
    registry = Registry.from_entry_points()
    registry.register("behaviours", "third-party-survey", ThirdPartySurvey)
    registry.register("behaviours", "chart-only", ChartOnly)
    text = (TORPEDO + "plan:\n  - name: s\n    behaviours:\n"
            "      - {type: third-party-survey, params: {track: [[0, 0, 5], [0, 500, 35]]}}\n"
            "      - {type: chart-only, params: {track: [[0, 0, 5], [0, 500, 35]], max_range_m: 100}}\n"
            "safety: {max_depth: 30, region: {east_m: [-100, 100]}}\n")
    problems, _ = check(tmp_path, registry, text)
    assert [p[:2] for p in problems] == [
        ("plan[0].behaviours[0].params.max_range_m", "sonar_range"),
        ("plan[0].behaviours[0].params.track[1]", "max_depth"),
        ("plan[0].behaviours[0].params.track[1]", "region"),
        ("plan[0].behaviours[1].params", "region")]
    assert problems[0][2].endswith("10 m does not reach the floor at 60 m [preflight: sonar_range]")
    allowed = text + "preflight: {allow: [{check: sonar_range, reason: the floor is not surveyed}]}\n"
    assert len(check(tmp_path, registry, allowed)[0]) == 3


def test_a_plug_in_whose_hook_fails_is_named_in_a_sentence(tmp_path):
    class Broken(ChartOnly):
        @classmethod
        def preflight_targets(cls, params):
            raise KeyError("depth")

    registry = Registry.from_entry_points()
    registry.register("behaviours", "broken", Broken)
    path = tmp_path / "m.yaml"
    path.write_text(TORPEDO + "plan:\n  - name: s\n    behaviours:\n      - {type: broken, params: {track: []}}\n")
    with pytest.raises(PluginError, match=r"^the plug-in test_preflight\..*Broken failed in preflight_targets: "
                                          r"KeyError: 'depth'$"):
        load_mission(path, registry)


def test_an_agent_contributes_limits(tmp_path):
    from eaauvs import Agent

    class _Fence(Params):
        east_max_m: float

    class Geofence(Agent):
        Params = _Fence
        loop = "slow"

        @classmethod
        def preflight_limits(cls, params):
            return [Limit("region", ("east_max_m",), distance=lambda n, e: e - params.east_max_m,
                          text=f"east of {params.east_max_m:g} m"), Limit("max_depth", (), value=10.0)]

    registry = Registry.from_entry_points()
    registry.register("agents", "geofence", Geofence)
    text = ("name: c\nvehicle:\n  type: torpedo\n  params: {initial: {position: [0, 50, 12]}}\n"
            "agents:\n  - {type: geofence, params: {east_max_m: 20}}\n"
            "safety: {max_depth: 30, region: {east_m: [-100, 40]}}\n")
    problems, _ = check(tmp_path, registry, text)
    assert [p[:2] for p in problems] == [("vehicle.params.initial.position", "max_depth"),
                                         ("vehicle.params.initial.position", "region")]
    # the stricter of the two depth limits; each region that is left
    assert "is at or beyond the geofence agent's max_depth of 10 m (agents[0].params)" in problems[0][2]
    assert "30 m outside the geofence agent's region (east of 20 m; agents[0].params.east_max_m)" in problems[1][2]
    assert "and 1 more from this field" in problems[1][2]


# -- random missions ------------------------------------------------------------------------------------------


def _random_mission(rng: random.Random) -> tuple[dict, set[tuple[str, str]]]:
    """A torpedo mission with random limits, targets and start, and the findings it must give (worked out
    here on its own, from the definitions: at or beyond a depth limit; strictly outside a region)."""
    expected: set[tuple[str, str]] = set()
    max_depth = rng.uniform(5.0, 100.0)
    autopilot_max = rng.uniform(20.0, 200.0)  # the deepest depth setpoint the autopilot accepts
    bottom = rng.choice([None, max_depth * rng.uniform(0.7, 1.6)])
    min_alt = rng.choice([None, rng.uniform(0.5, 0.3 * max_depth)])
    # half the missions stay well inside (though what they must give is still worked out below), half stray
    spread = rng.choice([0.95, 1.5])
    deepest = min(max_depth, bottom - (min_alt or 0.0) if bottom is not None else math.inf)
    deepest = 1.3 * max_depth if spread > 1 else 0.95 * max(deepest, 0.0)
    if rng.random() < 0.5:
        n0, e0 = rng.uniform(-500, 500), rng.uniform(-500, 500)
        half_n, half_e = rng.uniform(10, 400), rng.uniform(10, 400)
        region = {"north_m": [n0 - half_n, n0 + half_n], "east_m": [e0 - half_e, e0 + half_e]}

        def outside(n, e):
            return not (n0 - half_n <= n <= n0 + half_n and e0 - half_e <= e <= e0 + half_e)

        def sample():
            return n0 + rng.uniform(-spread, spread) * half_n, e0 + rng.uniform(-spread, spread) * half_e
    else:
        c, r = (rng.uniform(-500, 500), rng.uniform(-500, 500)), rng.uniform(10, 400)
        region = {"centre_m": list(c), "radius_m": r}

        def outside(n, e):
            return math.hypot(n - c[0], e - c[1]) > r

        def sample():
            a, d = rng.uniform(0, math.tau), r * math.sqrt(rng.uniform(0, spread ** 2))
            return c[0] + d * math.cos(a), c[1] + d * math.sin(a)

    def depth_problems(field, z):
        if z >= max_depth:
            expected.add((field, "max_depth"))
        if bottom is not None and z >= bottom:
            expected.add((field, "seabed"))
        elif bottom is not None and min_alt is not None and bottom - z <= min_alt:
            expected.add((field, "min_altitude"))

    tasks = []
    for i in range(rng.randint(1, 4)):
        field = f"plan[{i}].behaviours[0].params"
        if rng.random() < 0.5:
            d = rng.uniform(0.0, deepest)
            depth_problems(field + ".depth", d)
            if d > autopilot_max:
                expected.add((field + ".depth", "setpoint_range"))
            tasks.append({"name": f"t{i}", "behaviours": [{"type": "hold-depth", "params": {"depth": d}}]})
        else:
            points = [sample() for _ in range(rng.randint(1, 5))]
            for k, (n, e) in enumerate(points):
                if outside(n, e):
                    expected.add((f"{field}.points[{k}]", "region"))
            tasks.append({"name": f"t{i}", "behaviours": [{"type": "waypoints",
                                                           "params": {"points": [list(p) for p in points]}}]})
    n, e = sample()
    z = rng.uniform(-0.2 * max_depth if spread > 1 else 0.0, deepest)
    start = "vehicle.params.initial.position"
    if outside(n, e):
        expected.add((start, "region"))
    if z < 0:
        expected.add((start, "surface"))
    else:
        depth_problems(start, z)
    safety: dict = {"max_depth": max_depth, "region": region}
    if min_alt is not None:
        safety["min_altitude"] = min_alt
    mission = {"name": "random", "vehicle": {"type": "torpedo", "params": {"initial": {"position": [n, e, z]}}},
               "environment": {"bottom_depth": bottom}, "agents": [{"type": "torpedo-autopilot", "params": {"max_depth": autopilot_max}}],
               "plan": tasks, "safety": safety}
    return mission, expected


def test_random_missions_bad_ones_are_all_caught_and_good_ones_pass(tmp_path, registry):
    rng = random.Random(18)
    good = bad = 0
    kinds: set[str] = set()
    for i in range(300):
        mission, expected = _random_mission(rng)
        problems, _ = check(tmp_path, registry, yaml.safe_dump(mission))
        got = {(field, kind) for field, kind, _ in problems}
        assert got == expected, (i, yaml.safe_dump(mission), problems)
        good, bad = good + (not expected), bad + bool(expected)
        kinds |= {kind for _, kind in expected}
    assert good > 100 and bad > 100  # both kinds are exercised, and every check these missions can fail
    assert kinds == {"region", "max_depth", "seabed", "min_altitude", "surface", "setpoint_range"}


def test_every_check_is_documented_in_the_readme():
    readme = (MISSIONS.parent / "README.md").read_text()
    section = readme[readme.index("### Preflight"):]
    for name in CHECKS:
        assert f"`{name}`" in section, name


# -- validate's summary line ----------------------------------------------------------------------------------


def test_validate_counts_the_agents_the_mission_adds(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(CASES["initial position above the surface"][0])
    proc = run_cli("validate", str(MISSIONS / "torpedo-survey.yaml"), str(MISSIONS / "torpedo-turn.yaml"),
                   str(MISSIONS / "default.yaml"), str(bad))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].endswith("valid mission 'torpedo-survey' (torpedo, 9 agents, with decision, interface, "
                             "safety-envelope)")
    assert lines[1].endswith("valid mission 'torpedo-turn' (torpedo, 1 agent)")
    assert lines[2].endswith("valid mission 'default' (openrov, 4 agents)")
    assert proc.stderr.splitlines()[-1] == "eaauvs: 1 of 4 mission files is invalid"
