"""The adversarial scenario suite (bench/adversarial.py and its adversarial_*.py modules): its judge on
hand-made event lists whose verdicts are known, its generator, and a few real runs asserting what the
diagnostic agent holds today.

The full suite runs from bench/ (see BENCHMARKS.md); here only a fixed subset, each run a few seconds.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import asdict
from pathlib import Path

import pytest

from eaauvs._mission import Mission

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "bench"))

import adversarial as A  # noqa: E402
from adversarial_run import _Spells  # noqa: E402
from adversarial_score import _sensors_of  # noqa: E402


# -- the judge on synthetic events ---------------------------------------------------------------------

def ev(t: float, kind: str, severity: str = "warning", source: str = "diagnostic", **data) -> dict:
    return {"t": t, "kind": kind, "severity": severity, "source": source, "text": data.pop("text", f"{kind}"),
            "data": data}


def stuck_depth(t: float) -> dict:
    return ev(t, "sensor.stuck", subject="depth/depth-from-pressure", targets=["depth/depth-from-pressure"])


def invalid(t: float, kind: str, source: str, by: str = "diagnostic") -> dict:
    return {"t": t, "kind": kind, "source": source, "valid": False, "reason": "x", "by": by}


PRESSURE_STUCK = A.Truth("pressure", "stuck", "stuck", 50.0, 80.0)


def test_a_right_alarm_is_a_detection_with_its_latency_and_no_false_alarm():
    rows, false, _ = A.judge([PRESSURE_STUCK], [stuck_depth(51.0)], [invalid(51.0, "depth", "depth-from-pressure")],
                             until=120.0)
    (r,) = rows
    assert r.detected and r.latency == pytest.approx(1.0) and r.blame_right is True
    assert r.bound == 2.0 and r.within_bound is True  # the README's 2 s for a stuck depth
    assert false == []  # the invalidation at the same instant is the same alarm, not a second one


def test_a_late_alarm_misses_the_readme_bound():
    rows, _, _ = A.judge([PRESSURE_STUCK], [stuck_depth(53.5)], [], until=120.0)
    assert rows[0].detected and rows[0].latency == pytest.approx(3.5) and rows[0].within_bound is False


def test_nothing_raised_is_a_miss():
    rows, false, _ = A.judge([PRESSURE_STUCK], [ev(60.0, "diagnostic.trust", "info", stream="depth/x", trust=0.9)],
                             [], until=120.0)
    assert not rows[0].detected and rows[0].latency is None and rows[0].blame_right is None and false == []
    assert rows[0].within_bound is False  # a bound with no detection is not met


def test_blaming_a_healthy_sensor_is_wrong_blame_and_a_false_alarm():
    wrong = ev(52.0, "sensor.spike", subject="heading/ahrs", targets=["heading/ahrs"])
    rows, false, _ = A.judge([PRESSURE_STUCK], [wrong], [], until=120.0)
    (r,) = rows
    assert r.detected and r.latency is None and r.blame_right is False and r.wrong[0]["blamed"] == ["imu"]
    assert [f["t"] for f in false] == [52.0]
    # the right alarm too, then the wrong one: still wrong blame (the engineer is told a healthy sensor failed)
    rows, false, _ = A.judge([PRESSURE_STUCK], [stuck_depth(51.0), wrong], [], until=120.0)
    assert rows[0].latency == pytest.approx(1.0) and rows[0].blame_right is False and len(false) == 1


def test_alarms_outside_the_window_and_grace_are_false():
    before, in_grace, after = stuck_depth(49.0), stuck_depth(81.0), stuck_depth(84.0)
    rows, false, _ = A.judge([PRESSURE_STUCK], [before, in_grace, after], [], until=120.0, grace=2.5)
    assert rows[0].detected and rows[0].latency == pytest.approx(31.0)  # the first inside [50, 82.5]
    assert sorted(f["t"] for f in false) == [49.0, 84.0]


def test_a_permanent_fault_lasts_to_the_end():
    drift = A.Truth("pressure", "drift_slow", "drift", 50.0, None, magnitude=0.005 * A.PA_PER_M)
    rows, false, _ = A.judge([drift], [ev(199.0, "sensor.drift", subject="depth/depth-from-pressure vs DVL heave",
                                          targets=["depth/depth-from-pressure"])], [], until=250.0)
    assert rows[0].detected and rows[0].latency == pytest.approx(149.0) and false == []
    assert rows[0].bound == pytest.approx(200.0) and rows[0].within_bound  # 1 m at 0.005 m/s


def test_what_is_not_an_alarm():
    events = [
        stuck_depth(51.0) | {"severity": "info"},  # info
        stuck_depth(52.0) | {"source": "depth-from-pressure"},  # not the diagnostic agent
        ev(53.0, "danger.low_battery", subject="battery"),  # a danger, not a sensor fault
        ev(54.0, "diagnostic.overflow"),  # the agent's own trouble
    ]
    rows, false, _ = A.judge([PRESSURE_STUCK], events, [invalid(55.0, "depth", "depth-from-pressure", by="operator")],
                             until=120.0)
    assert not rows[0].detected and false == []


def test_a_fault_on_a_stream_already_invalid_is_masked():
    drift = A.Truth("pressure", "drift_fast", "drift", 50.0, None, magnitude=1000.0)
    early = [invalid(10.0, "depth", "depth-from-pressure")]
    rows, false, _ = A.judge([drift], [], early, until=120.0)
    assert not rows[0].detected and rows[0].masked and len(false) == 1  # the early invalidation was false
    restored = early + [{"t": 20.0, "kind": "depth", "source": "depth-from-pressure", "valid": True, "reason": "",
                         "by": "diagnostic"}]
    rows, _, _ = A.judge([drift], [], restored, until=120.0)
    assert not rows[0].masked
    rows, _, _ = A.judge([A.Truth("dvl", "drift_fast", "drift", 50.0, None, magnitude=0.03)], [], early, until=120.0)
    assert not rows[0].masked  # another sensor's stream


def test_invalid_time():
    valid = {"valid": True, "reason": "", "by": "diagnostic"}
    changes = [invalid(10.0, "depth", "d"), invalid(12.0, "attitude", "a"),
               dict(valid, t=15.0, kind="depth", source="d"), dict(valid, t=20.0, kind="attitude", source="a"),
               invalid(90.0, "depth", "d"),
               invalid(95.0, "velocity", "v", by="operator")]
    assert A.invalid_time(changes, until=100.0) == pytest.approx(10.0 + 10.0)


def test_an_invalidation_without_an_event_is_an_alarm():
    rows, false, _ = A.judge([], [], [invalid(30.0, "velocity", "velocity-from-dvl")], until=120.0)
    assert rows == [] and false[0]["blamed"] == ["dvl"] and false[0]["kind"] == "validity.invalidated"


def test_two_faults_at_once_each_judged_and_neither_blamed_for_the_other():
    dvl = A.Truth("dvl", "dropout", "dropout", 60.0, 70.0)
    events = [stuck_depth(51.0), ev(61.0, "sensor.timeout", subject="velocity/velocity-from-dvl",
                                    targets=["velocity/velocity-from-dvl"])]
    rows, false, _ = A.judge([PRESSURE_STUCK, dvl], events, [], until=120.0)
    assert [r.latency for r in rows] == [pytest.approx(1.0), pytest.approx(1.0)]
    assert all(r.blame_right for r in rows) and false == []
    # in the DVL's window, an alarm on the (also faulty) pressure sensor is not a wrong blame, nor a detection
    rows, false, _ = A.judge([PRESSURE_STUCK, dvl], [stuck_depth(65.0)], [], until=120.0)
    assert not rows[1].detected and rows[1].blame_right is None and rows[1].wrong == [] and false == []
    # an alarm blaming only a healthy sensor counts for both: a wrong attribution of either fault
    rows, false, _ = A.judge([PRESSURE_STUCK, dvl], [ev(65.0, "sensor.timeout", subject="sensor imu")], [],
                             until=120.0)
    assert all(r.detected and r.blame_right is False for r in rows) and len(false) == 1


def test_a_single_spike_is_detected_by_its_rejection():
    spike = A.Truth("pressure", "spike", "spike", 100.0, 100.101, magnitude=201000.0)
    note = ev(100.5, "sensor.spike", "info", stream="sensor pressure", rejected=True)
    rows, false, _ = A.judge([spike], [note], [], until=120.0)
    assert rows[0].detected and rows[0].latency == pytest.approx(0.5) and not rows[0].warned and false == []
    rows, _, _ = A.judge([spike], [note | {"severity": "warning"}], [], until=120.0)
    assert rows[0].warned
    # the depth filter's own rejection counts too
    rej = ev(100.0, "perception.rejected", "info", source="depth-from-pressure", agent="depth-from-pressure")
    rows, _, _ = A.judge([spike], [rej], [], until=120.0)
    assert rows[0].detected and rows[0].latency == pytest.approx(0.0)


def test_alarms_the_plant_explains_are_neither_false_nor_wrong_blame():
    odo = ev(81.5, "sensor.inconsistent", subject="odometry/wheel-odometry yaw rate vs gyro",
             targets=["odometry/wheel-odometry"])
    rows, false, explained = A.judge([], [odo], [], until=100.0, excuses={"encoders": [(79.0, 82.0)]})
    assert false == [] and len(explained) == 1
    rows, false, explained = A.judge([], [odo], [], until=100.0, excuses={"encoders": [(10.0, 12.0)]})
    assert len(false) == 1 and explained == []
    # an altimeter beyond its range during a pressure fault: not a wrong blame; the excuse of another sensor
    # does not cover it
    alt = ev(60.0, "sensor.timeout", subject="altitude/altitude-from-sonar", targets=["altitude/altitude-from-sonar"])
    rows, false, explained = A.judge([PRESSURE_STUCK], [stuck_depth(51.0), alt], [], until=120.0,
                                     excuses={"sonar": [(59.0, math.inf)]})
    assert rows[0].blame_right is True and false == [] and len(explained) == 1
    rows, _, _ = A.judge([PRESSURE_STUCK], [alt], [], until=120.0, excuses={"sonar": [(59.0, math.inf)]})
    assert not rows[0].detected  # an explained alarm detects nothing
    rows, false, explained = A.judge([PRESSURE_STUCK], [stuck_depth(51.0), alt], [], until=120.0,
                                     excuses={"dvl": [(59.0, math.inf)]})
    assert rows[0].blame_right is False and len(false) == 1 and explained == []


def test_excuse_spells_from_the_truth():
    spells = _Spells()
    for t, z in ((0.0, 10.0), (1.0, 5.0), (2.0, 0.5), (3.0, 10.0)):  # 35 m of water: beyond 29 m above 6 m
        spells.truth({"t": t, "eta": [0, 0, z, 0, 0, 0], "state": {}}, bottom=35.0)
    assert spells.close() == {"sonar": [(1.0, 3.0)]}
    spells = _Spells()
    spells.truth({"t": 0.0, "eta": [0, 0, 5, 0, 0, 0], "state": {"attached": 1.0, "wheel_left_slipping": 1.0}}, None)
    assert spells.close() == {"encoders": [(0.0, math.inf)]}


@pytest.mark.parametrize("name, sensors", [
    ("sensor pressure", {"pressure"}),
    ("sensor sonar_forward", {"sonar_forward"}),
    ("depth/depth-from-pressure", {"pressure"}),
    ("depth/depth-from-pressure vs DVL heave", {"pressure"}),  # the DVL is the witness, not the accused
    ("odometry/wheel-odometry yaw rate vs gyro", {"encoders"}),
    ("navigation/navigation-from-ins", {"ins"}),
    ("navigation/navigation", {"imu", "dvl", "pressure", "encoders"}),
    ("altitude/altitude-from-sonar", {"sonar"}),
    ("range/altitude-from-sonar", {"sonar"}),
    ("camera coherence", {"camera"}),
    ("dvl", {"dvl"}),
    ("perception load", set()),
])
def test_blame_parsing(name, sensors):
    assert _sensors_of(name) == sensors


def test_summary_goals_and_false_alarms_per_hour():
    alarm = {"t": 5.0, "kind": "sensor.drift", "severity": "warning", "blamed": ["pressure"], "what": ""}
    clean = A.Verdict("torpedo:level:none:1", "torpedo", "level", "none", 1, 1800.0, "succeeded", "", 1.0, [],
                      [alarm], 0)
    rows, false, _ = A.judge([PRESSURE_STUCK], [stuck_depth(51.0)], [], until=120.0)
    faulty = A.Verdict("torpedo:level:stuck:1", "torpedo", "level", "stuck", 1, 120.0, "succeeded", "", 1.0, rows,
                       false, 0)
    s = A.summarise([clean, faulty])
    (nf,) = s["no_fault"]
    assert nf["hours"] == pytest.approx(0.5) and nf["false_alarms"] == 1 and nf["per_hour"] == pytest.approx(2.0)
    (cell,) = s["faults"]
    assert (cell["class"], cell["faults"], cell["detected"], cell["blame_right"]) == ("stuck", 1, 1, 1)
    assert s["goals"]["blame_95"] is True and s["goals"]["zero_false_alarms_over_10_h"] is False
    assert s["goals"]["latencies_met"] is True


def test_bounds_per_vehicle_and_the_json_round_trip(tmp_path):
    drift = A.Truth("pressure", "drift_medium", "drift", 50.0, None, magnitude=0.02 * A.PA_PER_M)
    assert A.bound_of(drift, "torpedo") == (pytest.approx(50.0), "goal: before 1 m of error")
    assert A.bound_of(drift, "searazor") == (None, "")  # the goal is for the vehicles with a DVL
    assert A.bound_of(A.Truth("imu", "bias", "bias", 50.0, None, 0.01, "angular_rate[2]"))[0] is None  # < 0.02
    assert A.bound_of(A.Truth("imu", "intermittent", "dropout", 50.0, 60.0))[0] is None  # not the README's case
    rows, false, _ = A.judge([drift], [], [], until=200.0, vehicle="torpedo")
    v = A.Verdict("torpedo:level:drift_medium:1", "torpedo", "level", "drift_medium", 1, 200.0, "succeeded", "", 1.0,
                  rows, false, 0, excuses={"sonar": [(1.0, 2.0)]})
    path = tmp_path / "v.json"
    path.write_text(json.dumps({"verdicts": [asdict(v)]}))
    (back,) = A.load_verdicts(path)
    assert back == v and A.summarise([back]) == A.summarise([v])


# -- the generator ---------------------------------------------------------------------------------------

def test_every_generated_mission_is_valid_and_its_truth_matches_its_faults():
    for vehicle in A.VEHICLES:
        for i, manoeuvre in enumerate(A.MANOEUVRES):
            for cls in ("none",) + A.FAULT_CLASSES:
                scn = A.generate(vehicle, manoeuvre, cls, 7 + i)
                Mission.model_validate(scn.mission)  # the loader's own checks, faults on real sensors included
                faults = scn.mission["vehicle"].get("faults", [])
                assert (cls == "none") == (not faults) == (not scn.truth)
                for row in scn.truth:
                    assert row.sensor in A.FAULTABLE[vehicle]
                    assert 0.0 < row.start < scn.until and (row.end is None or row.start < row.end < scn.until)
                    mine = [f for f in faults if f["sensor"] == row.sensor]
                    assert min(f["start"] for f in mine) == row.start
                    if row.fault_class == "intermittent":
                        assert [(f["start"], f["end"]) for f in mine] == row.segments and len(mine) >= 3
                    if row.type == "drift" and row.sensor == "pressure":  # time to accumulate 1 m of error
                        assert scn.until >= row.start + 1.0 / (abs(row.magnitude) / A.PA_PER_M)
                if cls == "double":
                    assert len({r.sensor for r in scn.truth}) == 2


def test_the_generator_is_deterministic_and_the_seed_matters():
    a, b = A.generate("remus100", "pitch_reversals", "bias", 3), A.generate("remus100", "pitch_reversals", "bias", 3)
    assert a.mission == b.mission and a.truth == b.truth
    assert A.generate("remus100", "pitch_reversals", "bias", 4).mission != a.mission
    forced = A.generate("torpedo", "level", "stuck", 1, sensor="pressure")
    assert forced.truth[0].sensor == "pressure" and forced.key.startswith("torpedo:level:stuck:1")


# -- real runs: what holds today -----------------------------------------------------------------------

def run(tmp_path: Path, vehicle: str, manoeuvre: str, cls: str, seed: int, sensor: str | None = None) -> A.Verdict:
    scn = A.generate(vehicle, manoeuvre, cls, seed, sensor=sensor)
    out = A.run_scenario(scn, tmp_path)
    assert out.error == "" and out.status in ("succeeded", "failed"), out.error
    assert out.sim_time == pytest.approx(scn.until)
    return A.judge_run(scn, out)


@pytest.mark.mission
def test_a_stuck_pressure_sensor_on_the_torpedo_is_caught_within_the_readme_bound(tmp_path):
    v = run(tmp_path, "torpedo", "level", "stuck", 1, sensor="pressure")
    (r,) = v.rows
    assert r.detected and r.blame_right and r.latency is not None and r.latency <= 2.0, r
    assert v.false_alarms == []


@pytest.mark.mission
def test_a_pressure_dropout_on_the_openrov_in_heave_reversals_is_caught_within_the_readme_bound(tmp_path):
    v = run(tmp_path, "openrov", "pitch_reversals", "dropout", 2, sensor="pressure")
    (r,) = v.rows
    assert r.detected and r.blame_right and r.latency is not None and r.latency <= 1.0, r
    assert v.false_alarms == []


@pytest.mark.mission
def test_a_fast_depth_drift_on_the_torpedo_diving_is_caught_before_1_m_of_error(tmp_path):
    v = run(tmp_path, "torpedo", "diving", "drift_fast", 1, sensor="pressure")
    (r,) = v.rows
    assert r.detected and r.blame_right and r.within_bound, r
    assert v.false_alarms == []


@pytest.mark.mission
def test_a_healthy_remus_reversing_its_stern_planes_raises_no_alarm(tmp_path):
    """Pitch about +-0.2 rad and heave up to 0.4 m/s every 3-7 s: the depth change against the DVL heave
    integrated over the same intervals, with the attitude at each DVL sample's time, is noise only."""
    v = run(tmp_path, "remus100", "pitch_reversals", "none", 1)
    assert v.false_alarms == [], v.false_alarms
    assert v.invalid_s == 0.0


@pytest.mark.mission
def test_a_small_pitch_bias_on_the_torpedo_is_the_imu_s_within_30_s_not_the_depth_s(tmp_path):
    """0.022 rad on theta at 57 s: a step of the attitude its gyro does not see, and in the IMU-vs-DVL surge
    residual a ramp of g x 0.022 = 0.22 m/s^2; the depth residual, u x 0.022 = 0.026 m/s, is not the depth's."""
    v = run(tmp_path, "torpedo", "pitch_reversals", "bias", 4, sensor="imu")
    (r,) = v.rows
    assert (r.channel, round(r.magnitude, 3)) == ("attitude[1]", -0.022)
    assert r.detected and r.blame_right and r.within_bound, r
    assert v.false_alarms == []


@pytest.mark.mission
def test_a_dvl_heave_bias_on_the_remus_is_the_dvl_s_not_the_depth_s(tmp_path):
    """-0.064 m/s on the DVL's w at 65.5 s: the depth residual grows at 0.064 m/s, and the DVL's velocity
    steps against the IMU's integrated acceleration: blamed on the DVL, never on the pressure sensor."""
    v = run(tmp_path, "remus100", "diving", "bias", 11, sensor="dvl")
    (r,) = v.rows
    assert (r.channel, round(r.magnitude, 3)) == ("velocity[2]", -0.064)
    assert r.detected and r.blame_right and r.latency is not None and r.latency < 10.0, r
    assert v.false_alarms == []


@pytest.mark.mission
def test_a_slow_depth_drift_on_the_torpedo_is_caught_before_1_m_of_error(tmp_path):
    """-0.0077 m/s from 65 s (1 m after 130 s): the CUSUM's excess over its 0.0025 m/s allowance makes 0.1 m
    in 20 s, then the residual's constant rate (a depth drift, not a velocity's) is confirmed."""
    v = run(tmp_path, "torpedo", "level", "drift_slow", 1002, sensor="pressure")
    (r,) = v.rows
    assert r.detected and r.blame_right and r.within_bound and r.latency < 0.5 * r.bound, r
    assert v.false_alarms == []


@pytest.mark.mission
def test_a_slow_depth_drift_on_the_torpedo_turning_in_a_current_is_caught_before_1_m_of_error(tmp_path):
    """0.0087 m/s from 42.4 s (1 m after 115 s), on a healthy residual that wanders by +-0.002 m/s in the turn:
    once found a ramp in its first seconds and never blamed; now the pressure sensor's, well within its bound."""
    v = run(tmp_path, "torpedo", "turn_in_current", "drift_slow", 1500, sensor="pressure")
    (r,) = v.rows
    assert r.detected and r.blame_right and r.within_bound and r.latency < 0.75 * r.bound, r
    assert v.false_alarms == []


@pytest.mark.mission
def test_a_stuck_imu_on_the_searazor_blames_the_imu_alone(tmp_path):
    """The crawler's attitude loop flies on the stuck IMU and it tumbles on its hull: its depth moves 0.35 m in
    0.5 s for real (once a pressure spike: the stuck IMU explained none of it) and its hull range falls below
    the sonar's 2 cm, which then reports no echo (once a timeout: the sonar's produces lacked ``range``)."""
    v = run(tmp_path, "searazor", "heading_reversals", "stuck", 1000)
    (r,) = v.rows
    assert r.sensor == "imu" and r.detected and r.blame_right and r.latency < 2.0, r
    assert v.false_alarms == []
