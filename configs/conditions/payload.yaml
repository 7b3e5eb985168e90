# Payloads beyond the paper's hardware tests: +7 kg is the top of the training range.
conditions:
  - payload_2.5kg
  - payload_5kg
  - {name: payload_7kg, trunk_mass_offset: 7.0, command: {vx: 0.5}}
