# yaml-language-server: $schema=../docs/mission.schema.json
# The Searazor on a vertical steel plate (a ship's side), open loop: equal wheel torques drive it
# straight up while the magnetic wheels hold it on; the camera films the plate at 10 Hz.
# The thruster is off: its attitude loop (the paper's PID on the thruster angle) is an action
# agent's job, and without it a constant thrust tips the chassis.
name: searazor-climb
description: Open-loop climb of the Searazor up a vertical plate on its magnetic wheels.
vehicle:
  type: searazor
  name: crawler1
  params:
    initial: {position: [2.0, 0.0, 6.0]}
    thrust: 0.0
environment:
  seed: 5
  hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
clock: {until: 20}
agents:
  - type: constant-commands
    params:
      commands: {wheel_left_torque_nm: 0.0, wheel_right_torque_nm: 0.0, thruster_angle_rad: 0.0}
      steps:
        - {at: 2, commands: {wheel_left_torque_nm: 0.2, wheel_right_torque_nm: 0.2}}
success:
  - {name: stays attached to the hull, truth: state.attached, min: 1.0, max: 1.0}
  - {name: holds still before the wheels turn, truth: z, min: 5.99, max: 6.01, from: 0, to: 2}
  - {name: climbs above 4 m depth, truth: z, max: 4.0, from: 19}
  - {name: keeps its attitude on the plate, truth: state.theta_surface_rad, min: -0.2, max: 0.2}
