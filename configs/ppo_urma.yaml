# PPO for URMA on the Go2. Override anything on the command line, e.g.
#   python recipes/ppo_urma.py preset=nominal num_envs=2048 ppo.lr=5e-4
#   python recipes/ppo_urma.py resume=runs/ppo_urma/<run>/checkpoints/latest.pt
defaults:
  - _self_
  - preset: null            # smoke | nominal | embodiment
  - pipeline: null          # base_policy | adapter_explicit | adapter_latent | smoke ...
  - override hydra/job_logging: stdout  # no <job>.log file: a resume into a read-only run
                                        # folder fails with the trainer's clear error

seed: 0
run_name: ppo_urma
num_envs: 1024
steps_per_env: 24           # frames per iteration = num_envs * steps_per_env
total_frames: 30_000_000
max_minutes: 15             # stop (and checkpoint) after this much wall-clock, all sessions
                            # (null: no cap); the bar and its ETA follow whichever limit binds
stop_at_criteria: false     # also stop at the first evaluation that meets eval.criteria
threads: null               # torch threads (default: all cores)
resume: null                # path to a checkpoint to continue from (same run, same logs)
init_from: null             # path to a checkpoint whose actor/critic start a new run

env: {}                     # overrides of embodyrl.envs.Go2EnvConfig
randomization: null         # kwargs of embodyrl.embodiment.EmbodimentRandomization (null: nominal Go2)
model:                      # overrides of embodyrl.modules.URMAConfig; sized for a 2-core CPU
  latent_dim: 32            # (the reference sizes, URMAConfig's defaults, learn ~4x slower)
  mask_dim: 32
  core_sizes: [256, 128, 64]
  decoder_hidden: 64
  critic_sizes: [256, 128, 64]
implicit: null              # the implicit policy instead of URMA (preset=implicit): overrides
                            # of embodyrl.modules.implicit.ImplicitConfig; needs env.history_window

ppo:
  epochs: 3
  minibatches: 4
  lr: 1.0e-3
  lr_schedule: adaptive     # adaptive | linear | constant
  target_kl: 0.01
  min_lr: 1.0e-5
  max_lr: 1.0e-2
  clip_epsilon: 0.2
  clip_value: 0.2
  entropy_coeff: 0.01
  critic_coeff: 1.0
  gamma: 0.99
  lmbda: 0.95
  max_grad_norm: 1.0
  bf16_learn: auto          # bfloat16 autocast in the PPO update: auto = only on CPUs with AMX /
  bf16_collect: auto        # AVX512-BF16 (elsewhere bf16 is slower); see benchmarks/ppo_throughput.py

eval:
  every: 25                 # iterations between deterministic evaluations (0: never)
  num_envs: 64
  steps: 1000
  conditions: []            # also evaluate these (embodyrl.eval.conditions), e.g. [fr_leg_0.3]
  video: false              # log a GIF of one eval episode (headless MuJoCo rendering)
  video_condition: null     # which eval env it shows (null: nominal)
  video_steps: 250          # control steps (5 s), rendered every 2nd step
  criteria: null            # a condition set whose criteria each evaluation checks (and evaluates
                            # its conditions), e.g. nominal_commands: the walking criteria

checkpoint:
  every: 10                 # iterations between checkpoints (also one before the first, one at the end)
  keep_last: 3
  keep_every: null          # also keep every checkpoint whose iteration is a multiple of this, for good

blowup:                     # physics blow-ups (env resets per env step)
  warn_rate: 0.01           # warn when an iteration reaches this rate
  fail_after: 20            # stop (after a checkpoint) when it persists this many iterations (0: never)

logging:
  project: embodyrl
  wandb_mode: offline       # offline | online | disabled

hydra:
  run:                      # a resumed run stays in its own folder (resolvers: recipes/ppo_urma.py)
    dir: ${resumed_dir:${resume},runs/${run_name}/${now:%Y-%m-%d_%H-%M-%S}}
  output_subdir: ${unless_resume:${resume},.hydra}
  job:
    chdir: false
