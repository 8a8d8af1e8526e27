# yaml-language-server: $schema=../docs/mission.schema.json
# Loss of adhesion: the Searazor sits on a vertical plate, wheels locked, thruster off, while a
# disturbance pulling it off the plate grows as a slow sinusoid (chosen: 800 N peak at 0.025 Hz, so
# the pull passes the two wheels' 2 x 180 N adhesion at about 3 s). The hull-range sonar, moved here
# to the wheel axis so that the chassis pitching about the axis does not change its range, sees the
# gap open, and the diagnostic agent raises danger.adhesion.
name: diagnostics-adhesion
description: The diagnostic agent catches the Searazor's loss of adhesion from its hull-range sonar.
vehicle:
  type: searazor
  name: crawler1
  params:
    thrust: 0.0
    initial: {position: [2.0, 0.0, 6.0]}
    sensors:
      camera: {enabled: false}
      sonar: {position_body_m: [0.0, 0.0, -0.1]}
environment:
  seed: 11
  hull: {inclination_deg: 90, origin: [2.0, 0.0, 0.0]}
  disturbance: {amplitude: 800.0, frequency_hz: 0.025, noise_std: 0.0}
clock: {until: 6}
agents:
  - type: altitude-from-sonar
    name: hull-range
    params: {kind: range, min_range_m: 0.02, max_range_m: 5.0}
  - type: diagnostic
success:
  - {name: attached at first, truth: state.attached, min: 1.0, from: 0, to: 2.5}
  - {name: then detaches, truth: state.attached, max: 0.0, from: 3.2, to: 4.0}
