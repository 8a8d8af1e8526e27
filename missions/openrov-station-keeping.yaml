# yaml-language-server: $schema=../docs/mission.schema.json
# OpenROV station keeping: the ROV dives to 5 m and holds its position over a point in a current
# that varies from 0.05 to 0.25 m/s with a 120 s period (towards 45 deg), for five minutes. Its small DVL
# (bottom lock in 20 m of water) and the IMU feed the navigation filter; the station-keep behaviour
# proposes north, east and depth, and the rov-autopilot's position mode holds them with the three
# thrusters it allocates itself (no sway thruster: it points into the drift and surges).
#
# Chosen: the current's mean 0.15 m/s and swing 0.1 m/s (a tidal harbour's range, within the 0.6 m/s a
# 9 N OpenROV can stem). It starts at rest at the surface, which for the neutral ROV is awash: its 15 cm
# frame just under, the centre at z = 0.075 m (at z = 0 half of it would be out of the water and it would
# drop in).
#
# Measured (truth, from 40 s) with the rov-autopilot's weathervaning hold: horizontal error max 0.13 m,
# RMS 0.06 m, settled nose into the current (heading -135 deg); depth within [4.999, 5.034] m. (The
# re-aligning hold law before it: max 3.1 m, RMS 1.6 m, depth [4.876, 5.26] m.) Bounds: 0.5 m on north
# and east, 0.1 m on depth, about four and three times what it holds.
name: openrov-station-keeping
description: The OpenROV holds position and depth in a varying current.
vehicle:
  type: openrov
  name: rov1
  params:
    thruster_inputs: true
    initial: {position: [0.0, 0.0, 0.075]}
    sensors: {dvl: {enabled: true}}
environment:
  seed: 4
  current: {speed: 0.15, direction_deg: 45, variation_amplitude: 0.1, variation_period: 120}
  bottom_depth: 20
clock: {until: 400}
agents:
  - type: depth-from-pressure
  - type: ahrs
  - type: velocity-from-dvl
  - type: navigation
  - type: diagnostic
  - type: rov-autopilot
plan:
  tasks:
    - name: hold-station
      behaviours:
        - {type: station-keep, params: {position: [0.0, 0.0], depth: 5.0}}
      until: {time: 300}
  always_needed: [depth, attitude, heading, velocity, navigation]
success:
  - {name: the plan completes, event: plan.completed, min: 1}
  - {name: holds 5 m, truth: z, min: 4.9, max: 5.1, from: 40}
  - {name: within 0.5 m north, truth: x, min: -0.5, max: 0.5, from: 40}
  - {name: within 0.5 m east, truth: y, min: -0.5, max: 0.5, from: 40}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
