name: x
vehicle:
  type: openrov
  params:
    mass: heavy
agents:
  - type: depth-hold
    params: {kp: abc, foo: 1}
  - type: nosuch
clock:
  until: -3
  bogus: 1
