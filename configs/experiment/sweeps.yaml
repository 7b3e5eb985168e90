# The paper's simulation sweeps (Fig. q2_sweep, q2_relative): FR-leg and all-legs joint-limit
# scale 0 ... 1 and the trunk-mass offset -3 ... +7 kg plus +8 and +9 kg, walking forward at
# 0.5 m/s; return and episode length with 95 % intervals, S_rel per point.
kind: sweeps
trials: 32
command: {vx: 0.5}
sweeps:
  fr_leg: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
  all_legs: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
  trunk_mass: [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
smoke:
  trials: 2
  num_steps: 20
  models: [no_adaptation, explicit, oracle, implicit]
  sweeps: {fr_leg: [0.1], trunk_mass: [5.0]}
