"""``CommandConfig.axis_only_prob``: some commands move on one axis only (vx, vy or yaw rate),
so lateral walking and turning in place are trained; 0 (the default) draws as before."""

from __future__ import annotations

import pytest
import torch

from embodyrl.config_utils import dataclass_from_dict
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.commands import CommandSampler
from embodyrl.envs.config import CommandConfig

N = 6000


def _draw(n: int = N, seed: int = 0, **cfg) -> torch.Tensor:
    cfg = {"zero_prob": 0.0, "deadband": 0.0, **cfg}
    return CommandSampler(CommandConfig(**cfg)).sample(n, torch.Generator().manual_seed(seed))


def test_default_draws_the_same_stream_as_before():
    """Two draws per command (values, zero flag) and nothing else when the option is off."""
    cfg = CommandConfig()
    assert cfg.axis_only_prob == 0.0
    g, ref = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    cmd = CommandSampler(cfg).sample(50, g)
    low = torch.tensor([cfg.vx[0], cfg.vy[0], cfg.yaw_rate[0]])
    high = torch.tensor([cfg.vx[1], cfg.vy[1], cfg.yaw_rate[1]])
    expected = low + torch.rand(50, 3, generator=ref) * (high - low)
    expected = torch.where(expected.abs() < cfg.deadband, 0.0, expected)
    expected = expected.masked_fill(torch.rand(50, 1, generator=ref) < cfg.zero_prob, 0.0)
    torch.testing.assert_close(cmd, expected)
    assert torch.equal(g.get_state(), ref.get_state())


def test_probability_one_keeps_exactly_one_axis_each_chosen_uniformly():
    cmd = _draw(axis_only_prob=1.0)
    nonzero = cmd != 0
    assert nonzero.sum(-1).eq(1).all()
    share = nonzero.float().mean(0)
    torch.testing.assert_close(share, torch.full((3,), 1 / 3), atol=0.025, rtol=0)
    # the kept axis keeps its full range
    assert cmd[:, 0].min() < -0.9 and cmd[:, 0].max() > 0.9
    assert cmd[:, 1].min() < -0.45 and cmd[:, 1].max() > 0.45


def test_partial_probability_gives_that_share_of_single_axis_commands():
    single = (_draw(axis_only_prob=0.3) != 0).sum(-1).eq(1).float().mean()
    assert abs(single.item() - 0.3) < 0.03
    assert (_draw() != 0).sum(-1).eq(3).all()  # off: every axis moves (no deadband here)


@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_probability_outside_zero_one_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match="axis_only_prob"):
        CommandConfig(axis_only_prob=bad)


def test_env_commands_follow_the_option_from_a_config_mapping():
    cfg = dataclass_from_dict(
        Go2EnvConfig, {"commands": {"axis_only_prob": 1.0, "zero_prob": 0.0, "deadband": 0.0}}
    )
    env = Go2Env(64, seed=0, cfg=cfg, nthread=1)
    assert (env.reset()["command"] != 0).sum(-1).eq(1).all()
