name: preflight
vehicle: {type: remus100}
agents:
  - type: remus-depth-autopilot
    params: {target: 40}
  - type: constant-commands
    params:
      commands: {n_rpm: 1200, rudder_rad: 10}
safety: {max_depth: 30}
