# yaml-language-server: $schema=../docs/mission.schema.json
# Seed 000, Figure 13: the Searazor on a vertical steel plate (a ship's side) lifts its chassis from
# upright (theta = 0) to the paper's theta = -23 deg (+23 deg in our sign: the nose 23 deg off the
# hull) along a predefined ramp, with the PID on the thruster angle, through the rate-limited,
# lagging servo. At 2 s the wheels start to climb; their traction's reaction lifts the nose, and the
# thruster angle changes sign to hold theta. Angles here are in our sign (see vehicles/searazor.py);
# `eaauvs plot --preset figure13` draws them in the paper's.
#
# Chosen, since the paper does not give them:
# - thrust 6 N: a small thruster whose moment (F L = 2.4 N m at 90 deg) is of the order of the wheels'
#   (r F_x), as the paper's sign change needs; with 20 N the wheels' moment would be lost in it;
# - ballast_n 5.5 N: the crawler is 0.56 kg heavier than the water it displaces, about the thrust's
#   component along the hull at 23 deg (6 cos 24 = 5.5 N), so the thruster carries its weight on the
#   wall and the wheels only drive;
# - r_b 0.163 m: the CB 13 mm above the CG along the chassis (default 20 mm), trimmed so that the
#   hold at 23 deg needs a small positive (paper: negative) thruster angle before the wheels start;
# - the ramp ends at 0.9 s (the paper: the thruster tilts negative "in the first 0.9 second");
# - hull_speed 0.3 m/s from 2 s, ramped over 0.4 s: a hull-cleaning crawler's pace (6.25 rad/s at the
#   96 mm wheels), reached without slipping the tyres;
# - the gains (kp 4, ki 1.5, kd 0.8): tuned so that theta, knocked by the wheels at 2 s, is back within
#   2 % of 23 deg for good at about the paper's 7 s, without driving the 5 rad/s servo into a limit
#   cycle (kp 12, kd 4 do);
# - truth at 100 Hz, so the figures show the servo's lag (time constant 0.05 s).
name: searazor-attitude
description: Seed 000 Figure 13 - the Searazor's attitude follows a ramp with the thruster; the wheels start at 2 s.
vehicle:
  type: searazor
  name: crawler1
  params:
    initial: {position: [2.0, 0.0, 6.0]}
    thrust: 6.0
    ballast_n: 5.5
    r_b: [0.163, 0.0, 0.0]
    truth_hz: 100
    sensors:
      camera: {enabled: false}
environment:
  seed: 13
  hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
clock: {until: 10}
agents:
  - type: hull-attitude
    params: {hull_inclination_deg: 90}
  - type: wheel-odometry
  - type: searazor-attitude
    params: {kp: 4.0, ki: 1.5, kd: 0.8}
  - type: searazor-wheels
  - type: setpoint-profile
    params:
      profile:
        theta_surface: {points: [[0.0, 0.0], [0.9, 0.40143]]}   # rad: 0 to 23 deg in 0.9 s, then held
        hull_speed: {points: [[0.0, 0.0], [2.0, 0.0], [2.4, 0.3]]}  # m/s: still, then climbing from 2 s
        turn_rate: 0.0
success:
  - {name: stays attached to the hull, truth: state.attached, min: 1.0, max: 1.0}
  - {name: "thruster tilts positive (paper - negative) during the ramp", truth: state.thruster_angle_rad, min: 0.0, from: 0.05, to: 0.9}
  - {name: "holds with a positive angle (paper - negative) before the wheels start", truth: state.thruster_angle_rad, min: 0.0, from: 1.4, to: 2.0}
  - {name: "thruster angle negative (paper - positive) once the wheels drive", truth: state.thruster_angle_rad, max: 0.0, from: 2.5}
  - {name: "settled - theta within 2 % of 23 deg from 7.7 s", truth: state.theta_surface_rad, min: 0.39340, max: 0.40946, from: 7.7}
  - {name: perceived theta agrees, rep: hull_attitude, field: theta_surface, min: 0.385, max: 0.418, from: 7.7}
  - {name: climbs once the wheels drive, truth: z, max: 4.5, from: 9.5}
