"""``Go2TransformedEnv``: TorchRL's ``TransformedEnv`` with partial resets that read nothing to
the host when its ``Go2Env`` is sync-free (docs/gpu.md).

TorchRL's ``maybe_reset`` (called by the collector after every step) asks ``done.any()`` on the
host and checks the reset's output with more host reads. For a sync-free env this class resets
with the done mask as ``_reset`` at every step instead: the env and its transforms reset the
masked envs with device ops and leave the others as they are, and the reset values are merged
in with ``where`` (no scalar made from host data either). Any other env takes TorchRL's path
unchanged.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import TransformedEnv

from embodyrl import keys
from embodyrl.envs.sync_free import where_rows


class Go2TransformedEnv(TransformedEnv):
    """A ``TransformedEnv`` whose resets after a step are masked device ops when the base env
    has ``sync_free`` set."""

    def maybe_reset(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not getattr(self.base_env, "sync_free", False):
            return super().maybe_reset(tensordict)
        done = tensordict.get(keys.DONE)
        tensordict.set(keys.RESET, done.clone())
        reset = self._reset(tensordict.select(*self.reset_keys))
        tensordict.pop(keys.RESET)
        mask = done.reshape(tensordict.shape)
        for key, value in reset.items(include_nested=True, leaves_only=True):
            old = tensordict.get(key, None)
            old = torch.zeros_like(value) if old is None else old  # (TorchRL pads with 0 too)
            tensordict.set(key, where_rows(mask, value, old))
        return tensordict


__all__ = ["Go2TransformedEnv"]
