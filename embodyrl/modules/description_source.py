"""Description sources: modules that decide which body description the policy is given.

Placed before a policy (``TensorDictSequential(source, policy)``), a :class:`DescriptionSource`
overwrites ``("embodiment", "joint_description")`` and ``("embodiment", "body_description")``
with a fixed description, e.g. the canonical Go2's (:func:`nominal_description_source`: the
paper's *No Adaptation* baseline) or another condition's. The *Oracle* needs no source: the
env already reports the true description. :class:`AdaptableTruthSource` keeps the truth in the
columns an explicit adapter estimates and the canonical Go2's everywhere else: the best input
an explicit adapter could give the policy.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from embodyrl.envs import Go2Env
from embodyrl.keys import BODY_DESCRIPTION, JOINT_DESCRIPTION
from embodyrl.modules.adaptive_policy import ExplicitDescription, canonical_joint_description


class DescriptionSource(TensorDictModuleBase):
    """Writes one fixed description (joint [J, D_joint], body [D_body]) into every row."""

    in_keys: list = []
    out_keys = [JOINT_DESCRIPTION, BODY_DESCRIPTION]

    def __init__(self, joint_description: torch.Tensor, body_description: torch.Tensor) -> None:
        super().__init__()
        joint = torch.as_tensor(joint_description, dtype=torch.float32)
        body = torch.as_tensor(body_description, dtype=torch.float32)
        if joint.dim() != 2 or body.dim() != 1:
            raise ValueError(
                "a description source needs one joint description [J, D] and one body "
                f"description [D]; got shapes {tuple(joint.shape)} and {tuple(body.shape)}"
            )
        self.register_buffer("joint_description", joint.clone())
        self.register_buffer("body_description", body.clone())

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        batch = tensordict.batch_size
        tensordict.set(JOINT_DESCRIPTION, self.joint_description.expand(*batch, -1, -1).clone())
        tensordict.set(BODY_DESCRIPTION, self.body_description.expand(*batch, -1).clone())
        return tensordict


class AdaptableTruthSource(TensorDictModuleBase):
    """The env's true joint description with every column an explicit adapter does not
    estimate (structure, velocity limit, Kp, Kd) replaced by ``canonical`` [J, D]'s; the body
    description is kept. So a probe with it separates what knowing the adapter's targets is
    worth from what the Oracle gains by also knowing the PD gains. The completion is the
    adaptive policy's own (:class:`~embodyrl.modules.adaptive_policy.ExplicitDescription`)."""

    in_keys = [JOINT_DESCRIPTION]
    out_keys = [JOINT_DESCRIPTION]

    def __init__(self, canonical: torch.Tensor) -> None:
        super().__init__()
        canonical = torch.as_tensor(canonical, dtype=torch.float32)
        if canonical.dim() != 2:
            raise ValueError(
                f"canonical must be one joint description [J, D], got {tuple(canonical.shape)}"
            )
        self.complete = ExplicitDescription(canonical)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        true = tensordict.get(JOINT_DESCRIPTION)
        params = true.index_select(-1, self.complete.columns)
        tensordict.set(JOINT_DESCRIPTION, self.complete(params).to(true.dtype))
        return tensordict


def description_source_of(env: Go2Env, env_index: int = 0) -> DescriptionSource:
    """A source that gives every env the description env ``env_index`` of ``env`` has now."""
    joint, body = env.description()
    return DescriptionSource(joint[env_index], body[env_index])


def nominal_description_source() -> DescriptionSource:
    """The canonical Go2's description (the paper's *No Adaptation* input)."""
    return description_source_of(Go2Env(num_envs=1, seed=0, nthread=1))


def adaptable_truth_source() -> AdaptableTruthSource:
    """:class:`AdaptableTruthSource` completed with the canonical Go2's columns (the same
    completion the adaptive policy gives its explicit estimate)."""
    return AdaptableTruthSource(canonical_joint_description())


__all__ = [
    "AdaptableTruthSource",
    "DescriptionSource",
    "adaptable_truth_source",
    "description_source_of",
    "nominal_description_source",
]
