# The Searazor follows a vertical weld up a ship's side (as missions/hull-inspection.yaml in EAAUVS, without
# its lamp failure) past a patch of fouling beside the weld, 1 m up. The fouling-detector agent finds the
# patch in the camera's frames; the slow-over-fouling behaviour, above follow-seam, slows the crawler from
# 0.1 to 0.05 m/s from its first fouled view until the odometer has gone 0.4 m past the last one (the camera
# looks ahead of the body), and then lets follow-seam's speed stand again.
#
# The hull: a vertical wall at north 2 m facing south; on it, plane coordinates u (east, m) and v (up, m,
# v = -z) from its origin. The weld lies at u = 2.0 m (mid-way between butts 4 m apart); the patch, of
# 0.12 m radius, is centred at u = 2.12 m, v = -5.0 m (5 m deep); the texture's own random fouling is off,
# so the patch is the only fouling. The crawler starts 6 m deep on the weld.
name: fouled-weld
description: Searazor follows a weld up the hull and slows over a fouling patch that its camera finds.
vehicle:
  type: searazor
  name: crawler1
  rate_hz: 50
  params:
    initial: {position: [2.0, 2.04, 6.0]}
    initial_heading_deg: 4.0
    thrust: 6.0
    ballast_n: 5.5
    r_b: [0.163, 0.0, 0.0]
    sensors:
      camera:
        encoding: png  # lossless: in this process the agents read the frame's pixels, uncoded
        texture:
          fouling_fraction: 0.0
          fouling_patches: [{u_m: 2.12, v_m: -5.0, radius_m: 0.12}]
      imu: {rate_hz: 50}
environment:
  seed: 6
  hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
clock: {until: 120, slow_hz: 4}
agents:
  - type: hull-attitude
    params: {hull_inclination_deg: 90}
  - type: wheel-odometry
  - type: camera-edges
  - type: fouling-detector
  - type: altitude-from-sonar
    params: {kind: range, min_range_m: 0.02, max_range_m: 5.0, near_margin_m: 0.05}
  - type: searazor-attitude
    params: {kp: 4.0, ki: 1.5, kd: 0.8}
  - type: searazor-wheels
plan:
  tasks:
    - name: lift
      behaviours:
        - {type: climb-to-attitude, params: {theta_surface_deg: 10, complete_after: 1.0}}
    - name: inspect-weld
      behaviours:
        - {type: climb-to-attitude, name: attitude, params: {theta_surface_deg: 10}}
        - {type: follow-seam, group: follow, priority: 2, params: {hull_speed: 0.1, until_distance: 2.0}}
        - {type: follow-hull-range, group: follow, priority: 1, params: {hull_speed: 0.1, until_distance: 2.0}}
        - {type: slow-over-fouling, priority: 3, params: {slow_speed: 0.05, clear_distance_m: 0.4}}
      until: {completed: [follow-seam], time: 110}
  always_needed: [hull_attitude, odometry, range]
success:
  - {name: the plan completes, event: plan.completed, min: 1}
  - {name: "slows once, for the one patch", event: fouling.slowing, min: 1, max: 1}
  - {name: full speed again after it, event: fouling.cleared, min: 1, max: 1}
  # The times of this run (the simulated clock makes it deterministic): the first fouled view at 6.25 s, with
  # the patch's centre 0.6 m ahead of the body's; the body's centre over the patch (5.12 to 4.88 m deep) from
  # about 16 to 21 s; full speed again at 22 s; the seam finished (2 m on the odometer) at 30 s.
  - {name: slow while crossing the patch, truth: u, max: 0.06, from: 9, to: 21}
  - {name: full speed past it, truth: u, min: 0.09, from: 24, to: 28}
  - {name: stays attached to the hull, truth: state.attached, min: 1.0, max: 1.0}
  - {name: within 3 cm of the weld from 15 s, truth: y, min: 1.97, max: 2.03, from: 15}
