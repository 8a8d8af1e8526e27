# yaml-language-server: $schema=../docs/mission.schema.json
# Fossen's REMUS 100 at 1525 rpm with 10 deg of rudder from rest, open loop: the reference
# turning circle of his Python Vehicle Simulator (steady yaw rate 0.10286 rad/s, diameter ~49.1 m).
name: remus100-turn
description: The reference turning circle of Fossen's REMUS 100, on the bus with its sensors.
vehicle:
  type: remus100
  name: remus1
  params:
    initial: {position: [0, 0, 20]}
environment:
  seed: 2
  bottom_depth: 60
clock: {until: 200}
agents:
  - type: constant-commands
    params:
      commands: {n_rpm: 1525, rudder_rad: 0.17453292519943295, stern_plane_rad: 0.0}
success:
  - {name: steady yaw rate 0.10286 rad/s, truth: r, min: 0.1023, max: 0.1034, from: 150}
  - {name: steady speed in the turn 2.528 m/s, truth: u, min: 2.50, max: 2.56, from: 150}
