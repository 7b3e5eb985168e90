# Foot-contact timelines (the paper's gait figure, Fig. q3_static_gait): nominal, FR 0.3,
# FR locked and +5 kg, Explicit against No Adaptation.
kind: gaits
trials: 1
models: [no_adaptation, explicit]
num_steps: 250
conditions: [nominal_forward, fr_leg_0.3, fr_locked, payload_5kg]
smoke:
  num_steps: 20
  conditions: [fr_locked]
