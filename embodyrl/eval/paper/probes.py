"""Per-step records an experiment keeps besides the trial metrics: the changed quantity's
estimate and truth (``abrupt``) and the feet's ground contact (``gaits``)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from embodyrl.envs.description import column_indices
from embodyrl.eval.rollout import base_go2
from embodyrl.keys import (
    BODY_DESCRIPTION,
    EST_BODY_DESCRIPTION,
    EST_JOINT_PARAMS,
    JOINT_DESCRIPTION,
)
from embodyrl.robots.go2 import LEG_NAMES

RECORD = "eval_change"
MASS_EST, MASS_TRUE = (RECORD, "mass_est"), (RECORD, "mass_true")
WIDTH_EST, WIDTH_TRUE = (RECORD, "fr_width_est"), (RECORD, "fr_width_true")
FOOT_CONTACT = ("eval_gait", "foot_contact")
FR = LEG_NAMES.index("FR")
FR_JOINTS = slice(3 * FR, 3 * FR + 3)


class ChangeRecord(TensorDictModuleBase):
    """After an adaptive policy: the trunk-mass estimate and truth (body description units)
    and, for an explicit adapter, the FR leg's mean joint-range width, estimated and true."""

    in_keys = [BODY_DESCRIPTION, EST_BODY_DESCRIPTION, JOINT_DESCRIPTION]
    out_keys = [MASS_EST, MASS_TRUE]

    def __init__(self, columns: tuple[str, ...] | None) -> None:
        super().__init__()
        self.columns = columns
        if columns is not None:
            self.in_keys = [*self.in_keys, EST_JOINT_PARAMS]
            self.out_keys = [*self.out_keys, WIDTH_EST, WIDTH_TRUE]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        td.set(MASS_EST, td.get(EST_BODY_DESCRIPTION)[..., :1].float())
        td.set(MASS_TRUE, td.get(BODY_DESCRIPTION)[..., :1].float())
        if self.columns is not None:
            lo, hi = (list(self.columns).index(c) for c in ("range_min", "range_max"))
            est = td.get(EST_JOINT_PARAMS)[..., FR_JOINTS, :]
            td.set(WIDTH_EST, (est[..., hi] - est[..., lo]).mean(-1, keepdim=True).float())
            lo, hi = column_indices(("range_min", "range_max"))
            true = td.get(JOINT_DESCRIPTION)[..., FR_JOINTS, :]
            td.set(WIDTH_TRUE, (true[..., hi] - true[..., lo]).mean(-1, keepdim=True).float())
        return td


class FootContact(Transform):
    """Copies the base env's foot contacts [N, 4] (FL, FR, RL, RR) after every reset and step."""

    def _record(self, td: TensorDictBase) -> TensorDictBase:
        td.set(FOOT_CONTACT, base_go2(self.container)._foot_contact.clone().float())
        return td

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._record(next_tensordict)

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._record(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        observation_spec[FOOT_CONTACT] = Unbounded(
            shape=(*shape, len(LEG_NAMES)), dtype=torch.float32
        )
        return observation_spec


__all__ = [
    "ChangeRecord",
    "FOOT_CONTACT",
    "FootContact",
    "MASS_EST",
    "MASS_TRUE",
    "WIDTH_EST",
    "WIDTH_TRUE",
]
