"""Faults injected from the mission file reach the bus as the plant publishes them."""

from __future__ import annotations

import pytest

from eaauvs._recording import read_json

from conftest import endpoint, run_cli


@pytest.mark.mission
def test_stuck_dropout_and_bias_faults_from_the_mission_file(write_mission, tmp_path):
    path = write_mission(f"""
        name: faults
        vehicle:
          type: openrov
          faults:
            - {{sensor: pressure, type: stuck, start: 5, end: 8}}
            - {{sensor: imu, type: dropout, start: 2, end: 3}}
            - {{sensor: pressure, type: bias, start: 10, end: 12, magnitude: 1000.0}}
        clock: {{until: 14}}
        network: {{listen: ['{endpoint()}']}}
        agents:
          - {{type: constant-commands, params: {{commands: {{heave: 4.0}}}}}}
        """)
    record = tmp_path / "f.mcap"
    proc = run_cli("run", str(path), "--record", str(record), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    pressure = [(d["t"], d["pressure"]) for _, _, d in read_json(record, ["eaauvs/auv1/sensor/pressure"])]
    truth = {round(d["t"], 6): d["eta"][2] for _, _, d in read_json(record, ["eaauvs/auv1/truth"])}
    stuck = [p for t, p in pressure if 5.0 <= t < 8.0]
    assert len(stuck) == 30 and len(set(stuck)) == 1  # the last good sample, repeated
    moving = [p for t, p in pressure if 8.0 <= t < 10.0]
    assert len(set(moving)) == len(moving)  # real noise and a diving vehicle: never the same twice
    # the bias shows as 1000 Pa (about 0.1 m) over what the depth implies
    rho_g = 1026.9 * 9.81
    for t, p in pressure:
        if round(t, 6) in truth and 6.0 < t < 14.0 and not 8.0 <= t < 10.0:
            expected = 101_325.0 + rho_g * truth[round(t, 6)] + (1000.0 if 10.0 <= t < 12.0 else 0.0)
            if not 5.0 <= t < 8.0:
                assert abs(p - expected) < 150.0, (t, p, expected)
    imu_t = [d["t"] for _, _, d in read_json(record, ["eaauvs/auv1/sensor/imu"])]
    assert not any(2.0 <= t < 3.0 for t in imu_t) and any(t >= 3.0 for t in imu_t)


def test_a_fault_on_a_sensor_the_vehicle_lacks_is_refused_before_anything_starts(write_mission):
    path = write_mission("""
        name: faults
        vehicle:
          type: openrov
          params: {sensors: {sonar: {rate_hz: 5}}}
          faults:
            - {sensor: encoders, type: stuck, start: 5}
        """)
    proc = run_cli("validate", str(path))
    assert proc.returncode == 2
    lines = proc.stderr.splitlines()
    assert any(":4:" in l and "vehicle.params.sensors.sonar: no sensor 'sonar'; this vehicle has:" in l for l in lines)
    assert any(":6:" in l and "vehicle.faults[0].sensor: no sensor 'encoders'" in l for l in lines)
