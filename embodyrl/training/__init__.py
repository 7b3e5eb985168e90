"""Training utilities: checkpoints (``embodyrl.checkpoint``) and training loops."""
