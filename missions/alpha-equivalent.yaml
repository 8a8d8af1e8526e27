# yaml-language-server: $schema=../docs/mission.schema.json
# MOOS-IvP's s1_alpha, on our torpedo, side by side with MOOS-IvP: one vehicle surveys the waypoints
# (60, -40), (60, -160), (150, -160), (180, -100), (150, -40), then returns to (0, -20), with the
# decision agent (the helm) at 4 Hz and the autopilot at 20 Hz. MOOS's local grid is x east, y north,
# so its (x, y) is our [north, east] = [y, x].
#
# The same information structure as alpha's: there the simulator hands the helm and pMarinePID its
# navigation (NAV_X, NAV_Y, NAV_HEADING, NAV_SPEED, NAV_DEPTH); here the torpedo navigates, as survey AUVs
# do, on a DVL- and depth-aided INS (vehicles/sensors/ins.py: one solution a sample, with its noise and its
# drifting position) whose solution navigation-from-ins turns into the one 'navigation' representation that
# the helm's behaviours and the autopilot read. alpha-full-stack.yaml is the same mission on the IMU,
# pressure sensor and DVL with our attitude, depth, velocity and navigation agents.
#
# Differences, chosen: alpha runs 3 m/s on a 3-DOF kinematic simulator; our torpedo is Prestero's 6-DOF
# REMUS at 1.2 m/s (its 9 N of buoyancy, trimmed by the planes, caps it near 1.24 m/s), at 2 m depth, so
# the same path takes about 2.5 times as long in simulated time. The plant ticks at 20 Hz with one 50 ms
# RK4 step per tick (8.2 cm and 0.28 deg off the 5 ms trajectory after a 10 deg rudder step over 60 s:
# tests/test_performance_invariants.py); the INS gives its solution at 10 Hz, which the autopilot holds
# between samples (alpha's simulator publishes NAV_* at its 4 Hz AppTick, which pMarinePID holds at 20 Hz).
# hold-depth weighs the navigation solution's depth (the INS is depth-aided) in place of a pressure
# sensor's. The truth is logged at 4 Hz, alpha's AppTick.
# Capture radius 5 m, as alpha's 'capture_radius = 5' (its slip radius 15 m is our along-track rule).
name: alpha-equivalent
description: MOOS-IvP's s1_alpha waypoint survey on the torpedo navigating on its INS, helm at 4 Hz, control at 20 Hz.
vehicle:
  type: torpedo
  name: alpha
  rate_hz: 20
  params:
    integration_step: 0.05
    truth_hz: 4
    sensors:
      imu: {enabled: false}
      pressure: {enabled: false}
      dvl: {enabled: false}
      sonar: {enabled: false}
      sonar_forward: {enabled: false}
      ins: {enabled: true, rate_hz: 10}
environment:
  seed: 1
  bottom_depth: 30
clock: {until: 1200, fast_hz: 20, slow_hz: 4, linger: 0}
agents:
  - type: navigation-from-ins
  - type: torpedo-autopilot
plan:
  tasks:
    - name: survey
      behaviours:
        - {type: hold-depth, weights: {depth: 0.0, navigation: 1.0}, params: {depth: 2.0}}
        - {type: waypoints, params: {points: [[-40, 60], [-160, 60], [-160, 150], [-100, 180], [-40, 150]],
                                     speed: 1.2, capture_radius: 5, lookahead: 10}}
      until: {completed: [waypoints]}
    - name: return
      behaviours:
        - {type: hold-depth, weights: {depth: 0.0, navigation: 1.0}, params: {depth: 2.0}}
        - {type: go-to-waypoint, params: {point: [-20, 0], speed: 1.2, capture_radius: 5, lookahead: 10}}
      until: {completed: [go-to-waypoint]}
  always_needed: [navigation]
success:
  - {name: the plan completes, event: plan.completed, min: 1, max: 1}
  - {name: every waypoint reached, event: behaviour.waypoint, min: 6, max: 6}
  - {name: ends at the return point (north), truth: x, min: -26, max: -14, final: true}
  - {name: ends at the return point (east), truth: y, min: -6, max: 6, final: true}
  - {name: holds its depth within 0.5 m once down, truth: z, min: 1.5, max: 2.5, from: 60}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
