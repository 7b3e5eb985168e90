"""PPO training: typed configs, the trainer (``embodyrl.training.ppo.PPOTrainer``), its
checkpointable run state, resume rules, logged metrics, lr schedule and bf16 autocast."""
