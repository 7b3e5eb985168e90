"""Online embodiment adaptation inputs: the per-joint history window and its features."""

from embodyrl.adaptation.features import FEATURE_NAMES, NUM_FEATURES, step_features
from embodyrl.adaptation.history import HistoryWindow, StepFeatures

__all__ = [
    "FEATURE_NAMES",
    "NUM_FEATURES",
    "HistoryWindow",
    "StepFeatures",
    "step_features",
]
