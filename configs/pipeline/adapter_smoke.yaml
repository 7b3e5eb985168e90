# An adapter pipeline in seconds (tests): a tiny collection and adapter run, RMA's second round.
name: adapter_smoke
run_dir: runs/pipelines/adapter_smoke
base_policy: base_policy
collect: [trajectories=10, steps=40, num_envs=5, batch_steps=20, "++grid.joint_limit_scales=[0.0,1.0]", "++grid.trunk_mass_offsets=[0.0]"]
train: [adapter_sl=smoke, logging.wandb_mode=disabled]
rounds: 2
round_data: adaptive
round_collect: [trajectories=10, steps=40, num_envs=5, batch_steps=20]
round_train: [adapter_sl=smoke, logging.wandb_mode=disabled]
