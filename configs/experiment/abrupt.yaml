# The paper's abrupt changes at t = 5 s (Fig. q1_joint_limit_mass_step): FR 1.0 -> 0.3, 0.1,
# 0.0 and +5 kg; the estimate against the truth over time, convergence time (median, p90,
# never settled), survival and return after the change, for every model.
kind: abrupt
trials: 64
conditions: [abrupt]
smoke:
  trials: 2
  num_steps: 20
  change_at_s: 0.2
  models: [no_adaptation, explicit, oracle]
  conditions: [fr_change_0.1, payload_change_5kg]
