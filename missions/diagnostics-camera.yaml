# yaml-language-server: $schema=../docs/mission.schema.json
# Acceptance of the diagnostic agent on the Searazor's hull camera: the crawler climbs a
# vertical plate filming it at 10 Hz, and its lamps fail from 8 to 12 s (the camera's dark
# fault). Bound: camera.dark raised and hull_edges invalidated within 1 s; hull_edges trusted
# again 5 s after the light is back. The check reads the brightness of hull_edges (camera-edges);
# tests/test_diagnostic.py also runs this file without camera-edges, where the check falls back
# to the raw frames.
name: diagnostics-camera
description: The Searazor's lamps fail for 4 s while it climbs; the camera is found dark and trusted again.
vehicle:
  type: searazor
  name: crawler1
  params:
    initial: {position: [2.0, 0.0, 6.0]}
    thrust: 0.0
  faults:
    - {sensor: camera, type: dark, start: 8, end: 12}
environment:
  seed: 5
  hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
clock: {until: 25}
agents:
  - type: constant-commands
    params:
      commands: {wheel_left_torque_nm: 0.0, wheel_right_torque_nm: 0.0, thruster_angle_rad: 0.0}
      steps:
        - {at: 2, commands: {wheel_left_torque_nm: 0.2, wheel_right_torque_nm: 0.2}}
  - type: depth-from-pressure
  - type: ahrs
  - type: wheel-odometry
  - type: camera-edges
  - type: diagnostic
success:
  - {name: stays attached to the hull, truth: state.attached, min: 1.0, max: 1.0}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
