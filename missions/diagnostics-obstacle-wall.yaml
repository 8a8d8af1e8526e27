# yaml-language-server: $schema=../docs/mission.schema.json
# The obstacle danger on a vehicle without a DVL: an OpenROV with its forward sonar enabled
# drives at 8 N of thrust towards a quay wall 12 m north of it, then backs off from 15.5 s. Without
# a velocity over ground, obstacle-from-sonar takes the closing speed from the slope of the
# echoes. danger.obstacle (warning, then critical) is raised as the wall comes within 10 s, then
# 4 s, of collision (or 5 m, then 1.5 m), and clears once the ROV has backed away.
name: diagnostics-obstacle-wall
description: An OpenROV drives towards a quay wall and backs off; the forward sonar raises and clears danger.obstacle.
vehicle:
  type: openrov
  name: rov1
  params:
    initial: {position: [0, 0, 3]}
    sensors: {sonar_forward: {enabled: true}}
environment:
  seed: 6
  obstacles:
    - {type: wall, start: [12, -20], end: [12, 20], top: 0, bottom: 15}
clock: {until: 30}
agents:
  - type: constant-commands
    params:
      commands: {thrust: 8.0, heave: 0.0, yaw: 0.0}
      steps:
        - {at: 15.5, commands: {thrust: -12.0}}
  - type: depth-from-pressure
  - type: ahrs
  - type: obstacle-from-sonar
  - type: diagnostic
success:
  - {name: stops short of the wall, truth: x, max: 11.0}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
