"""Online embodiment adaptation inputs: the per-joint history window and its features."""

from embodyrl.adaptation.features import FEATURE_NAMES, NUM_FEATURES, step_features
from embodyrl.adaptation.history import HISTORY, HISTORY_MASK, HistoryWindow, StepFeatures

__all__ = [
    "FEATURE_NAMES",
    "HISTORY",
    "HISTORY_MASK",
    "NUM_FEATURES",
    "HistoryWindow",
    "StepFeatures",
    "step_features",
]
