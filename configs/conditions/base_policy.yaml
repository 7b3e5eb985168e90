# The shipped base policy's card (artifacts/base_policy): the conditions it is evaluated on and
# the twelve criteria it meets. One short command checks them again:
#   python recipes/evaluate_locomotion.py checkpoint=base_policy
conditions:
  - nominal_forward
  - fr_leg_0.1
  - fr_leg_0.3
  - payload_2.5kg
  - payload_5kg
  - nominal_lateral
  - nominal_turning
  - nominal
  - fl_locked
  - fr_locked
  - rl_locked
  - rr_locked
  - payload_7kg
  - {name: fr_leg_0.3_5kg, joint_limit_scale: {FR: 0.3}, trunk_mass_offset: 5.0, command: {vx: 0.5}}
descriptions: [true, nominal]
criteria:
  nominal_forward: {survival: ">= 0.95", vx: ">= 0.4", heading_deviation_rad: "<= 0.1745"}
  nominal_lateral: {survival: ">= 0.95", vy: ">= 0.2"}
  nominal_turning: {survival: ">= 0.95", yaw_rate: ">= 0.35"}
  nominal: {tracking_xy: ">= 0.7"}
  fr_leg_0.3: {survival_ci_low: ">= 0.8", distance_m: ">= 5.0"}
  payload_5kg: {survival_ci_low: ">= 0.8", distance_m: ">= 5.0"}
