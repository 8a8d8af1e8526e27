# yaml-language-server: $schema=../docs/mission.schema.json
# MOOS-IvP's s1_alpha on our torpedo with its whole sensing and estimation chain: the IMU, the pressure
# sensor and the DVL, and the attitude, depth, velocity and navigation agents (alpha-equivalent.yaml is the
# side-by-side, navigating on an INS as alpha's helm does on its simulator's NAV_*). One vehicle surveys the
# waypoints (60, -40), (60, -160), (150, -160), (180, -100), (150, -40), then returns to (0, -20), with the
# decision agent (the helm) at 4 Hz and the autopilot at 20 Hz. MOOS's local grid is x east, y north,
# so its (x, y) is our [north, east] = [y, x].
#
# Differences, chosen: alpha runs 3 m/s on a 3-DOF kinematic simulator; our torpedo is Prestero's 6-DOF
# REMUS at 1.2 m/s (its 9 N of buoyancy, trimmed by the planes, caps it near 1.24 m/s), at 2 m depth, so
# the same path takes about 2.5 times as long in simulated time. The plant ticks at 20 Hz with one 50 ms
# RK4 step per tick (8.2 cm and 0.28 deg off the 5 ms trajectory after a 10 deg rudder step over 60 s:
# tests/test_performance_invariants.py), the IMU at 20 Hz, the DVL and the pressure sensor at 5 Hz
# and the navigation filter at 5 Hz on them: MOOS's uSimMarine publishes NAV_* at its AppTick of 4 Hz, and
# only the 4 Hz helm reads the position (the autopilot's depth, heading and speed come from the pressure
# sensor, the IMU and the DVL).
# Capture radius 5 m, as alpha's 'capture_radius = 5' (its slip radius 15 m is our along-track rule).
name: alpha-full-stack
description: MOOS-IvP's s1_alpha waypoint survey on the torpedo with IMU, pressure and DVL and their estimation, helm at 4 Hz, control at 20 Hz.
vehicle:
  type: torpedo
  name: alpha
  rate_hz: 20
  params:
    integration_step: 0.05
    sensors:
      imu: {rate_hz: 20}
      pressure: {rate_hz: 5}
      dvl: {rate_hz: 5}
      sonar: {enabled: false}
      sonar_forward: {enabled: false}
environment:
  seed: 1
  bottom_depth: 30
clock: {until: 1200, fast_hz: 20, slow_hz: 4, linger: 0}
agents:
  - type: depth-from-pressure
  - type: attitude-from-imu
  - type: velocity-from-dvl
  - type: navigation
    rate_hz: 5
  - type: torpedo-autopilot
plan:
  tasks:
    - name: survey
      behaviours:
        - {type: hold-depth, params: {depth: 2.0}}
        - {type: waypoints, params: {points: [[-40, 60], [-160, 60], [-160, 150], [-100, 180], [-40, 150]],
                                     speed: 1.2, capture_radius: 5, lookahead: 10}}
      until: {completed: [waypoints]}
    - name: return
      behaviours:
        - {type: hold-depth, params: {depth: 2.0}}
        - {type: go-to-waypoint, params: {point: [-20, 0], speed: 1.2, capture_radius: 5, lookahead: 10}}
      until: {completed: [go-to-waypoint]}
  always_needed: [depth, attitude, velocity, navigation]
success:
  - {name: the plan completes, event: plan.completed, min: 1, max: 1}
  - {name: every waypoint reached, event: behaviour.waypoint, min: 6, max: 6}
  - {name: ends at the return point (north), truth: x, min: -26, max: -14, final: true}
  - {name: ends at the return point (east), truth: y, min: -6, max: 6, final: true}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
