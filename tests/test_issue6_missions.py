"""The decision-agent missions of missions/, from their recordings: what they do, when, and why.

Each mission runs once per session (``shipped_run``, shared with the generic every-mission test).
"""

from __future__ import annotations

from conftest import run_cli
from eaauvs.recording import read_json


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
    assert "follow-seam 0.40 (not eligible)" in proc.stdout
