# The shipped nominal policy's card (artifacts/nominal_policy): its conditions and criteria.
#   python recipes/evaluate_locomotion.py checkpoint=nominal_policy
conditions: [fr_leg_0.1, fr_leg_0.3, payload_2.5kg, payload_5kg, nominal_forward, nominal_lateral,
             nominal_turning, nominal, fl_locked, fr_locked, rl_locked, rr_locked]
descriptions: [true, nominal]
criteria: nominal_commands  # the walking criteria, defined once in nominal_commands.yaml
