# yaml-language-server: $schema=../docs/mission.schema.json
# Acceptance of the obstacle danger: the torpedo cruises north at 10 m, 1.5 m/s, towards a
# mooring float (a 2 m sphere centred 50 m ahead at its depth, 1 m to starboard of its track). Its forward sonar (sonar_forward,
# 0.3-50 m, 6 deg beam, 10 Hz) sees the float from about 11 s. At 15 s a fish crosses the beam: one
# echo 38 m short of the float's (the sonar's spike fault). danger.obstacle (warning) is raised when
# the time to collision falls below 10 s, and critical below 4 s; at 35 s the rudder turns the
# torpedo to port, the float leaves the beam and the danger clears 2 s after the last echo.
# Bound (tests/test_diagnostic_obstacle.py): obstacle_persist 0.5 s + one slow-loop period 0.5 s
# + one ping 0.1 s after the true time to collision crosses a threshold; nothing for the fish.
name: diagnostics-obstacle
description: The torpedo approaches a mooring float; danger.obstacle is raised, escalated and cleared.
vehicle:
  type: torpedo
  name: auv1
  rate_hz: 20
  params:
    initial: {position: [0, 0, 10]}
    buoyancy: null                 # trimmed neutral for the open-loop run
    sensors: {imu: {rate_hz: 20}}
  faults:
    - {sensor: sonar_forward, type: spike, start: 15.0, end: 15.05, magnitude: -25.0}
environment:
  seed: 4
  bottom_depth: 40
  obstacles:
    - {type: sphere, center: [50, 1, 10], radius: 2}
clock: {until: 50, fast_hz: 20}
agents:
  - type: constant-commands
    params:
      commands: {n_rpm: 1500, rudder_rad: 0.0, stern_plane_rad: 0.0}
      steps:
        - {at: 35.0, commands: {rudder_rad: 0.2617993877991494}}   # 15 deg, the fins' limit
  - type: depth-from-pressure
  - type: ahrs
  - type: velocity-from-dvl
  - type: obstacle-from-sonar
  - type: diagnostic
success:
  - {name: turns away to port, truth: psi, min: -3.2, max: 0.05}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
