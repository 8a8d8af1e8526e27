# yaml-language-server: $schema=../docs/mission.schema.json
# Hull inspection: the Searazor, attached to a ship's vertical side, lifts its chassis to the
# commanded attitude, then follows a vertical weld seam up the hull with its camera. From 12 to 20 s its
# lamps fail (the camera's 'dark' fault): the diagnostic agent finds the camera dark and invalidates
# hull_edges, so follow-seam is no longer eligible and the decision agent switches to follow-hull-range,
# which keeps the seam's heading (learned while the camera saw it) on the IMU and the odometer while the
# hull-range sonar confirms the hull. When the lamps are back and the diagnostic agent trusts the camera
# again, the decision agent returns to the camera, and the seam is finished at 3.5 m on the odometer.
#
# Chosen (not from a paper): the weld at east 2.0 m (the texture's welds lie mid-way between butts 4 m
# apart); the start 4 cm east of it, turned 4 deg to the right; 0.1 m/s, a hull-cleaning crawler's
# inspection pace; thrust 6 N and ballast 5.5 N as in searazor-attitude.yaml (the thruster carries the
# crawler's weight on the wall); theta_surface 10 deg, the chassis lifted so the camera clears the weld.
# Rates: the plant ticks and the IMU samples at 50 Hz, the rate of the attitude and wheel controllers (the
# fast loop) that read them; the plant still integrates in 2 ms RK4 steps (10 a tick), so the physics is
# that of the 100 Hz default, and hull-attitude's confidence is the same in the mean (0.976 against 0.979).
name: hull-inspection
description: Searazor lifts to its attitude, follows a weld seam by camera, loses its lamps, carries on by sonar and odometry, and finishes the seam.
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
      camera: {encoding: png}  # lossless: in this process camera-edges reads the frame's pixels, uncoded
      imu: {rate_hz: 50}
  faults:
    - {sensor: camera, type: dark, start: 12, end: 20}
environment:
  seed: 6
  hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
clock: {until: 90, slow_hz: 4}
agents:
  - type: hull-attitude
    params: {hull_inclination_deg: 90}
  - type: wheel-odometry
  - type: camera-edges
  - type: altitude-from-sonar
    params: {kind: range, min_range_m: 0.02, max_range_m: 5.0, near_margin_m: 0.05}
  - type: diagnostic
    params: {keep_kinds: [hull_attitude, odometry, range]}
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
        - {type: follow-seam, group: follow, priority: 2, params: {hull_speed: 0.1, until_distance: 3.5}}
        - {type: follow-hull-range, group: follow, priority: 1, params: {hull_speed: 0.1, until_distance: 3.5}}
      until: {completed: [follow-seam], time: 80}
  always_needed: [hull_attitude, odometry, range]
success:
  - {name: the plan completes, event: plan.completed, min: 1}
  - {name: the lamps failure is caught, event: camera.dark, min: 1}
  - {name: stays attached to the hull, truth: state.attached, min: 1.0, max: 1.0}
  - {name: "no false adhesion alarm (the lift lengthens the hull range)", event: danger.adhesion, max: 0}
  - {name: within 3 cm of the weld from 15 s, truth: y, min: 1.97, max: 2.03, from: 15}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
