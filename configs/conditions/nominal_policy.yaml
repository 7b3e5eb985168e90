# The shipped nominal policy's card (artifacts/nominal_policy): its conditions and criteria.
#   python recipes/evaluate_locomotion.py checkpoint=nominal_policy
conditions: [fr_leg_0.1, fr_leg_0.3, payload_2.5kg, payload_5kg, nominal_forward, nominal_lateral,
             nominal_turning, nominal, fl_locked, fr_locked, rl_locked, rr_locked]
descriptions: [true, nominal]
criteria:
  nominal: {tracking_xy: ">= 0.7", survival: ">= 0.95"}
  fr_leg_0.3: {survival: ">= 0.8", progress_speed: ">= 0.25"}
  payload_5kg: {survival: ">= 0.8", progress_speed: ">= 0.25"}
