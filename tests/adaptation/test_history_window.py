"""HistoryWindow: window contents, masks across partial resets, collectors, rollouts, specs."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs.utils import check_env_specs

from embodyrl.adaptation import FEATURE_NAMES, HistoryWindow, StepFeatures
from embodyrl.adaptation.features import step_features
from embodyrl.keys import HISTORY, HISTORY_MASK
from embodyrl.tasks.factory import make_env

T = 5


def _env(num_envs=4, episode_length=1000, window=T, env_cfg=None):
    env = make_env(num_envs, 0, {"episode_length": episode_length, **(env_cfg or {})}, nthread=1)
    env.append_transform(HistoryWindow(window))
    return env


def _step(env, td):
    td["action"] = 0.3 * torch.randn(env.batch_size[0], 12)
    _, td = env.step_and_maybe_reset(td)
    return td


def test_eight_named_features():
    assert len(FEATURE_NAMES) == 8
    assert FEATURE_NAMES[:3] == ("joint_pos", "joint_vel", "prev_action")


def test_window_shifts_by_one_step_and_newest_frame_is_this_observation():
    env = _env()
    td = env.reset()
    assert td[HISTORY].shape == (4, 12, T, 8) and td[HISTORY_MASK].shape == (4, T)
    assert td[HISTORY_MASK].tolist() == [[False] * (T - 1) + [True]] * 4
    assert torch.all(td[HISTORY][:, :, :-1] == 0)
    for _ in range(T + 2):
        before = td[HISTORY].clone()
        td = _step(env, td)
        assert torch.equal(td[HISTORY][:, :, :-1], before[:, :, 1:])
        newest = step_features(td["joint_state"], td["body_state"], env.base_env.cfg.action_scale)
        assert torch.equal(td[HISTORY][:, :, -1], newest)
    assert bool(td[HISTORY_MASK].all())


def test_partial_reset_restarts_only_the_reset_env():
    env = _env()
    td = env.reset()
    for _ in range(T + 1):
        td = _step(env, td)
    before = td.clone()
    reset = torch.tensor([False, False, False, True]).unsqueeze(-1)
    out = env.reset(td.set("_reset", reset))
    for i in range(3):  # envs 0-2: window and mask untouched
        assert torch.equal(out[HISTORY][i], before[HISTORY][i])
        assert bool(out[HISTORY_MASK][i].all())
    assert out[HISTORY_MASK][3].tolist() == [False] * (T - 1) + [True]
    assert torch.all(out[HISTORY][3, :, :-1] == 0)
    newest = step_features(out["joint_state"][3], out["body_state"][3], 0.3)
    assert torch.equal(out[HISTORY][3, :, -1], newest)
    # one more step: envs 0-2 shift as usual, env 3 now has two valid steps
    stepped = _step(env, out)
    assert torch.equal(stepped[HISTORY][:3, :, :-1], out[HISTORY][:3, :, 1:])
    assert stepped[HISTORY_MASK][3].sum() == 2


def test_mask_counts_the_episode_steps_in_rollout_and_collector():
    env = _env(num_envs=3, episode_length=7)
    ro = env.rollout(20, break_when_any_done=False)
    steps = ro["step_count"][..., 0]
    assert bool((steps == 0).any()) and bool((steps > 0).any())  # episodes restarted
    assert torch.equal(ro[HISTORY_MASK].sum(-1), (steps + 1).clamp(max=T))

    collector = Collector(env, None, frames_per_batch=3 * 10, total_frames=3 * 20)
    for batch in collector:
        steps = batch["step_count"][..., 0]
        assert batch[HISTORY].shape == (3, 10, 12, T, 8)
        assert torch.equal(batch[HISTORY_MASK].sum(-1), (steps + 1).clamp(max=T))
        padded = ~batch[HISTORY_MASK][:, :, None, :, None].expand_as(batch[HISTORY])
        assert torch.all(batch[HISTORY][padded] == 0)
    collector.shutdown()


def test_check_env_specs_passes():
    check_env_specs(_env(num_envs=2), seed=0)


def test_features_read_only_the_noisy_policy_observations():
    """Only joint_state and body_state are read (a tensordict holding nothing else
    suffices), and with sensor noise on the window carries the noisy observation, not the
    physics truth."""
    only = TensorDict({"joint_state": torch.randn(2, 12, 3), "body_state": torch.randn(2, 9)}, [2])
    out = StepFeatures(0.3, 1.0)._call(only.clone())
    assert out["history_frame"].shape == (2, 12, 1, 8)

    env = _env(num_envs=2, env_cfg={"sensor_noise": {"enabled": True}})
    td = _step(env, env.reset())
    base = env.base_env
    truth = base.physics_state()["joint_pos"] - base.body.nominal
    assert torch.equal(td[HISTORY][:, :, -1, 0], td["joint_state"][..., 0])
    assert not torch.allclose(td[HISTORY][:, :, -1, 0], truth, atol=1e-4)


@pytest.mark.parametrize("window", [0, -3, 2.5, True])
def test_bad_window_is_rejected(window):
    with pytest.raises(ValueError, match="window must be an integer"):
        HistoryWindow(window)
