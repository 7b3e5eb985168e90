# The paper's hardware conditions: the Go2 walking forward at 0.5 m/s with its front-right
# leg's joint ranges scaled to 0.1 and 0.3, with a 2.5 kg and a 5 kg payload, and intact.
conditions:
  - {name: nominal_forward, command: {vx: 0.5}}
  - {name: fr_leg_0.1, joint_limit_scale: {FR: 0.1}, command: {vx: 0.5}}
  - {name: fr_leg_0.3, joint_limit_scale: {FR: 0.3}, command: {vx: 0.5}}
  - {name: payload_2.5kg, trunk_mass_offset: 2.5, command: {vx: 0.5}}
  - {name: payload_5kg, trunk_mass_offset: 5.0, command: {vx: 0.5}}
