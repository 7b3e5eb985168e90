# How well the policy's own observations name a body without the description
# (docs/evaluation.md, "Identifiability from the policy's observations").
#   python recipes/identifiability.py checkpoint=artifacts/base_policy/policy.pt \
#       out_dir=artifacts/paper_eval
checkpoint: ???
out_dir: null                 # where identifiability.json goes (default: the run dir)
bodies: [description_probes, hardware, fr_leg_scales]  # conditions or sets with the reference's command
reference: nominal_forward    # the body every condition is told apart from
description: nominal          # what the policy is fed while rolling out: No Adaptation's states
windows: [1, 5, 20]           # consecutive steps per sample (20: the adapter's 0.4 s)
feature_sets: ["q, qdot, prev action", "q, qdot", "prev action"]
trials: 48                    # per body; 3/4 train the classifier, 1/4 are held out
steps: 300                    # control steps per trial (6 s)
skip: 50                      # the landing's first steps are left out
stride: 5                     # one window ends every this many steps
seed: 999                     # neither the test (123) nor the validation (2027) seed

hydra:
  run:
    dir: runs/identifiability/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
