# yaml-language-server: $schema=../docs/mission.schema.json
# The torpedo (REMUS 100 class, Prestero 2001) at 1500 rpm with 10 deg of rudder, open loop:
# it settles on a steady turning circle. A check of the plant on the bus, sensors included.
name: torpedo-turn
description: Open-loop turning circle of the torpedo at 1500 rpm and 10 deg rudder.
vehicle:
  type: torpedo
  name: auv1
  params:
    initial: {position: [0, 0, 10]}
    buoyancy: null                 # trimmed neutral for the open-loop run (the real REMUS is 9 N light)
environment:
  seed: 3
  bottom_depth: 40
clock: {until: 120}
agents:
  - type: constant-commands
    params:
      commands: {n_rpm: 1500, rudder_rad: 0.0}
      steps:
        - {at: 20, commands: {rudder_rad: 0.1745}}
success:
  - {name: surge near its steady 1.50 m/s before the turn, truth: u, min: 1.44, max: 1.52, from: 18, to: 20}
  - {name: steady turning speed, truth: u, min: 1.28, max: 1.32, from: 80}
  - {name: steady yaw rate in the turn (to port), truth: r, min: -0.17, max: -0.15, from: 80}
