"""Evaluation utilities: rollouts, metrics and plots (``embodyrl.eval.plots``)."""
