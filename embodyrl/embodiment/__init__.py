"""The embodiment: parameters, their observed description, randomisation and changes."""

from embodyrl.embodiment.curriculum import Curriculum
from embodyrl.embodiment.description import describe, joint_structure
from embodyrl.embodiment.fixed import embodiment_grid, fixed_embodiment, grid_size
from embodyrl.embodiment.params import Embodiment, scaled_joint_range
from embodyrl.embodiment.randomization import EmbodimentRandomization
from embodyrl.embodiment.sampler import TermSampler
from embodyrl.embodiment.schedule import ChangeSchedule, EmbodimentChange
from embodyrl.embodiment.terms import (
    TERM_NAMES,
    JointLimitTerm,
    PushTerm,
    Term,
    default_terms,
    make_terms,
)

__all__ = [
    "TERM_NAMES",
    "ChangeSchedule",
    "Curriculum",
    "Embodiment",
    "EmbodimentChange",
    "EmbodimentRandomization",
    "JointLimitTerm",
    "PushTerm",
    "Term",
    "TermSampler",
    "default_terms",
    "describe",
    "embodiment_grid",
    "fixed_embodiment",
    "grid_size",
    "joint_structure",
    "make_terms",
    "scaled_joint_range",
]
