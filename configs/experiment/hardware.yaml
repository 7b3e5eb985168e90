# The paper's four real-world conditions (Table q3_static) replayed in simulation, 0.5 m/s
# forward: success, time to failure, distance and heading deviation, raw and normalised.
kind: hardware
trials: 100
conditions: [fr_leg_0.1, fr_leg_0.3, payload_2.5kg, payload_5kg]
smoke:
  trials: 2
  num_steps: 20
  models: [no_adaptation, explicit, oracle, implicit]
  conditions: [payload_5kg]
