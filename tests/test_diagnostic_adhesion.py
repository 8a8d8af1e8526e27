"""Loss of hull adhesion is a danger the diagnostic agent sees from the hull-range sonar."""

from __future__ import annotations

import pytest

from eaauvs._recording import read_json



@pytest.mark.mission
def test_loss_of_adhesion_is_raised_within_one_slow_loop_period(shipped_run):
    result, record = shipped_run("diagnostics-adhesion")
    assert result["status"] == "succeeded", result
    truth = [(d["t"], d["state"]["attached"]) for _, _, d in read_json(record, ["eaauvs/crawler1/truth"])]
    detached_at = next(t for t, attached in truth if attached < 1.0)
    events = [d for _, _, d in read_json(record) if "kind" in d and d.get("kind") == "danger.adhesion"]
    assert len(events) == 1 and events[0]["severity"] == "critical"  # latched: raised once
    latency = events[0]["t"] - detached_at
    assert -0.5 <= latency <= 0.5 + 0.25, latency  # the range grows as the wheels leave; one 2 Hz tick
    before = [d for _, _, d in read_json(record) if d.get("kind") == "danger.adhesion" and d["t"] < 2.5]
    assert not before  # attached and pulled but holding: no alarm
