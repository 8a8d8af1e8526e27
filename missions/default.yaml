# yaml-language-server: $schema=../docs/mission.schema.json
# The default mission: one process, simulated clock, a Zenoh peer on loopback.
# A simple vehicle dives to 5 m and holds a heading of 90 deg (east).
name: default
description: Dive to 5 m and hold heading east on the simple 4-DOF plant.
vehicle:
  type: simple
  name: auv1
  params:
    initial_heading_deg: 0
environment:
  seed: 1
clock:
  mode: simulated
  until: 60
agents:
  - type: depth-from-pressure
  - type: heading-from-compass
  - type: depth-hold
    params: {target: 5.0}
  - type: heading-hold
    params: {heading_deg: 90, thrust: 10}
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
  listen: [tcp/127.0.0.1:7447]
