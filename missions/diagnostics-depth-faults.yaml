# yaml-language-server: $schema=../docs/mission.schema.json
# Acceptance of the diagnostic agent on the OpenROV holding 5 m and heading east, one pressure
# fault after another once it holds its depth, each followed by time to recover:
#   40-50 s  the pressure sensor is stuck (bound: detected and depth invalidated within 2 s);
#   70-75 s  it drops out (bound: its timeout, 5 periods = 0.5 s, + one slow-loop period);
#   100 s    one +20 m spike (201 kPa at about 1025 kg/m^3): rejected, no invalidation, no warning;
#   120-123 s the IMU drops out (timeout 5 x 20 ms, floored at 0.25 s, + one slow-loop period).
# After each, the representation is restored only once the fault has been absent for the
# persistence window (5 s). tests/test_diagnostic.py measures every latency from the recording.
name: diagnostics-depth-faults
description: Stuck, dropout and spike of the pressure sensor and an IMU dropout on the OpenROV.
vehicle:
  type: openrov
  name: rov1
  faults:
    - {sensor: pressure, type: stuck, start: 40, end: 50}
    - {sensor: pressure, type: dropout, start: 70, end: 75}
    - {sensor: pressure, type: spike, start: 100, end: 101, magnitude: 201000}
    - {sensor: imu, type: dropout, start: 120, end: 123}
environment:
  seed: 1
  current: {speed: 0.05, direction_deg: 30}
clock: {until: 135}
agents:
  - type: depth-from-pressure
  - type: ahrs
  - type: depth-hold
    params: {target: 5.0}
  - type: heading-hold
    params: {heading_deg: 90, thrust: 4.0, kp: 0.6, kd: 0.5, limit: 1.2}
  - type: diagnostic
success:
  - {name: holds 5 m before the faults, truth: z, min: 4.7, max: 5.3, from: 30, to: 40}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
