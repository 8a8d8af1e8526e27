"""The plug-ins in their mission: the Searazor crosses a fouled patch beside a weld, slowly."""

from __future__ import annotations

import json

from conftest import eaauvs, failures, run_mission


def test_both_plugins_are_registered_under_their_entry_points():
    proc = eaauvs("agents", "--json")
    assert proc.returncode == 0, proc.stderr
    listed = json.loads(proc.stdout)
    assert "distribution 'eaauvs-fouling " in listed["agents"]["fouling-detector"]["origin"]
    behaviour = listed["behaviours"]["slow-over-fouling"]
    assert behaviour["uses"] == {"fouling": 1.0, "odometry": 0.3} and behaviour["proposes"] == ["hull_speed"]


def test_the_crawler_finds_the_patch_and_slows_over_it_once():
    summary = run_mission()
    assert summary["status"] == "succeeded", failures(summary)
    assert all(c["passed"] for c in summary["criteria"])  # the plan, one slowing, slow over it, fast past it
    detector = next(a for a in summary["agents"] if a["type"] == "fouling-detector")
    assert detector["error"] == "" and detector["restarts"] == 0
