"""The embodiment: randomisation, curriculum and changes over ``Go2Env``.

The parameters (``Embodiment``, ``scaled_joint_range``) and their observed description
(``describe``, ``joint_structure``) live in :mod:`embodyrl.envs`, below this package; they are
re-exported here for existing imports.
"""

from embodyrl.embodiment.curriculum import Curriculum
from embodyrl.embodiment.fixed import embodiment_grid, fixed_embodiment, grid_size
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
from embodyrl.envs.body import Embodiment, scaled_joint_range
from embodyrl.envs.description import describe, joint_structure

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
