"""Load a trained URMA policy from a PPO checkpoint, without the trainer around it."""

from __future__ import annotations

from pathlib import Path

from torchrl.modules import ProbabilisticActor

from embodyrl.checkpoint import load_checkpoint
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.modules.urma import URMAConfig, make_urma_actor


def load_policy(
    checkpoint: str | Path, *, trusted: bool = False
) -> tuple[ProbabilisticActor, dict]:
    """(the checkpoint's URMA actor in eval mode, the checkpoint dict).

    The checkpoint is read with the safe loader (:func:`embodyrl.checkpoint.load_checkpoint`);
    ``trusted=True`` is the explicit opt-in for old checkpoints that hold pickled objects.
    """
    state = load_checkpoint(checkpoint, trusted=trusted)
    if "actor" not in state or "config" not in state:
        raise ValueError(f"{checkpoint} is not a PPO checkpoint (no 'actor'/'config' entries)")
    model_cfg = dataclass_from_dict(URMAConfig, state["config"].get("model"), "model")
    actor = make_urma_actor(model_cfg)
    actor.load_state_dict(state["actor"])
    actor.eval()
    return actor, state
