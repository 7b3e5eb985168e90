"""``HistoryWindow``: the adapter's input, a per-joint window of the last T steps' features.

Built from TorchRL's ``CatFrames`` (:class:`MaskedCatFrames`, whose resets are masked writes):
a small transform writes each step's ``[N, J, 1, 8]`` feature frame
(:func:`~embodyrl.adaptation.features.step_features`) and a ``[N, 1]`` "this step exists"
flag, two ``CatFrames`` with constant (zero / False) padding stack the last T of each along
the time axis, and the per-step keys are dropped again. ``CatFrames`` refills only the envs
named by ``_reset``, so a reset env's window restarts (its mask becomes
``[False, ..., False, True]``) and no other env's window moves.

Output (batch [N]): ``keys.HISTORY`` [N, J, T, 8] float32, oldest step first, zeros before
the episode start; ``keys.HISTORY_MASK`` [N, T] bool, False where the step precedes the
episode.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Binary, Composite, Unbounded
from torchrl.envs import CatFrames, Compose, ExcludeTransform, Transform

from embodyrl.adaptation.features import NUM_FEATURES, step_features
from embodyrl.envs.config import Go2EnvConfig
from embodyrl.envs.sync_free import where_rows
from embodyrl.keys import BODY_STATE, HISTORY, HISTORY_MASK, JOINT_STATE

_FRAME = "history_frame"
_VALID = "history_valid"
_DEFAULTS = Go2EnvConfig()


class StepFeatures(Transform):
    """Writes this step's feature frame ``[N, J, 1, 8]`` and a True flag ``[N, 1]``."""

    def __init__(self, action_scale: float, joint_pos_scale: float) -> None:
        super().__init__(in_keys=[JOINT_STATE, BODY_STATE], out_keys=[_FRAME, _VALID])
        self.action_scale = float(action_scale)
        self.joint_pos_scale = float(joint_pos_scale)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        joint_state = next_tensordict.get(JOINT_STATE)
        frame = step_features(
            joint_state, next_tensordict.get(BODY_STATE), self.action_scale, self.joint_pos_scale
        )
        next_tensordict.set(_FRAME, frame.unsqueeze(-2))
        shape = (*next_tensordict.batch_size, 1)
        valid = torch.ones(shape, dtype=torch.bool, device=joint_state.device)
        next_tensordict.set(_VALID, valid)
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        joint = observation_spec[JOINT_STATE]
        shape, device = observation_spec.shape, observation_spec.device
        observation_spec[_FRAME] = Unbounded(
            shape=(*joint.shape[:-1], 1, NUM_FEATURES), dtype=torch.float32, device=device
        )
        observation_spec[_VALID] = Binary(n=1, shape=(*shape, 1), dtype=torch.bool, device=device)
        return observation_spec


class MaskedCatFrames(CatFrames):
    """``CatFrames`` with constant padding whose (partial) resets are masked writes: the reset
    envs' windows restart as in ``CatFrames``, without its host reads (``_reset.all()``, bool
    indexing), so that a sync-free env resetting with its done mask at every step (docs/gpu.md)
    waits for nothing."""

    def _call(self, next_tensordict: TensorDictBase, _reset=None) -> TensorDictBase:
        if _reset is None or self.padding != "constant":
            return super()._call(next_tensordict, _reset)
        mask = _reset.reshape(next_tensordict.batch_size)
        for in_key, out_key in zip(self.in_keys, self.out_keys, strict=True):
            data, name = next_tensordict.get(in_key), f"_cat_buffers_{in_key}"
            buffer = getattr(self, name)
            if isinstance(buffer, torch.nn.parameter.UninitializedBuffer):
                buffer = self._make_missing_buffer(data, name)
            fresh = torch.full_like(buffer, self.padding_value)
            last = (slice(None),) * (buffer.dim() + self.dim) + (slice(-data.size(self.dim), None),)
            fresh[last] = data
            buffer.copy_(where_rows(mask, fresh, buffer))
            next_tensordict.set(out_key, buffer.clone())
        return next_tensordict


class HistoryWindow(Compose):
    """Per-joint history of the last ``window`` steps (see the module docstring).

    Args:
        window: T, the number of steps in the window (the paper's 20 = 0.4 s at 50 Hz).
        action_scale: the env's ``cfg.action_scale`` (rad per action unit).
        joint_pos_scale: the env's ``cfg.obs_scales.joint_pos``.
    """

    def __init__(
        self,
        window: int = 20,
        action_scale: float = _DEFAULTS.action_scale,
        joint_pos_scale: float = _DEFAULTS.obs_scales.joint_pos,
    ) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"window must be an integer >= 1, got {window!r}")
        super().__init__(
            StepFeatures(action_scale, joint_pos_scale),
            MaskedCatFrames(window, -2, in_keys=[_FRAME], out_keys=[HISTORY], padding="constant"),
            MaskedCatFrames(
                window, -1, in_keys=[_VALID], out_keys=[HISTORY_MASK], padding="constant"
            ),
            ExcludeTransform(_FRAME, _VALID),
        )
        self.window = window

    @classmethod
    def for_env_config(cls, cfg: Go2EnvConfig, window: int = 20) -> HistoryWindow:
        """A window whose features use ``cfg``'s action and joint-position scales."""
        return cls(window, cfg.action_scale, cfg.obs_scales.joint_pos)
