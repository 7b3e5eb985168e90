"""Build the training and evaluation envs of a recipe from its config."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from torchrl.envs import Compose, RewardSum

from embodyrl.adaptation.history import HistoryWindow
from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.transformed import Go2TransformedEnv
from embodyrl.keys import EPISODE_REWARD, REWARD


def make_env(
    num_envs: int,
    seed: int,
    env_cfg: Mapping[str, Any] | None = None,
    randomization: Mapping[str, Any] | None = None,
    *,
    nthread: int | None = None,
) -> Go2TransformedEnv:
    """``Go2Env`` + optional ``EmbodimentRandomization`` + an episode-return counter (+ the
    interaction-history window when ``env_cfg`` sets ``history_window``).

    ``env_cfg`` overrides fields of :class:`Go2EnvConfig`; ``randomization`` holds the
    keyword arguments of :class:`~embodyrl.embodiment.EmbodimentRandomization` (``None``
    keeps the nominal robot).
    """
    cfg = dataclass_from_dict(Go2EnvConfig, env_cfg, "env")
    base = Go2Env(num_envs=num_envs, seed=seed, cfg=cfg, nthread=nthread)
    transforms = []
    randomization = to_plain(randomization)
    if randomization:
        from embodyrl.embodiment import EmbodimentRandomization

        transforms.append(EmbodimentRandomization(**randomization, seed=seed))
    transforms.append(RewardSum(in_keys=[REWARD], out_keys=[EPISODE_REWARD]))
    if cfg.history_window is not None:  # the implicit policy's input (env.history_window)
        transforms.append(HistoryWindow.for_env_config(cfg, cfg.history_window))
    return Go2TransformedEnv(base, Compose(*transforms))
