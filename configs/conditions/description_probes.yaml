# The hard conditions, on which the description must matter (Oracle against No
# Adaptation): FR leg 0.1, each single leg locked, FR leg 0.3 with +5 kg, and +7 kg, all walking
# forward at 0.5 m/s.
conditions:
  - fr_leg_0.1
  - fl_locked
  - fr_locked
  - rl_locked
  - rr_locked
  - {name: fr_leg_0.3_5kg, joint_limit_scale: {FR: 0.3}, trunk_mass_offset: 5.0, command: {vx: 0.5}}
  - payload_7kg
