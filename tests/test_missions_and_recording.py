"""Missions end to end through the CLI: every shipped mission, determinism, recording, signals."""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import pytest

from eaauvs._recording import iter_messages, read_json, summarize

from conftest import MISSIONS, REPO, endpoint, run_cli

pytestmark = pytest.mark.mission


@pytest.mark.parametrize("path", sorted(MISSIONS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_mission_succeeds(path, shipped_run):
    result, record = shipped_run(path.stem)
    assert result["status"] == "succeeded" and all(c["passed"] for c in result["criteria"]), result
    assert summarize(record).message_count == result["recorded"] > 0


def test_same_seed_same_recording_byte_for_byte(tmp_path):
    files = []
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        files.append(tmp_path / f"{name}.mcap")
        proc = run_cli("run", "missions/default.yaml", "--seed", seed, "--listen", endpoint(),
                       "--record", str(files[-1]), "--no-progress")
        assert proc.returncode == 0, proc.stderr
    seqs = [[(m.topic, m.log_time_ns, m.data) for m in iter_messages(f)] for f in files]
    assert len(seqs[0]) > 1000
    assert seqs[0] == seqs[1]
    assert files[0].read_bytes() == files[1].read_bytes()
    assert seqs[0] != seqs[2]  # the seed matters: sensor noise differs


def test_recording_holds_everything_published(tmp_path):
    record = tmp_path / "r.mcap"
    proc = run_cli("run", "missions/default.yaml", "--until", "40", "--listen", endpoint(), "--record", str(record),
                   "--json", "--no-progress")
    assert proc.returncode == 0
    summary = summarize(record)
    result = json.loads(proc.stdout)
    assert summary.complete and summary.message_count == result["recorded"]
    counts = {c.topic: c.count for c in summary.channels}
    # 100 Hz plant, sensors and truth at 10 Hz over [0, 40] s inclusive: 401 each; health at 1 Hz
    assert counts["eaauvs/rov1/sensor/pressure"] == 401 and counts["eaauvs/rov1/truth"] == 401
    assert counts["eaauvs/rov1/health/depth-hold"] == 40
    # the safe state is the last thing the depth controller said
    heave = [d for topic, _, d in read_json(record, ["eaauvs/rov1/actuator/heave"])]
    assert heave[-1]["value"] == 0.0 and heave[-1]["t"] == 40.0
    ns = [t for _, t, _ in read_json(record)]
    assert ns == sorted(ns) and ns[-1] == 40_000_000_000  # simulated time, in nanoseconds
    proc = run_cli("inspect", str(record))
    assert proc.returncode == 0 and "eaauvs/rov1/truth" in proc.stdout and "401" in proc.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_mission_safely_with_the_recording_flushed(sig, tmp_path):
    record = tmp_path / "sig.mcap"
    ep = endpoint()
    proc = subprocess.Popen([sys.executable, "-m", "eaauvs", "run", "missions/default.yaml", "--realtime",
                             "--until", "600", "--listen", ep, "--record", str(record), "--no-progress"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "started" in proc.stderr.readline()
        # every agent has finished setup: its liveliness token is visible to any Zenoh client
        import zenoh  # noqa: PLC0415 - a raw Zenoh client, as any console would be

        cfg = zenoh.Config()
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("connect/endpoints", json.dumps([ep]))
        session = zenoh.open(cfg)
        try:
            replies = session.liveliness().get("eaauvs/rov1/alive/**")
            alive = sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)
        finally:
            session.close()
        assert "eaauvs/rov1/alive/depth-hold" in alive
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=10)  # the signal, not the mission's end, ends it
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, err
    assert "ABORTED" in out and f"interrupted by {sig.name}" in out and "Traceback" not in err
    summary = summarize(record)
    assert summary.complete and summary.message_count > 0
    heave = [d for _, _, d in read_json(record, ["eaauvs/rov1/actuator/heave"])]
    assert heave[-1]["value"] == 0.0
