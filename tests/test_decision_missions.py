"""The decision-agent missions of missions/, from their recordings: what they do, when, and why.

Each mission runs once per test run (``shipped_run``, shared with the generic every-mission test).
"""

from __future__ import annotations

import pytest

from conftest import run_cli
from eaauvs._recording import read_json

pytestmark = pytest.mark.mission


def _decisions(record, vehicle):
    return [d for _, _, d in read_json(record, [f"eaauvs/{vehicle}/behaviour/decision"])]


def _events(record, vehicle):
    return [d for t, _, d in read_json(record) if t.startswith(f"eaauvs/{vehicle}/event/")]


def test_hull_inspection_switches_to_sonar_when_the_lamps_fail_and_back_when_they_return(shipped_run):
    result, record = shipped_run("hull-inspection")
    assert result["status"] == "succeeded", result
    decisions = _decisions(record, "crawler1")
    active = [(d["t"], d["active"]) for d in decisions if d["task"] == "inspect-weld"]
    to_sonar = next(t for t, a in active if "follow-hull-range" in a)
    back = next(t for t, a in active if t > to_sonar and "follow-seam" in a)
    # the lamps fail at 12 s: camera-edges marks its own frames invalid, the decision follows within one
    # slow period (4 Hz); they return at 20 s and the diagnostic agent trusts the camera after 5 s
    assert 12.0 < to_sonar <= 12.25 + 1e-9, active
    assert 25.0 <= back <= 27.0, active
    assert next(t for t, a in active if "follow-seam" in a) == 2.0
    switch = next(d for d in decisions if d["t"] == to_sonar)
    scores = {s["behaviour"]: s for s in switch["scores"]}
    assert scores["follow-seam"]["terms"]["hull_edges"] == 0.0 and not scores["follow-seam"]["eligible"]
    assert scores["follow-hull-range"]["eligible"] and scores["follow-hull-range"]["terms"]["range"] > 0.5
    events = _events(record, "crawler1")
    kinds = [e["kind"] for e in events]
    assert kinds.count("camera.dark") == 1 and kinds.count("plan.completed") == 1
    done = next(e for e in events if e["kind"] == "behaviour.completed" and e["data"]["behaviour"] == "follow-seam")
    assert "3.5" in done["text"]
    # the whole seam: from the start (6 m deep) 3.5 m up the wall on the odometer
    truth = [d for _, _, d in read_json(record, ["eaauvs/crawler1/truth"])]
    climbed = truth[0]["eta"][2] - truth[-1]["eta"][2]
    assert 3.4 < climbed < 3.6, climbed
    proc = run_cli("log", str(record))
    assert proc.returncode == 0, proc.stderr
    assert "DECISION  task inspect-weld: running attitude, follow-hull-range" in proc.stdout
    assert "follow-seam 0.38 (not eligible)" in proc.stdout


def test_torpedo_survey_catches_the_stuck_depth_and_surfaces_on_the_navigation_estimate(shipped_run):
    result, record = shipped_run("torpedo-survey")
    assert result["status"] == "succeeded", result
    events = _events(record, "auv1")
    first = lambda kind: next(e for e in events if e["kind"] == kind)  # noqa: E731
    stuck = first("sensor.stuck")
    assert 240.0 < stuck["t"] <= 242.0  # the pressure sensor sticks at 240 s; the bound is 2 s
    replan = first("plan.contingency")
    assert replan["data"]["contingency"] == "depth-sensor-lost" and replan["t"] - stuck["t"] <= 0.5
    assert first("autopilot.depth_source")["data"]["source"] == "navigation"
    surfaced = next(e for e in events if e["kind"] == "behaviour.completed" and e["data"]["behaviour"] == "surface")
    assert "navigation estimate" in surfaced["text"]
    kinds = [e["kind"] for e in events]
    assert kinds.count("plan.aborted") == 1 and "plan.completed" not in kinds and "plan.failed" not in kinds
    truth = [d for _, _, d in read_json(record, ["eaauvs/auv1/truth"])]
    lanes = [d for d in truth if 120.0 <= d["t"] <= 240.0]
    assert max(abs(d["eta"][2] - 10.0) for d in lanes) < 0.2  # the survey's depth, before the fault
    up = [d for d in truth if d["t"] >= stuck["t"]]
    assert max(d["eta"][2] for d in up) < 10.5 and up[-1]["eta"][2] < 0.5  # straight up, not down
    # the lawnmower crabs into the 0.2 m/s cross current: the first lane (east 0) is held within 1.5 m
    lane1 = [d["eta"][1] for d in truth if 100.0 <= d["eta"][0] <= 200.0 and d["t"] < 200.0]
    assert lane1 and max(abs(y) for y in lane1) < 1.5


@pytest.mark.parametrize("name", ["alpha-equivalent", "alpha-full-stack"])
def test_alpha_equivalent_visits_alphas_waypoints_and_is_deterministic(name, shipped_run, tmp_path):
    """Both alpha missions: on the INS (the side-by-side) and on the IMU, pressure sensor and DVL."""
    from conftest import MISSIONS, endpoint
    result, record = shipped_run(name)
    assert result["status"] == "succeeded", result
    events = _events(record, "alpha")
    reached = [(e["data"]["north"], e["data"]["east"]) for e in events if e["kind"] == "behaviour.waypoint"]
    # s1_alpha's points (x east, y north): (60,-40) (60,-160) (150,-160) (180,-100) (150,-40), then (0,-20)
    assert reached == [(-40, 60), (-160, 60), (-160, 150), (-100, 180), (-40, 150), (-20, 0)]
    again = tmp_path / "again.mcap"
    # again on asyncio's own loop (the first run was on uvloop's, the CLI's default where it is installed)
    proc = run_cli("run", str(MISSIONS / f"{name}.yaml"), "--listen", endpoint(), "--record", str(again),
                   "--no-progress", env={"EAAUVS_LOOP": "asyncio"})
    assert proc.returncode == 0, proc.stderr
    assert again.read_bytes() == record.read_bytes()  # the same mission, the same recording, byte for byte
    topics = {t for t, _, _ in read_json(record)}
    if name == "alpha-equivalent":  # flown on the INS's solution alone: no other navigation, attitude or depth
        reps = {t.split("/rep/", 1)[1] for t in topics if "/rep/" in t}
        assert reps == {"navigation/navigation-from-ins"}, reps
        ins = [d["t"] for t, _, d in read_json(record, ["eaauvs/alpha/sensor/ins"])]
        # 512 s, the whole mission at 10 Hz (its torpedo starts at z = 0, half out of the water, and drops in)
        assert len(ins) == 10 * 512 + 1 and ins[1] - ins[0] == pytest.approx(0.1)
    else:
        assert {"eaauvs/alpha/sensor/imu", "eaauvs/alpha/rep/attitude/attitude-from-imu",
                "eaauvs/alpha/rep/navigation/navigation"} <= topics and "eaauvs/alpha/sensor/ins" not in topics
