# yaml-language-server: $schema=../docs/mission.schema.json
# Seed 000, Figure 14: a steering manoeuvre by differential wheel motion, one PID per wheel. The
# Searazor is released on a vertical steel plate at t = 0 and climbs; 1.7 s after release the inside
# (right) wheel slows, the crawler turns right by 0.6 rad (34 deg), then the right wheel speeds up
# again and the two wheels are back in synchronisation. Wheel speeds are set directly
# (wheel_left_speed / wheel_right_speed, rad/s), which is how the paper describes the manoeuvre:
# only the inside wheel's rate changes.
#
# Chosen, since the paper does not give them:
# - the thruster off (thrust 0): steering is the wheels' job, and the default neutrally buoyant
#   crawler, its CB 20 mm above the CG, keeps its chassis within a few degrees of the plate unaided;
# - 6.25 rad/s on both wheels (0.3 m/s at the 96 mm wheels, a hull-cleaning crawler's pace), reached
#   over 0.3 s from release so that the tyres do not slip;
# - the right wheel slowed to 3.125 rad/s (0.15 m/s) from 1.7 s to 2.95 s, with 0.3 s ramps, so that
#   the turn comes to the paper's 0.6 rad: the kinematic integral of (v_left - v_right) / W,
#   0.15 m/s / 0.30 m over 1.25 s, is 0.625 rad, and the crawler turns about 5 % less (the wheel loops'
#   lag and the tyres' lateral shear);
# - the wheel-loop gains (kp 0.4 N m per rad/s, ki 2.0 N m per rad): track a 0.3 s ramp within a few
#   hundredths of a rad/s without saturating the 4 N m motors;
# - truth at 100 Hz for the figure.
name: searazor-steering
description: Seed 000 Figure 14 - the Searazor turns 0.6 rad on a wall by slowing its right wheel.
vehicle:
  type: searazor
  name: crawler1
  params:
    initial: {position: [2.0, 0.0, 6.0]}
    thrust: 0.0
    truth_hz: 100
    sensors:
      camera: {enabled: false}
environment:
  seed: 14
  hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
clock: {until: 6}
agents:
  - type: hull-attitude
    params: {hull_inclination_deg: 90}
  - type: wheel-odometry
  - type: searazor-wheels
    params: {kp: 0.4, ki: 2.0}
  - type: setpoint-profile
    params:
      profile:
        wheel_left_speed: {points: [[0.0, 0.0], [0.3, 6.25]]}   # rad/s
        wheel_right_speed: {points: [[0.0, 0.0], [0.3, 6.25], [1.7, 6.25], [2.0, 3.125], [2.95, 3.125], [3.25, 6.25]]}
success:
  - {name: stays attached to the hull, truth: state.attached, min: 1.0, max: 1.0}
  - {name: straight before the turn, truth: state.heading_surface_rad, min: -0.02, max: 0.02, to: 1.7}
  - {name: "turned 0.6 rad (within 10 %) and holds it", truth: state.heading_surface_rad, min: 0.54, max: 0.66, from: 3.5}
  - {name: perceived heading agrees, rep: hull_attitude, field: heading, min: 0.52, max: 0.68, from: 3.5}
  - {name: "right (inside) wheel slower during the turn", truth: state.wheel_right_speed_rad_s, min: 2.8, max: 3.5, from: 2.2, to: 2.95}
  - {name: "left wheel unchanged during the turn", truth: state.wheel_left_speed_rad_s, min: 5.9, max: 6.6, from: 1.0}
  - {name: "wheels re-synchronised", truth: state.wheel_right_speed_rad_s, min: 6.0, max: 6.5, from: 4.0}
