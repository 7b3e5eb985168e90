"""Training: PPO (typed configs, the trainer ``embodyrl.training.ppo.PPOTrainer``, its
checkpointable run state, resume rules, logged metrics, lr schedule and bf16 autocast) and the
adapter's supervised loop (``embodyrl.training.adapter_sl.train_adapter``)."""
