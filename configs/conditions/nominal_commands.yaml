# The intact Go2 under each kind of command: forward (defined in hardware.yaml), lateral,
# turning on the spot, and the training distribution of random commands.
conditions:
  - nominal_forward
  - {name: nominal_lateral, command: {vy: 0.3}}
  - {name: nominal_turning, command: {yaw_rate: 0.5}}
  - {name: nominal, command: random}
