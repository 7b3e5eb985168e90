# Evaluate a PPO checkpoint on conditions (docs/evaluation.md) and check the acceptance criteria.
#   python recipes/evaluate_locomotion.py checkpoint=<run>/checkpoints/latest.pt
#   python recipes/evaluate_locomotion.py checkpoint=... export_dir=artifacts/nominal_policy
#   python recipes/evaluate_locomotion.py checkpoint=... \
#       'eval_conditions=[{name: rl_locked, joint_limit_scale: {RL: 0.0}, command: {vx: 0.4}}]'
checkpoint: ???
# Set names (configs/conditions/*.yaml), condition names or inline mappings. (Not called
# `conditions`: Hydra reserves that name for the configs/conditions/ folder.)
eval_conditions: [hardware, nominal_commands, locked_legs]
descriptions: [true, nominal]  # true (Oracle), nominal (No Adaptation), adaptable (the truth in the
                               # adapter's columns, canonical PD gains) or a condition's name
adapter: null             # an adapter checkpoint: adds the adaptive policy's row (`adaptive`);
                          # with descriptions=[] that row only (same trials as the others)
adapter_body: estimate    # estimate | nominal: feed the canonical body description instead of the
                          # adapter's trunk-mass estimate (ablation: the joint estimates alone)
trials: 100               # trials (envs) per condition, each its own draw from the band
num_steps: null           # default: one full episode (1000 steps, 20 s)
seed: 123                 # seeds the band's draws, sensor noise and random commands
band: {}                  # overrides of EvaluationBand (embodyrl/tasks/band.py); null: clean starts
failure:
  joint_speed_limit: 15.0 # rad/s: a trial fails when any joint exceeds it (null: off)
criteria:                 # condition: {metric: "<op> <threshold>"}, checked on the true description,
                          # or a condition set's name: criteria=nominal_commands (the walking criteria)
  nominal: {tracking_xy: ">= 0.7", survival: ">= 0.95"}
  fr_leg_0.3: {survival: ">= 0.8", progress_speed: ">= 0.25"}
  payload_5kg: {survival: ">= 0.8", progress_speed: ">= 0.25"}
export_dir: null          # write eval.json and MODEL_CARD.md (+ policy.pt etc. when new) here
lineage_parent: null      # where the checkpoint's init_from parent lives now, if it has moved since
                          # (e.g. the policy it started from left the folder this one takes over)
videos: []                # conditions to render as <export_dir or run dir>/<condition>.gif
video_steps: 250          # control steps per video (5 s)
notes: ""                 # the model card's opening paragraph
resume: null              # an interrupted run's folder: keep its eval_partial.json, measure the rest

hydra:
  run:
    dir: runs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
