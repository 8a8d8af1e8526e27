# yaml-language-server: $schema=../docs/mission.schema.json
# The default mission: one process, simulated clock, a Zenoh peer on loopback.
# An OpenROV dives to 5 m and holds a heading of 90 deg (east) in a light current.
name: default
description: Dive to 5 m and hold heading east on the OpenROV.
vehicle:
  type: openrov
  name: rov1
environment:
  seed: 1
  current: {speed: 0.05, direction_deg: 30}
clock:
  mode: simulated
  until: 60
agents:
  - type: depth-from-pressure
  - type: heading-from-imu
  - type: depth-hold
    params: {target: 5.0}
  - type: heading-hold
    params: {heading_deg: 90, thrust: 4.0, kp: 0.6, kd: 0.5, limit: 1.2}
success:
  - name: holds 5 m depth
    truth: z
    min: 4.7
    max: 5.3
    from: 30
  - name: perceived depth agrees
    rep: depth
    field: depth
    min: 4.6
    max: 5.4
    from: 30
  - name: holds heading east
    truth: psi
    min: 1.47
    max: 1.67
    from: 30
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
