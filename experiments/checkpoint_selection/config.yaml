# Choose one checkpoint of a run on a validation seed (candidates.py, ranking.py):
#   python experiments/checkpoint_selection/run.py 'candidates=[artifacts/base_policy/policy.pt,runs/<run>/checkpoints]'
# then evaluate only the selected checkpoint on the test seed (recipes/evaluate_locomotion.py).
candidates: ???           # checkpoint files, or folders (every ckpt_*.pt in them), in order
seed: 2027                # the validation seed: seeds the band's draws, noise and random commands
test_seed: 123            # the test evaluation's seed, refused as the validation seed
trials: 64                # trials per condition (the test evaluation uses 100)
num_steps: null           # default: one full episode (1000 steps, 20 s)
hard_conditions: [description_probes]   # Oracle and No Adaptation both run on these
criteria_conditions: [nominal_commands, fr_leg_0.3, payload_5kg]  # Oracle only (not `conditions`: Hydra reserves it)
band: {}                  # overrides of EvaluationBand (embodyrl/tasks/band.py)
failure:
  joint_speed_limit: 15.0 # rad/s: a trial fails when any joint exceeds it
criteria:                 # the base policy's twelve, checked on the true description
  nominal_forward: {survival: ">= 0.95", vx: ">= 0.4", heading_deviation_rad: "<= 0.1745"}
  nominal_lateral: {survival: ">= 0.95", vy: ">= 0.2"}
  nominal_turning: {survival: ">= 0.95", yaw_rate: ">= 0.35"}
  nominal: {tracking_xy: ">= 0.7"}
  fr_leg_0.3: {survival_ci_low: ">= 0.8", distance_m: ">= 5.0"}
  payload_5kg: {survival_ci_low: ">= 0.8", distance_m: ">= 5.0"}
out_dir: null             # default: the run dir; candidates/<label>.json, selection.{json,md,png}

hydra:
  run:
    dir: runs/select/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
