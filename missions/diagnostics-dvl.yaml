# yaml-language-server: $schema=../docs/mission.schema.json
# Acceptance of the diagnostic agent on the DVL of the torpedo over a 95 m bottom: the DVL
# drops out from 8 to 10 s (bound: its timeout, 5 periods = 1 s, + one slow-loop period);
# then the torpedo climbs from 20 m, its altitude passes the DVL's 80 m range at 15 m depth and
# the lock is lost (bound: lock_persist 0.5 s + one slow-loop period + two DVL periods);
# it dives back and the lock returns, the velocity being trusted again only 5 s later.
name: diagnostics-dvl
description: DVL dropout, then bottom-lock loss and recovery as the torpedo climbs out of range and back.
vehicle:
  type: torpedo
  name: auv1
  rate_hz: 20
  params:
    initial: {position: [0, 0, 20]}
    buoyancy: null
    sensors: {imu: {rate_hz: 20}}
  faults:
    - {sensor: dvl, type: dropout, start: 8, end: 10}
environment:
  seed: 3
  bottom_depth: 95
clock: {until: 90, fast_hz: 20}
agents:
  - type: constant-commands
    params:
      commands: {n_rpm: 1500, rudder_rad: 0.0, stern_plane_rad: 0.0}
      steps:
        - {at: 15, commands: {stern_plane_rad: -0.08}}
        - {at: 35, commands: {stern_plane_rad: 0.0}}
        - {at: 45, commands: {stern_plane_rad: 0.08}}
        - {at: 62, commands: {stern_plane_rad: 0.0}}
  - type: depth-from-pressure
  - type: ahrs
  - type: velocity-from-dvl
  - type: diagnostic
success:
  - {name: stays submerged, truth: z, min: 1.0, max: 25.0}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
