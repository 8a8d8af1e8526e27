"""Perception agents on the real bus: accuracy against the plant's truth, and earned confidence.

Every mission runs the real runtime (or the CLI as a real process) with a
real Zenoh peer on loopback, on the simulated clock; the assertions read the
MCAP recording and compare representations with ``truth`` at the same
sample times. Runs are shared per module: each one is a scenario, and
several tests read it.
"""

from __future__ import annotations

import asyncio
import math
import subprocess
import sys
import textwrap
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pydantic import Field

from eaauvs import Agent, Control, Mission, Params, Registry, Runtime
from eaauvs._recording import read_json

from eaauvs import rotation_zyx
from eaauvs import seawater_density

REPO = Path(__file__).resolve().parent.parent
LISTEN = ["tcp/127.0.0.1:0"]
RHO_G = seawater_density(35.0, 10.0, 0.0) * 9.81  # Pa per m near the surface
SPIKE_PA = 20.0 * RHO_G  # a +20 m spike


@dataclass
class Run:
    """A recorded mission, indexed: messages by key suffix, truth by sample time."""

    status: str
    messages: dict[str, list[dict[str, Any]]] = field(default_factory=lambda: defaultdict(list))
    truth: dict[float, dict[str, Any]] = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path, vehicle: str, status: str) -> "Run":
        run = cls(status)
        prefix = f"eaauvs/{vehicle}/"
        for topic, _, msg in read_json(path):
            run.messages[topic.removeprefix(prefix)].append(msg)
        run.truth = {round(m["t"], 6): m for m in run.messages["truth"]}
        return run

    def reps(self, kind: str, source: str) -> list[dict[str, Any]]:
        return self.messages[f"rep/{kind}/{source}"]

    def at_truth(self, reps: list[dict[str, Any]]) -> list[tuple[dict[str, Any], dict[str, Any]]]:
        """(representation, truth) pairs where a truth sample has the representation's sample time."""
        out = []
        for rep in reps:
            truth = self.truth.get(round(rep["context"]["stamp"], 6))
            if truth is not None:
                out.append((rep, truth))
        return out

    def events(self, kind: str) -> list[dict[str, Any]]:
        return [e for key, msgs in self.messages.items() if key.startswith("event/") for e in msgs
                if e["kind"] == kind]


def run_in_code(spec: dict[str, Any], path: Path, registry: Registry | None = None) -> Run:
    mission = Mission.model_validate({"network": {"listen": LISTEN}, **spec})
    runtime = Runtime(mission, registry or Registry.from_entry_points(), listen=LISTEN, record=path)
    result = asyncio.run(runtime.run())
    return Run.load(path, mission.vehicle.name, result.status)


def rms(values: list[float] | np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def wrap(a: float) -> float:
    return math.remainder(a, math.tau)


def stamps(reps: list[dict[str, Any]]) -> np.ndarray:
    return np.array([r["context"]["stamp"] for r in reps])


def confidences(reps: list[dict[str, Any]], t0: float, t1: float) -> np.ndarray:
    return np.array([r["confidence"] for r in reps if t0 <= r["context"]["stamp"] < t1])


# -- scenarios ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def openrov(tmp_path_factory) -> Run:
    """The OpenROV dives to 5 m and turns east; its pressure sensor and IMU misbehave on a schedule."""
    path = tmp_path_factory.mktemp("openrov") / "run.mcap"
    return run_in_code({
        "name": "perception-openrov",
        "vehicle": {"type": "openrov", "faults": [
            {"sensor": "pressure", "type": "bias", "start": 6, "end": 7, "magnitude": 1e8},  # 10 km: impossible
            {"sensor": "pressure", "type": "spike", "start": 20, "magnitude": SPIKE_PA},
            {"sensor": "pressure", "type": "delay", "start": 30, "end": 35, "magnitude": 1.0},
            {"sensor": "imu", "type": "noise_burst", "start": 38, "end": 40, "magnitude": 0.02},
        ]},
        "environment": {"seed": 1, "current": {"speed": 0.05, "direction_deg": 30}},
        "clock": {"until": 50},
        "agents": [{"type": "depth-from-pressure"}, {"type": "ahrs"},
                   {"type": "depth-hold", "params": {"target": 5.0}},
                   {"type": "heading-hold", "params": {"heading_deg": 90, "thrust": 4.0, "kp": 0.6, "kd": 0.5,
                                                       "limit": 1.2}}],
    }, path)


TORPEDO_AGENTS = [
    {"type": "depth-from-pressure"}, {"type": "ahrs"}, {"type": "altitude-from-sonar"},
    {"type": "velocity-from-dvl"},
    {"type": "navigation", "params": {"initial_position": [0, 0, 10], "initial_sigma_m": 0.1}},
]


def torpedo(path: Path, *, until: float, bottom: float | None, rudder_at: float | None = None,
            stern_at: float | None = None, stern_rad: float = 0.03, faults: list[dict[str, Any]] | None = None,
            sensors: dict[str, Any] | None = None, agents: list[dict[str, Any]] = TORPEDO_AGENTS) -> Run:
    steps = []
    if rudder_at is not None:
        steps.append({"at": rudder_at, "commands": {"rudder_rad": 0.1745}})
    if stern_at is not None:
        steps.append({"at": stern_at, "commands": {"stern_plane_rad": stern_rad}})
    return run_in_code({
        "name": "perception-torpedo",
        "vehicle": {"type": "torpedo", "params": {"initial": {"position": [0, 0, 10]}, "buoyancy": None,
                                                  "sensors": sensors or {}},
                    "faults": faults or []},
        "environment": {"seed": 3, "bottom_depth": bottom, "current": {"speed": 0.2, "direction_deg": 45}},
        "clock": {"until": until},
        "agents": [{"type": "constant-commands", "params": {
            "commands": {"n_rpm": 1500, "rudder_rad": 0.0, "stern_plane_rad": 0.0}, "steps": steps}},
            *agents],
    }, path)


@pytest.fixture(scope="module")
def torpedo_turn(tmp_path_factory) -> Run:
    """Straight, then a 10 deg rudder turn, 15 m over a flat bottom (DVL and altimeter locked);
    the altimeter loses its echo for 2 s."""
    return torpedo(tmp_path_factory.mktemp("turn") / "run.mcap", until=60, bottom=25, rudder_at=20,
                   faults=[{"sensor": "sonar", "type": "dropout", "start": 30, "end": 32}])


@pytest.fixture(scope="module")
def torpedo_deep_water(tmp_path_factory) -> Run:
    """Straight and level in deep water: no bottom for the DVL."""
    return torpedo(tmp_path_factory.mktemp("deep") / "run.mcap", until=60, bottom=None,
                   agents=[a for a in TORPEDO_AGENTS if a["type"] != "altitude-from-sonar"])


@pytest.fixture(scope="module")
def torpedo_dive(tmp_path_factory) -> Run:
    """Diving from 85 m above the bottom: the DVL (80 m) and a 90 m altimeter come into range."""
    agents = [{"type": "depth-from-pressure"}, {"type": "ahrs"}, {"type": "velocity-from-dvl"},
              {"type": "altitude-from-sonar", "params": {"max_range_m": 90.0}}]
    return torpedo(tmp_path_factory.mktemp("dive") / "run.mcap", until=50, bottom=95, stern_at=2, stern_rad=0.05,
                   sensors={"sonar": {"max_range_m": 90.0}}, agents=agents)


SEARAZOR_MISSION = """
    # The Searazor climbs a vertical plate on its wheels; its encoders get noisy for 2 s.
    name: perception-searazor
    vehicle:
      type: searazor
      name: crawler1
      params:
        initial: {position: [2.0, 0.0, 6.0]}
        thrust: 0.0
      faults:
        - {sensor: encoders, type: noise_burst, start: 14, end: 16, magnitude: 0.5}
    environment:
      seed: 5
      hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
    clock: {until: 20}
    agents:
      - type: constant-commands
        params:
          commands: {wheel_left_torque_nm: 0.0, wheel_right_torque_nm: 0.0, thruster_angle_rad: 0.0}
          steps:
            - {at: 2, commands: {wheel_left_torque_nm: 0.2, wheel_right_torque_nm: 0.2}}
      - type: wheel-odometry
      - type: ahrs
      - type: depth-from-pressure
      - type: altitude-from-sonar
        params: {kind: range, min_range_m: 0.02, max_range_m: 5.0, near_margin_m: 0.05}
      - type: navigation
        # the axle starts 47.5 mm off the plate: 48 mm wheels, 0.5 mm tyre deflection
        params: {initial_position: [1.9525, 0.0, 6.0], initial_sigma_m: 0.05, hull_normal: [-1.0, 0.0, 0.0]}
    """


@pytest.fixture(scope="module")
def searazor(tmp_path_factory) -> Run:
    """The Searazor climb, from a mission file through the CLI as a real process."""
    tmp = tmp_path_factory.mktemp("searazor")
    mission, record = tmp / "climb.yaml", tmp / "climb.mcap"
    mission.write_text(textwrap.dedent(SEARAZOR_MISSION).lstrip("\n"))
    proc = subprocess.run([sys.executable, "-m", "eaauvs", "run", str(mission), "--listen", LISTEN[0],
                           "--record", str(record), "--json", "--no-progress"],
                          capture_output=True, text=True, timeout=120, cwd=REPO, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return Run.load(record, "crawler1", "succeeded")


# -- depth -------------------------------------------------------------------------------------


@pytest.mark.mission
def test_depth_agrees_with_truth_within_the_sensor_noise(openrov):
    pairs = [(r, t) for r, t in openrov.at_truth(openrov.reps("depth", "depth-from-pressure"))
             if not 30.0 <= r["context"]["stamp"] < 36.0]  # the delayed samples are old, not wrong
    errors = [r["value"]["depth"] - t["eta"][2] for r, t in pairs]
    assert len(pairs) > 300
    # 10 Pa of noise is 1 mm of water: EOS-80 over the column matches the plant's hydrostatics
    assert rms(errors) < 0.002 and abs(float(np.mean(errors))) < 0.0005
    assert max(abs(e) for e in errors) < 0.006
    # the rate is the filter's vertical speed, against the truth's z_dot = (R(Theta) nu_1)_z
    rate_errors = [r["value"]["rate"] - float(rotation_zyx(*t["eta"][3:6])[2] @ t["nu"][0:3]) for r, t in pairs
                   if r["context"]["stamp"] > 2.0]
    assert rms(rate_errors) < 0.025


@pytest.mark.mission
def test_a_20_m_spike_is_rejected_counted_and_lowers_the_next_confidence(openrov):
    reps = openrov.reps("depth", "depth-from-pressure")
    assert all(abs(r["value"]["depth"]) < 6.0 for r in reps)  # 25 m never appears
    assert not any(math.isclose(r["context"]["stamp"], 20.0) for r in reps)
    rejected = openrov.events("perception.rejected")
    assert [e["t"] for e in rejected] == [20.0] and rejected[0]["severity"] == "info"
    assert rejected[0]["data"]["rejected"] == 1
    before = confidences(reps, 15.0, 20.0)
    after = [r["confidence"] for r in reps if 20.0 < r["context"]["stamp"]][:1]
    assert before.min() > 0.8 and after[0] < 0.2
    assert confidences(reps, 24.0, 30.0).min() > 0.9  # recovered
    # no failsafe, nothing worse than info from the depth agent for the spike
    assert not [e for e in openrov.messages["event/perception"] if e["severity"] != "info"]


@pytest.mark.mission
def test_an_impossible_pressure_is_discarded_and_counted_never_published(openrov):
    reps = openrov.reps("depth", "depth-from-pressure")
    assert not any(6.0 <= r["context"]["stamp"] < 7.0 for r in reps)
    assert all(math.isfinite(r["value"]["depth"]) and math.isfinite(r["value"]["rate"]) for r in reps)
    reports = openrov.messages["process/depth-from-pressure"]
    assert sum(r["discarded"] for r in reports) == 10  # 1 s of 10 Hz samples
    warnings = openrov.events("sensor.implausible")
    assert warnings and all(w["source"] == "depth-from-pressure" and w["severity"] == "warning" for w in warnings)
    assert any(7.0 <= r["context"]["stamp"] < 7.5 for r in reps)  # back as soon as the sensor is


@pytest.mark.mission
def test_late_pressure_samples_lose_confidence_with_their_age(openrov):
    reps = openrov.reps("depth", "depth-from-pressure")
    late = [r for r in reps if 31.5 <= r["stamp"] < 35.0]
    assert late and all(math.isclose(r["stamp"] - r["context"]["stamp"], 1.0, abs_tol=1e-6) for r in late)
    # c_age = 0.5 ** (1 s / 0.5 s) = 0.25
    assert all(0.2 < r["confidence"] < 0.26 for r in late)
    assert confidences(reps, 37.0, 50.0).min() > 0.8


# -- AHRS --------------------------------------------------------------------------------------


def attitude_errors_deg(run: Run, t0: float, t1: float) -> np.ndarray:
    pairs = [(r, t) for r, t in run.at_truth(run.reps("attitude", "ahrs")) if t0 <= t["t"] < t1]
    return np.degrees([[wrap(r["value"][n] - t["eta"][3 + i]) for i, n in enumerate(("phi", "theta", "psi"))]
                       for r, t in pairs])


def raw_imu_errors_deg(run: Run, t0: float, t1: float) -> np.ndarray:
    return np.degrees([[wrap(s["attitude"][i] - run.truth[round(s["t"], 6)]["eta"][3 + i]) for i in range(3)]
                       for s in run.messages["sensor/imu"] if t0 <= s["t"] < t1 and round(s["t"], 6) in run.truth])


@pytest.mark.mission
@pytest.mark.parametrize("scenario", ["openrov", "torpedo_turn"])
def test_ahrs_attitude_error_is_below_half_a_degree_rms(scenario, request):
    run: Run = request.getfixturevalue(scenario)
    t1 = 38.0 if scenario == "openrov" else 60.0  # before the IMU's noise burst
    errors = attitude_errors_deg(run, 2.0, t1)
    raw = raw_imu_errors_deg(run, 2.0, t1)
    per_axis = np.sqrt(np.mean(errors ** 2, axis=0))
    assert len(errors) > 300
    assert per_axis.max() < 0.5
    # the gyro smooths the IMU's own attitude (0.2 deg roll/pitch, 0.5 deg heading noise) by far
    assert np.all(per_axis < 0.5 * np.sqrt(np.mean(raw ** 2, axis=0)))
    heading = {r["context"]["stamp"]: r["value"]["heading"] for r in run.reps("heading", "ahrs")}
    assert all(heading[r["context"]["stamp"]] == r["value"]["psi"] for r in run.reps("attitude", "ahrs"))


@pytest.mark.mission
def test_ahrs_rates_are_the_gyro_less_its_bias(torpedo_turn):
    pairs = [(r, t) for r, t in torpedo_turn.at_truth(torpedo_turn.reps("attitude", "ahrs"))]
    errors = [[r["value"][n] - t["nu"][3 + i] for i, n in enumerate(("p", "q", "r"))] for r, t in pairs]
    assert np.sqrt(np.mean(np.square(errors), axis=0)).max() < 0.008  # the gyro's 5 mrad/s white noise


@pytest.mark.mission
def test_ahrs_confidence_falls_when_the_imu_disagrees_with_its_gyro(openrov):
    reps = openrov.reps("attitude", "ahrs")
    nominal = confidences(reps, 5.0, 38.0)
    burst = confidences(reps, 38.5, 40.0)
    assert nominal.min() > 0.8 and nominal.std() > 0.0
    assert burst.max() < 0.3
    assert confidences(reps, 46.0, 50.0).min() > 0.8


@pytest.mark.mission
def test_ahrs_filters_a_crawler_at_the_euler_singularity(searazor):
    """On the wall theta is 84-90 deg: phi and psi split arbitrarily, the rotation does not."""
    pairs = searazor.at_truth(searazor.reps("attitude", "ahrs"))
    angles = []
    for r, t in pairs:
        v = r["value"]
        e = rotation_zyx(v["phi"], v["theta"], v["psi"]).T @ rotation_zyx(*t["eta"][3:6])
        angles.append(math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(e) - 1.0) / 2.0)))))
    assert rms(angles[10:]) < 0.25
    heading = searazor.reps("heading", "ahrs")
    assert max(r["confidence"] for r in heading) < 0.9 * min(r["confidence"] for r in searazor.reps("attitude", "ahrs")
                                                             if r["context"]["stamp"] > 3.0)


# -- altitude ----------------------------------------------------------------------------------


@pytest.mark.mission
def test_altitude_tracks_the_bottom_and_counts_dropouts(torpedo_turn):
    run = torpedo_turn
    reps = run.reps("altitude", "altitude-from-sonar")
    errors = [r["value"]["altitude"] - (25.0 - t["eta"][2]) for r, t in run.at_truth(reps)]
    assert len(errors) > 400
    assert rms(errors) < 0.12 and abs(float(np.mean(errors))) < 0.02  # 0.5 % of 15 m is 0.075 m
    pings = [s for s in run.messages["sensor/sonar"] if s["t"] < 60.0]
    echoes = [s for s in pings if s["range"] is not None]
    before_end = [r for r in reps if r["context"]["stamp"] < 60.0]  # the ping at the end instant may count too
    assert len(before_end) == len(echoes) < len(pings)  # a dropout publishes nothing
    assert not any(30.0 <= t < 32.0 for t in stamps(reps))
    first_after = next(r for r in reps if r["context"]["stamp"] >= 32.0)
    # c_gap = exp(-(2 s - 0.1 s) / 1 s) and 20 of 50 pings lost in the window
    assert first_after["confidence"] < 0.1 < confidences(reps, 25.0, 30.0).min()
    assert confidences(reps, 38.0, 60.0).mean() > 0.95


@pytest.mark.mission
def test_altitude_confidence_falls_towards_the_end_of_the_sonar_range(torpedo_dive):
    reps = torpedo_dive.reps("altitude", "altitude-from-sonar")
    pairs = torpedo_dive.at_truth(reps)
    assert rms([r["value"]["altitude"] - (95.0 - t["eta"][2]) for r, t in pairs]) < 0.6  # 0.5 % of 85 m
    # c_range = (90 m - r) / 13.5 m on the slant range r: 0.41 at 84.5 m level; below 68 m at the dive's
    # 25 deg of pitch (r < 76 m) only c_tilt, 0.68, remains
    far = [r["confidence"] for r in reps if r["value"]["altitude"] > 84.5]
    inner = [r["confidence"] for r in reps if r["value"]["altitude"] < 68.0]
    assert far and inner and max(far) < 0.42 and min(inner) > 0.5


# -- DVL ---------------------------------------------------------------------------------------


@pytest.mark.mission
def test_dvl_velocity_is_invalid_above_its_range_and_valid_below(torpedo_dive):
    run = torpedo_dive
    reps = [r for r in run.reps("velocity", "velocity-from-dvl") if r["context"]["stamp"] < 50.0]
    samples = [s for s in run.messages["sensor/dvl"] if s["t"] < 50.0]  # the sample at the end may count too
    assert len(reps) == len(samples)  # one representation per sample, locked or not
    for rep, sample in zip(reps, samples):
        assert rep["valid"] == sample["bottom_lock"]
        if not rep["valid"]:
            assert rep["reason"] == "no bottom lock" and rep["confidence"] == 0.0
    altitude = {r["context"]["stamp"]: 95.0 - t["eta"][2] for r, t in run.at_truth(reps)}
    assert all(altitude[r["context"]["stamp"]] > 80.0 for r in reps if not r["valid"]
               if r["context"]["stamp"] in altitude)
    valid = [r for r in reps if r["valid"]]
    assert valid and valid[0]["context"]["stamp"] > 10.0 and all(r["valid"] for r in reps[reps.index(valid[0]):])
    # confidence rises from 0 at 80 m to 1 below 68 m
    edge = [r["confidence"] for r in valid if r["context"]["altitude"] > 78.0]
    inner = [r["confidence"] for r in valid if r["context"]["altitude"] < 67.0]
    assert edge and max(edge) < 0.2 and inner and min(inner) == 1.0
    errors = [[r["value"][n] - t["nu"][i] for i, n in enumerate("uvw")] for r, t in run.at_truth(valid)]
    assert np.sqrt(np.mean(np.square(errors), axis=0)).max() < 0.01  # 5 mm/s + 0.2 % of 1.5 m/s
    lock_events = run.events("perception.bottom_lock")
    assert [e["data"]["locked"] for e in lock_events] == [False, True]


@pytest.mark.mission
def test_dvl_without_bottom_is_invalid_on_every_sample(torpedo_deep_water):
    reps = torpedo_deep_water.reps("velocity", "velocity-from-dvl")
    samples = torpedo_deep_water.messages["sensor/dvl"]
    assert len([r for r in reps if r["context"]["stamp"] < 60.0]) == len([s for s in samples if s["t"] < 60.0]) > 250
    assert all(not r["valid"] and r["reason"] == "no bottom lock" for r in reps)


# -- navigation --------------------------------------------------------------------------------


def navigation_track(run: Run) -> list[tuple[float, float, float]]:
    """(t, horizontal error vs truth, sigma_xy) at the truth's sample times."""
    out = []
    for r, t in run.at_truth(run.reps("navigation", "navigation")):
        v = r["value"]
        out.append((t["t"], math.hypot(v["x"] - t["eta"][0], v["y"] - t["eta"][1]),
                    math.hypot(v["sigma_x"], v["sigma_y"])))
    return out


@pytest.mark.mission
def test_navigation_with_dvl_stays_within_a_few_centimetres(torpedo_turn):
    track = navigation_track(torpedo_turn)
    assert track[-1][0] > 59.0
    assert max(e for _, e, _ in track) < 0.1  # 80 m travelled, straight and turning
    assert max(s for _, _, s in track) < 0.3
    nav = torpedo_turn.reps("navigation", "navigation")
    pairs = torpedo_turn.at_truth(nav)
    assert rms([r["value"]["z"] - t["eta"][2] for r, t in pairs]) < 0.005
    assert rms([r["value"]["u"] - t["nu"][0] for r, t in pairs]) < 0.02
    assert min(r["confidence"] for r in nav) > 0.9


@pytest.mark.mission
def test_navigation_without_dvl_dead_reckons_with_growing_covariance(torpedo_deep_water):
    track = navigation_track(torpedo_deep_water)
    errors = {round(t): e for t, e, _ in track}
    sigmas = [s for _, _, s in track]
    assert errors[20] < errors[40] < errors[59] and errors[59] > 10.0
    assert all(b >= a for a, b in zip(sigmas, sigmas[1:])) and sigmas[-1] > 10.0
    nav = torpedo_deep_water.reps("navigation", "navigation")
    assert nav[-1]["confidence"] < 0.4 < nav[50]["confidence"]


# -- odometry ----------------------------------------------------------------------------------


@pytest.mark.mission
def test_odometry_distance_matches_the_truth_path_on_the_searazor_climb(searazor):
    run = searazor
    times = sorted(run.truth)
    positions = np.array([run.truth[t]["eta"][0:3] for t in times])
    path = dict(zip(times, np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(positions, axis=0), axis=1))))))
    pairs = run.at_truth(run.reps("odometry", "wheel-odometry"))
    final_rep, final_truth = pairs[-1]
    truth_path = path[round(final_truth["t"], 6)]
    assert truth_path > 4.0  # the climb
    assert abs(final_rep["value"]["distance"] - truth_path) < 0.01 * truth_path
    assert abs(final_rep["value"]["distance"] - path[round(pairs[0][1]["t"], 6)] - (truth_path - path[
        round(pairs[0][1]["t"], 6)])) < 0.05
    moving = [(r, t) for r, t in pairs if t["t"] > 4.0 and not 14.0 <= t["t"] < 16.5]
    assert rms([r["value"]["yaw_rate"] - t["nu"][5] for r, t in moving]) < 0.005
    assert rms([r["value"]["speed"] - t["nu"][0] for r, t in moving]) < 0.01  # contact point vs origin


@pytest.mark.mission
def test_odometry_confidence_falls_when_its_wheel_speeds_disagree(searazor):
    reps = searazor.reps("odometry", "wheel-odometry")
    nominal = confidences(reps, 4.0, 14.0)
    noisy = confidences(reps, 14.5, 16.0)
    assert nominal.min() > 0.8 and noisy.max() < 0.3
    assert confidences(reps, 18.0, 20.0).min() > 0.8


@pytest.mark.mission
def test_navigation_on_the_hull_follows_the_odometry(searazor):
    pairs = searazor.at_truth(searazor.reps("navigation", "navigation"))
    errors = [np.linalg.norm(np.subtract([r["value"][k] for k in "xyz"], t["eta"][0:3])) for r, t in pairs]
    assert max(errors) < 0.05  # 4.6 m up the wall


# -- activation --------------------------------------------------------------------------------


class ControlScriptParams(Params):
    schedule: list[tuple[float, str, str]] = Field(default_factory=list, description="(t, agent, action)")


class ControlScript(Agent):  # the diagnostic agent's stand-in
    """Publishes Control messages on control/<agent> at the scheduled times."""

    Params = ControlScriptParams
    loop = "fast"

    async def setup(self) -> None:
        self.pending = sorted(self.params.schedule)  # type: ignore[attr-defined]

    def step(self) -> None:
        now = self.ctx.now()
        while self.pending and self.pending[0][0] <= now + 1e-9:
            _, agent, action = self.pending.pop(0)
            self.ctx.publish(f"control/{agent}", Control(t=now, agent=agent, action=action,  # type: ignore[arg-type]
                                                         reason="test", by=self.ctx.name))


@pytest.mark.mission
def test_inhibiting_an_agent_stops_its_representations_and_activating_restores_them(tmp_path):
    registry = Registry.from_entry_points()
    registry.register("agents", "control-script", ControlScript)
    run = run_in_code({
        "name": "perception-control", "vehicle": {"type": "openrov"}, "clock": {"until": 12},
        "agents": [{"type": "depth-from-pressure"}, {"type": "ahrs"}, {"type": "navigation"},
                   {"type": "depth-hold", "params": {"target": 2.0}},
                   {"type": "control-script", "params": {"schedule": [
                       [4.0, "depth-from-pressure", "inhibit"], [4.0, "navigation", "inhibit"],
                       [5.0, "ahrs", "inhibit"], [8.0, "depth-from-pressure", "activate"],
                       [8.0, "navigation", "activate"], [9.0, "ahrs", "activate"]]}}],
    }, tmp_path / "control.mcap", registry)
    assert run.status == "succeeded"
    for source, kinds, off, on in (("depth-from-pressure", ["depth"], 4.0, 8.0),
                                   ("navigation", ["navigation"], 4.0, 8.0),
                                   ("ahrs", ["attitude", "heading"], 5.0, 9.0)):
        for kind in kinds:
            t = stamps(run.reps(kind, source))
            assert not np.any((t >= off + 0.01) & (t < on)), (source, kind)
            assert np.any(t < off) and np.any((t > on) & (t < on + 0.5)) and t[-1] > 11.8, (source, kind)
        reports = run.messages[f"process/{source}"]
        assert any(not r["active"] and r["processed"] == 0 for r in reports)
    events = [e for key in ("event/perception",) for e in run.messages[key]]
    assert sorted((e["t"], e["data"]["agent"]) for e in events if e["kind"].startswith("perception.inhibit")) == [
        (4.0, "depth-from-pressure"), (4.0, "navigation"), (5.0, "ahrs")]
    assert sorted((e["t"], e["data"]["agent"]) for e in run.events("perception.activated")) == [
        (8.0, "depth-from-pressure"), (8.0, "navigation"), (9.0, "ahrs")]
    # after the gap the depth filter restarts: its first sample says it has no track yet
    first = next(r for r in run.reps("depth", "depth-from-pressure") if r["context"]["stamp"] >= 8.0)
    assert first["confidence"] < 0.55
