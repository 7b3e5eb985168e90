"""HistoryWindow: window contents, masks across partial resets, collectors, rollouts, specs."""

import re

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import Composite, Unbounded
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import check_env_specs

from embodyrl.adaptation import FEATURE_NAMES, HistoryWindow, StepFeatures
from embodyrl.adaptation.features import step_features
from embodyrl.envs.config import Go2EnvConfig, ObservationScales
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


class ScriptedStates(EnvBase):
    """One env whose observations are scripted: at step t (0 at reset) joint j reads
    joint_state = [0.1 (t + 1), -(j + 1), 0.4] and body_state = [1, ..., 9] + 10 t."""

    def __init__(self):
        super().__init__(batch_size=torch.Size([1]))
        self.t = 0
        self.observation_spec = Composite(
            joint_state=Unbounded(shape=(1, 12, 3)), body_state=Unbounded(shape=(1, 9)), shape=(1,)
        )
        self.action_spec = Unbounded(shape=(1, 12))
        self.reward_spec = Unbounded(shape=(1, 1))

    def _obs(self):
        joint = torch.stack(
            [
                torch.full((12,), 0.1 * (self.t + 1)),
                -torch.arange(1.0, 13.0),
                torch.full((12,), 0.4),
            ],
            -1,
        )
        body = torch.arange(1.0, 10.0) + 10 * self.t
        false = torch.zeros(1, 1, dtype=torch.bool)
        return TensorDict(
            {
                "joint_state": joint[None],
                "body_state": body[None],
                "done": false,
                "terminated": false.clone(),
                "truncated": false.clone(),
            },  # fmt: skip
            batch_size=[1],
        )

    def _reset(self, tensordict=None, **kwargs):
        self.t = 0
        return self._obs()

    def _step(self, tensordict):
        self.t += 1
        return self._obs().set("reward", torch.zeros(1, 1))

    def _set_seed(self, seed):
        pass


def scripted(window: HistoryWindow, steps: int) -> TensorDict:
    """The observation after ``steps`` steps of :class:`ScriptedStates` seen through ``window``."""
    env = TransformedEnv(ScriptedStates(), window)
    td = env.reset()
    for _ in range(steps):
        td = env.step(td.set("action", torch.zeros(1, 12)))["next"]
    return td


def test_each_derived_feature_against_a_hand_computation():
    """action_scale 0.25 and joint_pos_scale 2 (not the defaults): tracking error =
    0.25 * 0.4 - 0.1 (t + 1) / 2 = 0.05, 0.0, -0.05 at t = 0, 1, 2 (positive while the PD
    target is ahead of the joint); gravity x, y are body_state[6:8] = 7, 8 (+10 t); the
    trunk rates x, y are body_state[0:2] = 1, 2 (+10 t); all the same on every joint."""
    td = scripted(HistoryWindow(3, action_scale=0.25, joint_pos_scale=2.0), steps=2)
    window = td[HISTORY][0]  # [J, T, 8], oldest step first: t = 0, 1, 2
    assert td[HISTORY_MASK].tolist() == [[True, True, True]]
    expected = {
        "joint_pos": [0.1, 0.2, 0.3],
        "prev_action": [0.4, 0.4, 0.4],
        "tracking_error": [0.05, 0.0, -0.05],
        "gravity_x": [7.0, 17.0, 27.0],
        "gravity_y": [8.0, 18.0, 28.0],
        "ang_vel_x": [1.0, 11.0, 21.0],
        "ang_vel_y": [2.0, 12.0, 22.0],
    }
    for name, values in expected.items():
        got = window[..., FEATURE_NAMES.index(name)]
        torch.testing.assert_close(got, torch.tensor(values).expand(12, 3), msg=name)
    joint_vel = window[..., FEATURE_NAMES.index("joint_vel")]
    torch.testing.assert_close(joint_vel, -torch.arange(1.0, 13.0)[:, None].expand(12, 3))


def test_steps_before_the_episode_are_zeros_and_the_per_step_keys_are_dropped():
    """Window 4 after one step: two steps exist (joint_pos 0.1, 0.2), the two before the
    episode are zeros (not copies of the first frame) and masked."""
    td = scripted(HistoryWindow(4), steps=1)
    expected = torch.tensor([0.0, 0.0, 0.1, 0.2]).expand(12, 4)
    torch.testing.assert_close(td[HISTORY][0, :, :, 0], expected)
    assert torch.all(td[HISTORY][0, :, :2] == 0)
    assert td[HISTORY_MASK].tolist() == [[False, False, True, True]]
    assert not {"history_frame", "history_valid"} & set(td.keys())


def test_the_default_window_is_20_steps_and_one_step_is_allowed():
    assert HistoryWindow().window == 20
    assert scripted(HistoryWindow(), steps=0)[HISTORY].shape == (1, 12, 20, 8)
    one = scripted(HistoryWindow(1), steps=1)  # only this step's frame: joint_pos 0.2
    assert HistoryWindow(1).window == 1 and one[HISTORY_MASK].tolist() == [[True]]
    torch.testing.assert_close(one[HISTORY][0, :, 0, 0], torch.full((12,), 0.2))


def test_for_env_config_takes_the_env_scales():
    """action_scale 0.5, joint_pos scale 4: tracking error = 0.5 * 0.4 - 0.1 (t + 1) / 4 =
    0.175, 0.15 at t = 0, 1."""
    cfg = Go2EnvConfig(action_scale=0.5, obs_scales=ObservationScales(joint_pos=4.0))
    window = HistoryWindow.for_env_config(cfg, window=2)
    assert window.window == 2
    td = scripted(window, steps=1)
    error = td[HISTORY][0, :, :, FEATURE_NAMES.index("tracking_error")]
    torch.testing.assert_close(error, torch.tensor([0.175, 0.15]).expand(12, 2))
    assert HistoryWindow.for_env_config(cfg).window == 20


def test_step_features_declares_its_keys_and_keeps_any_batch():
    """Batch [2, 3] (e.g. several batched envs): the frame is [2, 3, J, 1, 8]."""
    transform = StepFeatures(0.3, 1.0)
    assert transform.in_keys == ["joint_state", "body_state"]
    assert transform.out_keys == ["history_frame", "history_valid"]
    td = TensorDict(
        {"joint_state": torch.randn(2, 3, 12, 3), "body_state": torch.randn(2, 3, 9)}, [2, 3]
    )
    out = transform._call(td)
    assert out["history_frame"].shape == (2, 3, 12, 1, 8)
    assert out["history_valid"].shape == (2, 3, 1) and bool(out["history_valid"].all())


@pytest.mark.parametrize(
    ("joint", "body"), [((2, 12, 4), (2, 9)), ((2, 12, 3), (2, 8)), ((2, 12, 2), (2, 10))]
)
def test_step_features_rejects_a_wrong_last_dimension_naming_both_shapes(joint, body):
    shown = f"got {joint} and {body}"
    with pytest.raises(ValueError, match=re.escape(shown)):
        step_features(torch.zeros(joint), torch.zeros(body), 0.3)


def test_step_features_stay_on_the_observations_device():
    """The meta device (placement without data) stands in for a GPU here."""
    td = TensorDict(
        {
            "joint_state": torch.zeros(2, 12, 3, device="meta"),
            "body_state": torch.zeros(2, 9, device="meta"),
        },
        [2],
    )
    out = StepFeatures(0.3, 1.0)._call(td)
    assert out["history_frame"].device.type == out["history_valid"].device.type == "meta"
