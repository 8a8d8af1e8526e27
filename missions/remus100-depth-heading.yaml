# yaml-language-server: $schema=../docs/mission.schema.json
# Fossen's standard REMUS 100 autopilot case (PythonVehicleSimulator main.py, vehicle 9:
# remus100('depthHeadingAutopilot', 30, 50, 1525, 0.5, 170)): from rest at the surface, dive to
# z_d = 30 m and turn to psi_d = 50 deg at n = 1525 rpm in a 0.5 m/s current. The autopilots see only
# noisy sensors, through the representations depth and attitude.
name: remus100-depth-heading
description: Fossen's REMUS 100 depth and heading autopilots (PID depth-pitch, integral SMC heading) on the bus.
vehicle:
  type: remus100
  name: remus1
  params:
    initial: {position: [0, 0, 0]}
environment:
  seed: 5
  # Fossen's beta_c = 170 deg enters as u_c = V_c cos(beta_c - psi), v_c = V_c sin(beta_c - psi): his current
  # flows towards 170 deg, as ours does (see vehicles/remus100.py). 350 deg would be the opposite current.
  current: {speed: 0.5, direction_deg: 170}
clock: {until: 300, fast_hz: 50}
agents:
  # Fossen's n_d: his autopilot holds the propeller at 1525 rpm; with a safety section, the envelope's hold and
  # surface speeds would set it instead.
  - type: remus-speed-autopilot
    params: {n_rpm: 1525}
  # Its EOS-80 density at its defaults (35 PSU, 10 degC, p_atm 101325 Pa) is this mission's water.
  - type: depth-from-pressure
  - type: attitude-from-imu
  - type: remus-depth-autopilot
    params: {target: 30}
  - type: remus-heading-autopilot
    params: {target_deg: 50}
# Bands from Fossen's own law run on truth (noise-free, this plant, his semi-implicit Euler step): depth
# within 0.2 m of 30 m from 208.5 s, and within [29.988, 30.051] m after 250 s; heading within 1 deg
# of 50 deg from 83.1 s, within 0.02 deg after 150 s. The sensors' noise adds about +-0.3 deg of
# heading (seeds 1-8). So: 30 +- 0.2 m from 250 s (his settling band, 4x his excursion there) and
# 50 +- 1 deg from 120 s (his settling band, entered 37 s earlier; 3x the noise).
success:
  - {name: holds 30 m depth, truth: z, min: 29.8, max: 30.2, from: 250}
  - {name: perceived depth agrees, rep: depth, field: depth, min: 29.8, max: 30.2, from: 250}
  - {name: holds heading 50 deg, truth: psi, min: 0.8552, max: 0.8901, from: 120}
