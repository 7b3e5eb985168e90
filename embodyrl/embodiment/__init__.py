"""The embodiment: parameters, their observed description, randomisation and changes."""

from embodyrl.embodiment.description import describe, joint_structure
from embodyrl.embodiment.params import Embodiment, scaled_joint_range

__all__ = ["Embodiment", "describe", "joint_structure", "scaled_joint_range"]
