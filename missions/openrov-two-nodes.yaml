# yaml-language-server: $schema=../docs/mission.schema.json
# A mission in two processes (docs/distributed.md): the OpenROV dives to 2 m and holds its
# station, with the plant, perception and the autopilot on the vehicle's computer ('vehicle') and the
# diagnostic and decision agents on a laptop on deck ('deck'). The agents are the same code wherever
# they run; they meet on the bus, over Zenoh between the nodes.
#
#   eaauvs run missions/openrov-two-nodes.yaml                          one process, simulated clock
#   eaauvs run missions/openrov-two-nodes.yaml --processes --realtime   two processes, wall clock
#   eaauvs node missions/openrov-two-nodes.yaml --name vehicle --realtime --listen tcp/0.0.0.0:7447 ...
#
# Short on purpose (30 s), so that it is quick on the wall clock too.
name: openrov-two-nodes
description: The OpenROV holds station at 2 m; the plant and fast loop on the vehicle, decision and diagnostic on deck.
vehicle:
  type: openrov
  name: rov1
  params:
    thruster_inputs: true
    initial: {position: [0.0, 0.0, 0.075]}
    sensors: {dvl: {enabled: true}}
environment:
  seed: 4
  current: {speed: 0.05, direction_deg: 45}
  bottom_depth: 20
clock: {until: 30, linger: 1}
agents:
  - type: depth-from-pressure
  - type: ahrs
  - type: velocity-from-dvl
  - type: navigation
  - type: rov-autopilot
  - type: diagnostic
plan:
  tasks:
    - name: hold-station
      behaviours:
        - {type: station-keep, params: {position: [0.0, 0.0], depth: 2.0}}
      until: {time: 20}
  always_needed: [depth, attitude, heading, velocity, navigation]
nodes:
  vehicle: [rov1, depth-from-pressure, ahrs, velocity-from-dvl, navigation, rov-autopilot]
  deck: [diagnostic, decision]
success:
  - {name: the plan completes, event: plan.completed, min: 1}
  - {name: holds 2 m, truth: z, min: 1.7, max: 2.3, from: 12}
  - {name: within 1 m north, truth: x, min: -1.0, max: 1.0, from: 12}
  - {name: within 1 m east, truth: y, min: -1.0, max: 1.0, from: 12}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
