# yaml-language-server: $schema=../docs/mission.schema.json
# Acceptance of the diagnostic agent: 30 simulated minutes with the default sensor noise and no
# fault. The torpedo runs open loop through one 120 s cycle of manoeuvres repeated 15 times
# (dive at 0.06 rad of stern plane with a turn, level, reverse the turn, climb, level, slow to
# 1100 rpm and back), so depth, pitch, heading and speed all change, between 9 and 27 m over a
# 30 m bottom (the DVL keeps its lock). tests/test_diagnostic.py asserts that no sensor.* event
# of severity warning or above and no invalidation is raised. Plant and IMU at 20 Hz keep the
# run light (about 30 s of wall time).
name: diagnostics-clean
description: Thirty minutes of manoeuvres without faults; the diagnostic agent must raise no false alarm.
vehicle:
  type: torpedo
  name: auv1
  rate_hz: 20
  params:
    initial: {position: [0, 0, 12]}
    buoyancy: null                 # trimmed neutral for the open-loop run
    sensors: {imu: {rate_hz: 20}}
environment:
  seed: 3
  bottom_depth: 30
clock: {until: 1800, fast_hz: 20}
agents:
  - type: constant-commands
    params:
      commands: {n_rpm: 1500, rudder_rad: 0.0, stern_plane_rad: 0.0}
      steps:
        - {at: 1, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 21, commands: {stern_plane_rad: 0.0}}
        - {at: 45, commands: {rudder_rad: -0.15}}
        - {at: 61, commands: {stern_plane_rad: -0.06}}
        - {at: 86, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 100, commands: {n_rpm: 1100}}
        - {at: 115, commands: {n_rpm: 1500}}
        - {at: 121, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 141, commands: {stern_plane_rad: 0.0}}
        - {at: 165, commands: {rudder_rad: -0.15}}
        - {at: 181, commands: {stern_plane_rad: -0.06}}
        - {at: 206, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 220, commands: {n_rpm: 1100}}
        - {at: 235, commands: {n_rpm: 1500}}
        - {at: 241, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 261, commands: {stern_plane_rad: 0.0}}
        - {at: 285, commands: {rudder_rad: -0.15}}
        - {at: 301, commands: {stern_plane_rad: -0.06}}
        - {at: 326, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 340, commands: {n_rpm: 1100}}
        - {at: 355, commands: {n_rpm: 1500}}
        - {at: 361, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 381, commands: {stern_plane_rad: 0.0}}
        - {at: 405, commands: {rudder_rad: -0.15}}
        - {at: 421, commands: {stern_plane_rad: -0.06}}
        - {at: 446, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 460, commands: {n_rpm: 1100}}
        - {at: 475, commands: {n_rpm: 1500}}
        - {at: 481, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 501, commands: {stern_plane_rad: 0.0}}
        - {at: 525, commands: {rudder_rad: -0.15}}
        - {at: 541, commands: {stern_plane_rad: -0.06}}
        - {at: 566, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 580, commands: {n_rpm: 1100}}
        - {at: 595, commands: {n_rpm: 1500}}
        - {at: 601, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 621, commands: {stern_plane_rad: 0.0}}
        - {at: 645, commands: {rudder_rad: -0.15}}
        - {at: 661, commands: {stern_plane_rad: -0.06}}
        - {at: 686, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 700, commands: {n_rpm: 1100}}
        - {at: 715, commands: {n_rpm: 1500}}
        - {at: 721, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 741, commands: {stern_plane_rad: 0.0}}
        - {at: 765, commands: {rudder_rad: -0.15}}
        - {at: 781, commands: {stern_plane_rad: -0.06}}
        - {at: 806, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 820, commands: {n_rpm: 1100}}
        - {at: 835, commands: {n_rpm: 1500}}
        - {at: 841, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 861, commands: {stern_plane_rad: 0.0}}
        - {at: 885, commands: {rudder_rad: -0.15}}
        - {at: 901, commands: {stern_plane_rad: -0.06}}
        - {at: 926, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 940, commands: {n_rpm: 1100}}
        - {at: 955, commands: {n_rpm: 1500}}
        - {at: 961, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 981, commands: {stern_plane_rad: 0.0}}
        - {at: 1005, commands: {rudder_rad: -0.15}}
        - {at: 1021, commands: {stern_plane_rad: -0.06}}
        - {at: 1046, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 1060, commands: {n_rpm: 1100}}
        - {at: 1075, commands: {n_rpm: 1500}}
        - {at: 1081, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 1101, commands: {stern_plane_rad: 0.0}}
        - {at: 1125, commands: {rudder_rad: -0.15}}
        - {at: 1141, commands: {stern_plane_rad: -0.06}}
        - {at: 1166, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 1180, commands: {n_rpm: 1100}}
        - {at: 1195, commands: {n_rpm: 1500}}
        - {at: 1201, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 1221, commands: {stern_plane_rad: 0.0}}
        - {at: 1245, commands: {rudder_rad: -0.15}}
        - {at: 1261, commands: {stern_plane_rad: -0.06}}
        - {at: 1286, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 1300, commands: {n_rpm: 1100}}
        - {at: 1315, commands: {n_rpm: 1500}}
        - {at: 1321, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 1341, commands: {stern_plane_rad: 0.0}}
        - {at: 1365, commands: {rudder_rad: -0.15}}
        - {at: 1381, commands: {stern_plane_rad: -0.06}}
        - {at: 1406, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 1420, commands: {n_rpm: 1100}}
        - {at: 1435, commands: {n_rpm: 1500}}
        - {at: 1441, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 1461, commands: {stern_plane_rad: 0.0}}
        - {at: 1485, commands: {rudder_rad: -0.15}}
        - {at: 1501, commands: {stern_plane_rad: -0.06}}
        - {at: 1526, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 1540, commands: {n_rpm: 1100}}
        - {at: 1555, commands: {n_rpm: 1500}}
        - {at: 1561, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 1581, commands: {stern_plane_rad: 0.0}}
        - {at: 1605, commands: {rudder_rad: -0.15}}
        - {at: 1621, commands: {stern_plane_rad: -0.06}}
        - {at: 1646, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 1660, commands: {n_rpm: 1100}}
        - {at: 1675, commands: {n_rpm: 1500}}
        - {at: 1681, commands: {stern_plane_rad: 0.06, rudder_rad: 0.1}}
        - {at: 1701, commands: {stern_plane_rad: 0.0}}
        - {at: 1725, commands: {rudder_rad: -0.15}}
        - {at: 1741, commands: {stern_plane_rad: -0.06}}
        - {at: 1766, commands: {stern_plane_rad: 0.0, rudder_rad: 0.0}}
        - {at: 1780, commands: {n_rpm: 1100}}
        - {at: 1795, commands: {n_rpm: 1500}}
  - type: depth-from-pressure
  - type: ahrs
  - type: velocity-from-dvl
  - type: altitude-from-sonar
  - type: diagnostic
success:
  - {name: stays off the bottom and below the surface, truth: z, min: 5.0, max: 28.0}
  - {name: perceived depth is used throughout, rep: depth, field: depth, min: 5.0, max: 28.0}
network:
  mode: peer
  listen: [tcp/127.0.0.1:0]       # port 0: a free loopback port, printed at start
