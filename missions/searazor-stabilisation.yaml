# yaml-language-server: $schema=../docs/mission.schema.json
# Seed 000, Figures 15 and 16: dynamic stabilisation. The wheels are locked (wheel_brake), so the
# crawler stands on its two wheels and the chassis has one degree of freedom about the wheel axis
# (it rolls on the locked tyres). A disturbance force F_dis, a low-frequency sinusoid (the sea wave)
# plus Gaussian noise (the random current), acts off the hull at l_dis = 0.25 m up the chassis. theta
# is set steadily at the paper's -23 deg (+23 deg in our sign) from the start, and the PID on the
# thruster angle keeps it within the paper's [-28, -16] deg ([16, 28] deg here). The balancing moment
# about the wheel axis is shared by the thruster (state.thruster_moment_nm, eq. 8) and the wheels
# (state.wheels_moment_nm: the locked tyres' traction, which carries the crawler's weight along the
# wall less the thrust's component); `eaauvs plot --preset figure16` draws the split.
#
# Chosen, since the paper does not give them:
# - the vehicle of searazor-attitude.yaml (thrust 6 N, 5.5 N heavier than water, CB 13 mm above the
#   CG) and its attitude gains (kp 4, ki 1.5, kd 0.8): one crawler for the three figures;
# - the start at theta = 23 deg (initial_theta_surface_deg), the setpoint constant from t = 0, so the
#   band holds "from the moment theta is set";
# - the wave: 2.5 N at 0.2 Hz (a 5 s swell at a moored ship's side), a moment of 0.63 N m, a quarter of
#   the thruster's 2.4 N m; the current: 1.0 N (1 sigma), a new value every 0.2 s (5 Hz): small next
#   to the 360 N of adhesion, large enough to move theta by several degrees as in Figure 15;
# - 15 s: three wave periods; truth at 100 Hz for the figures.
name: searazor-stabilisation
description: Seed 000 Figures 15-16 - theta held at 23 deg on locked wheels under a wave and current disturbance.
vehicle:
  type: searazor
  name: crawler1
  params:
    initial: {position: [2.0, 0.0, 6.0]}
    thrust: 6.0
    ballast_n: 5.5
    r_b: [0.163, 0.0, 0.0]
    wheel_brake: true
    initial_theta_surface_deg: 23.0
    truth_hz: 100
    sensors:
      camera: {enabled: false}
environment:
  seed: 15
  hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
  disturbance: {amplitude: 2.5, frequency_hz: 0.2, noise_std: 1.0, noise_hz: 5.0}
clock: {until: 15}
agents:
  - type: hull-attitude
    params: {hull_inclination_deg: 90}
  - type: searazor-attitude
    params: {kp: 4.0, ki: 1.5, kd: 0.8}
  - type: setpoint-profile
    params:
      profile:
        theta_surface: 0.40143   # rad, 23 deg
success:
  - {name: stays attached to the hull, truth: state.attached, min: 1.0, max: 1.0}
  - {name: "theta within [16, 28] deg (paper - [-28, -16] deg) from the start", truth: state.theta_surface_rad, min: 0.27925, max: 0.48869}
  - {name: perceived theta within the band, rep: hull_attitude, field: theta_surface, min: 0.27925, max: 0.48869}
  - {name: the wheels stay locked in place, truth: z, min: 5.95, max: 6.05}
