"""Faults that act where they say, and faults that would do nothing refused before anything starts.

A bias on one channel of the IMU moves that channel only; an echo sounder never reports a range beyond
its gate, noise included; a fault on a disabled sensor, a ``dark`` fault on a pressure sensor, a channel
that the sensor lacks, or a bias of zero is a positioned sentence from ``eaauvs validate``, exit 2.
"""

from __future__ import annotations

import numpy as np
import pytest

from eaauvs._environment import Environment
from eaauvs._rigid_body import RigidBody, initial_state
from eaauvs._sensor import build_sensors
from vehicles.sensors.imu import Imu
from vehicles.sensors.sonar import Sonar, SonarParams

from eaauvs._recording import read_json

from conftest import Fault, endpoint, run_cli

BODY = RigidBody(50.0, (0.0, 0.0, 0.02), np.diag((1.0, 5.0, 5.0)), np.diag((5.0, 40.0, 40.0, 0.5, 5.0, 5.0)))


def run(sensor, faults, env, n=400, dt=0.05, position=(0.0, 0.0, 5.0), euler=(0.0, 0.1, 0.7)):
    s = build_sensors([sensor], {}, list(faults), np.random.default_rng(3))[0]
    out = []
    for k in range(n):
        st = BODY.state(k * dt, initial_state(position, euler, (0.5, 0.0, 0.0, 0.0, 0.0, 0.02)), env, {})
        out.append(s.sample(st, env))
    return out


@pytest.mark.parametrize("channel, field, index", [("angular_rate[2]", "angular_rate", 2),
                                                   ("attitude[2]", "attitude", 2),
                                                   ("specific_force[0]", "specific_force", 0)])
def test_a_bias_on_one_imu_channel_moves_that_channel_alone(channel, field, index):
    env = Environment()
    clean = run(Imu(), [], env)
    biased = run(Imu(), [Fault("imu", "bias", 5.0, None, 0.02, channel)], env)
    for a, b in zip(clean, biased):
        for name in ("attitude", "angular_rate", "specific_force"):
            va, vb = getattr(a, name), getattr(b, name)
            for i in range(3):
                expected = va[i] + (0.02 if (b.t >= 5.0 and (name, i) == (field, index)) else 0.0)
                assert vb[i] == pytest.approx(expected, abs=1e-12), (b.t, name, i)


def test_a_bias_without_a_channel_still_moves_every_channel():
    env = Environment()
    clean, biased = run(Imu(), [], env, n=40), run(Imu(), [Fault("imu", "bias", 0.0, None, 0.01)], env, n=40)
    for a, b in zip(clean, biased):
        assert np.allclose(np.subtract(b.angular_rate, a.angular_rate), 0.01)
        assert np.allclose(np.subtract(b.attitude, a.attitude), 0.01)


def test_an_altimeter_at_the_edge_of_its_range_never_reports_beyond_it():
    """30 m gate, true altitude 29.9 m, 0.5 % noise (0.15 m): a third of the echoes would read beyond 30 m."""
    env = Environment(bottom_depth=35.0)
    p = SonarParams(max_range_m=30.0, dropout_probability=0.0)
    ranges = [m.range for m in run(Sonar(p), [], env, n=2000, position=(0.0, 0.0, 5.1), euler=(0.0, 0.0, 0.0))]
    seen = [r for r in ranges if r is not None]
    assert max(seen) <= 30.0
    assert 0.2 < 1 - len(seen) / len(ranges) < 0.5  # the lost fraction: P(29.9 + N(0, 0.1495) > 30) = 0.25
    assert abs(np.mean(seen) - 29.9) < 0.1


MISSION = """\
name: faults
vehicle:
  type: torpedo
  faults:
{faults}
clock: {{until: 10}}
"""


@pytest.mark.parametrize("fault, field, words", [
    ("{sensor: ins, type: bias, start: 1, magnitude: 0.1}", "vehicle.faults[0].sensor",
     "the sensor 'ins' is disabled on this vehicle, so the fault would do nothing; enable it with "
     "vehicle.params.sensors.ins.enabled: true"),
    ("{sensor: pressure, type: dark, start: 1}", "vehicle.faults[0].type",
     "a 'dark' fault applies to a camera's lights, not to the 'pressure' sensor"),
    ("{sensor: imu, type: stuck, start: 1, channel: 'attitude[2]'}", "vehicle.faults[0]",
     "a stuck fault acts on the whole sample; only bias, drift, spike and noise_burst take a 'channel'"),
    ("{sensor: pressure, type: bias, start: 1}", "vehicle.faults[0]", "a bias of magnitude 0 does nothing"),
    ("{sensor: imu, type: bias, start: 1, magnitude: 0.02, channel: gyro}", "vehicle.faults[0].channel",
     "the 'imu' sensor has no value field 'gyro'; its fields: attitude, angular_rate, specific_force"),
    ("{sensor: pressure, type: drift, start: 1, magnitude: 5, channel: 'pressure[1]'}", "vehicle.faults[0].channel",
     "'pressure' of the 'pressure' sensor is a single value; name it without an index"),
    ("{sensor: imu, type: bias, start: 1, magnitude: 0.02, channel: 'angular_rate[3]'}",
     "vehicle.faults[0].channel", "has 3 elements, indexed 0 to 2; got 3"),
])
def test_a_fault_that_would_do_nothing_is_refused_with_its_place(tmp_path, fault, field, words):
    path = tmp_path / "faults.yaml"
    path.write_text(MISSION.format(faults=f"    - {fault}"))
    proc = run_cli("validate", str(path))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    line = next(ln for ln in proc.stderr.splitlines() if ln.startswith(f"{path}:"))
    assert f": {field}: " in line and words in line, line
    assert line.split(":")[1] == "5"  # the fault's line in the file


@pytest.mark.mission
def test_a_channel_fault_validates_and_runs(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text(MISSION.format(faults="    - {sensor: imu, type: bias, start: 1, magnitude: 0.02, "
                                          "channel: 'angular_rate[2]'}"))
    proc = run_cli("validate", str(path))
    assert proc.returncode == 0, proc.stderr
    record = tmp_path / "ok.mcap"
    proc = run_cli("run", str(path), "--until", "3", "--listen", endpoint(), "--record", str(record), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    imu = [d for topic, _, d in read_json(record) if topic == "eaauvs/auv1/sensor/imu"]
    before = [d["angular_rate"][2] for d in imu if d["t"] < 1.0]
    after = [d["angular_rate"][2] for d in imu if d["t"] >= 1.0]
    # at rest the yaw rate reads the gyro's own bias and noise; the fault adds 0.02 rad/s on that channel alone
    assert np.mean(after) - np.mean(before) == pytest.approx(0.02, abs=0.003)


@pytest.mark.mission
def test_an_enormous_spike_is_reported_in_a_short_sentence(tmp_path):
    path = tmp_path / "spike.yaml"
    path.write_text(MISSION.format(faults="    - {sensor: pressure, type: spike, start: 4, magnitude: 1.0e+300}")
                    + "agents:\n  - {type: depth-from-pressure}\n  - {type: diagnostic}\n")
    record = tmp_path / "spike.mcap"
    proc = run_cli("run", str(path), "--until", "6", "--listen", endpoint(), "--record", str(record), "--no-progress")
    assert proc.returncode in (0, 1) and "Traceback" not in proc.stderr, proc.stderr
    events = [d for topic, _, d in read_json(record) if "/event/" in topic]
    spikes = [e for e in events if e["kind"] == "sensor.spike"]
    assert spikes, sorted({e["kind"] for e in events})
    assert all(len(e["text"]) < 120 for e in events), max((e["text"] for e in events), key=len)
    assert "e+" in spikes[0]["text"]


@pytest.mark.mission
def test_a_stuck_altimeter_is_blamed_on_the_altimeter_not_the_forward_sonar(tmp_path):
    """The altimeter ``sonar`` and the obstacle sonar ``sonar_forward`` send the same sample model; the
    diagnostic agent tells them apart by their keys."""
    path = tmp_path / "sonar.yaml"
    path.write_text(MISSION.format(faults="    - {sensor: sonar, type: stuck, start: 6}").replace(
        "  type: torpedo\n", "  type: torpedo\n  params: {initial: {position: [0, 0, 10]}}\n")
        + "environment: {bottom_depth: 25}\n"
        + "agents:\n  - {type: altitude-from-sonar}\n  - {type: obstacle-from-sonar}\n  - {type: diagnostic}\n")
    record = tmp_path / "sonar.mcap"
    proc = run_cli("run", str(path), "--until", "10", "--listen", endpoint(), "--record", str(record), "--no-progress")
    assert proc.returncode in (0, 1) and "Traceback" not in proc.stderr, proc.stderr
    stuck = [d for topic, _, d in read_json(record) if "/event/" in topic and d["kind"] == "sensor.stuck"]
    assert stuck and all("sonar_forward" not in e["text"] for e in stuck), [e["text"] for e in stuck]
    assert any(e["text"].startswith("sensor sonar") for e in stuck), [e["text"] for e in stuck]
