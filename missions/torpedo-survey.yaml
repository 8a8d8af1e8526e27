# yaml-language-server: $schema=../docs/mission.schema.json
# Torpedo survey: the torpedo dives to 10 m and runs a lawnmower survey of a 150 m x 60 m box
# (four lanes 20 m apart) in a 0.2 m/s current, in 40 m of water so the DVL keeps bottom lock. At 240 s
# its pressure sensor sticks. The diagnostic agent finds the depth stuck and invalidates it; the
# decision agent re-plans on that event (contingency 'depth-sensor-lost', on any fault of the depth) and
# surfaces on the remaining estimate: the navigation filter's depth, dead-reckoned from the DVL's heave once the
# pressure depth is invalid. The mission ends when the vehicle is at the surface.
#
# The safety envelope runs beside it, independent of the decision agent: a 30 m depth limit, the survey
# region with a margin, a leak, and a 20 min mission-time limit. Its hold and surface keep way on at the
# torpedo's own 1.0 m/s, with no station (the torpedo's safety_defaults, vehicles/torpedo.py).
#
# Chosen: 1.2 m/s (Prestero's hull is 9 N positively buoyant: holding depth it flies nose down with the
# planes near -8 deg, whose drag caps it near 1.24 m/s at full rpm); the current across the lanes
# (towards 90 deg) so the line-of-sight guidance has to crab; the fault at 240 s, on the second lane.
name: torpedo-survey
description: Lawnmower survey at 10 m in a current; the depth sensor sticks mid-mission, is caught, and the torpedo surfaces on its navigation estimate.
vehicle:
  type: torpedo
  name: auv1
  # Rates (for the 100x real-time goal of bench/bench_missions.py), as a REMUS-class vehicle runs them: the plant ticks at 50 Hz (the torpedo's
  # default is 100 Hz) with the IMU/AHRS at 50 Hz, the rate MEMS attitude sensors of this class are run at for
  # navigation and for a 20 Hz autopilot (the default is 100 Hz). Pressure, altimeter and obstacle sonar stay
  # at 10 Hz, the DVL at 5 Hz; the navigation filter runs at 10 Hz, the rate of its fastest aiding sensor
  # (its position serves the 2 Hz helm, and its depth the autopilot only once the pressure depth is lost).
  # The RK4 step is 10 ms (default 5 ms): within 1 cm and 0.1 deg of the 5 ms trajectory over a 60 s rudder
  # and stern-plane manoeuvre (tests/test_performance_invariants.py).
  rate_hz: 50
  params:
    integration_step: 0.01
    sensors:
      imu: {rate_hz: 50}
  faults:
    - {sensor: pressure, type: stuck, start: 240}
environment:
  seed: 3
  current: {speed: 0.2, direction_deg: 90}
  bottom_depth: 40
clock: {until: 900, fast_hz: 20, slow_hz: 2}
agents:
  - type: depth-from-pressure
  - type: ahrs
  - type: velocity-from-dvl
  - type: navigation
    rate_hz: 10
  - type: diagnostic
  - type: torpedo-autopilot
plan:
  tasks:
    - name: dive
      behaviours:
        - {type: hold-depth, params: {depth: 10, tolerance: 0.5, complete_after: 5}}
        - {type: hold-heading, params: {heading_deg: 0, speed: 1.2}}
      until: {completed: [hold-depth], time: 120}
    - name: survey
      behaviours:
        - {type: hold-depth, params: {depth: 10}}
        - {type: lawnmower, params: {origin: [60, 0], length: 150, width: 60, spacing: 20, heading_deg: 0,
                                     speed: 1.2, capture_radius: 8, lookahead: 15}}
      until: {completed: [lawnmower], time: 700}
  contingencies:
    - name: leak
      events: [danger.leak]
      task:
        name: surface-on-leak
        behaviours: [{type: surface, params: {speed: 1.2}}]
      then: end
    # Every fault the diagnostic agent raises on a depth representation, whatever its kind (stuck, timeout,
    # drift against the DVL, repeated spikes or a noise burst, delay): 'sensor.' with the targets matched.
    # Its info events (a single rejected spike, sensor.recovered) are below the default min_severity.
    - name: depth-sensor-lost
      events: [sensor.]
      match: {targets: depth}
      task:
        name: surface
        behaviours: [{type: surface, params: {speed: 1.0}}]
      then: end
  always_needed: [depth, attitude, heading, velocity, navigation]
safety:
  max_depth: {limit_m: 30}
  region: {north_m: [-50, 300], east_m: [-50, 150]}
  mission_time: {limit_s: 1200}
  leak: {}
success:
  - {name: the stuck depth is caught, event: sensor.stuck, min: 1}
  - {name: the plan re-plans and ends by its contingency, event: plan.aborted, min: 1, max: 1}
  - {name: holds 10 m in the survey before the fault, truth: z, min: 9.0, max: 11.0, from: 120, to: 240}
  - {name: ends at the surface, truth: z, max: 1.0, final: true}
  - {name: never deeper than 15 m, truth: z, max: 15.0}
  - {name: no safety limit was approached, event: safety., max: 0}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
