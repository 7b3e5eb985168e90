"""Training utilities: checkpoints (``embodyrl.training.checkpoint``) and training loops."""
