# yaml-language-server: $schema=../docs/mission.schema.json
# Camera image motion against the vehicle's own motion: the Searazor climbs a vertical plate,
# filming it at 10 Hz, and from 5 s steers to starboard with a wheel-torque difference, so the
# seams turn in the image. From 10 to 14 s the camera freezes (the stuck fault: the last frame
# repeats). The diagnostic agent sees lines frozen while the crawler moves at 0.26 m/s, raises
# camera.motion_inconsistent and invalidates hull_edges (bound: motion_persist 0.5 s + one
# slow-loop period + one frame, 1.1 s), and trusts them again 5 s after the camera recovers. Its
# surface normal is the hull's, body +z, so the image rotation is predicted for the 45 deg view.
name: diagnostics-camera-frozen
description: The Searazor's camera freezes while the crawler climbs and turns; the image motion check catches it.
vehicle:
  type: searazor
  name: crawler1
  params:
    initial: {position: [2.0, 0.0, 6.0]}
    thrust: 0.0
  faults:
    - {sensor: camera, type: stuck, start: 10, end: 14}
environment:
  seed: 8
  hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
clock: {until: 21}
agents:
  - type: constant-commands
    params:
      commands: {wheel_left_torque_nm: 0.0, wheel_right_torque_nm: 0.0, thruster_angle_rad: 0.0}
      steps:
        - {at: 2, commands: {wheel_left_torque_nm: 0.2, wheel_right_torque_nm: 0.2}}
        - {at: 5, commands: {wheel_left_torque_nm: 0.23, wheel_right_torque_nm: 0.17}}
  - type: depth-from-pressure
  - type: ahrs
  - type: wheel-odometry
  - type: camera-edges
  - type: diagnostic
    params: {camera_surface_normal_body: [0.0, 0.0, 1.0]}
success:
  - {name: stays attached to the hull, truth: state.attached, min: 1.0, max: 1.0}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
