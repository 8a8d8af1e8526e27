# yaml-language-server: $schema=../docs/mission.schema.json
# Acceptance of the diagnostic agent: a slow drift of the depth sensor, caught by the residual
# between the depth rate and the DVL's heave projected into NED with the attitude (a drift
# passes every single-step gate). The torpedo dives, turns and climbs open loop, so the
# residual is tested while the depth changes. At 20 s one +20 m pressure spike must be rejected
# without tripping the drift check; from 40 s the pressure drifts by 201.5 Pa/s, 0.02 m/s at
# 1027 kg/m^3 (bound: detected and depth invalidated within 60 s).
name: diagnostics-drift
description: A 0.02 m/s depth drift caught against the DVL, after a rejected spike, on the torpedo.
vehicle:
  type: torpedo
  name: auv1
  rate_hz: 20
  params:
    initial: {position: [0, 0, 12]}
    buoyancy: null
    sensors: {imu: {rate_hz: 20}}
  faults:
    - {sensor: pressure, type: spike, start: 20, end: 21, magnitude: 201500}
    - {sensor: pressure, type: drift, start: 40, magnitude: 201.5}
environment:
  seed: 4
  bottom_depth: 30
clock: {until: 110, fast_hz: 20}
agents:
  - type: constant-commands
    params:
      commands: {n_rpm: 1500, rudder_rad: 0.0, stern_plane_rad: 0.0}
      steps:
        - {at: 5, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 25, commands: {stern_plane_rad: 0.0}}
        - {at: 45, commands: {rudder_rad: -0.15}}
        - {at: 61, commands: {stern_plane_rad: -0.06}}
        - {at: 86, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
  - type: depth-from-pressure
  - type: ahrs
  - type: velocity-from-dvl
  - type: diagnostic
success:
  - {name: stays off the bottom, truth: z, min: 3.0, max: 28.0}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
