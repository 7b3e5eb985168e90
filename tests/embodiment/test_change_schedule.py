"""Abrupt changes: physical effect and description at exactly the scheduled step, a locked
leg that holds while the policy pushes against it, payload changes, repetition in every
episode, and changes that do not fit the env."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import step_mdp

from embodyrl.embodiment import EmbodimentChange, EmbodimentRandomization, fixed_embodiment
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.description import MASS_SCALE
from embodyrl.robots.go2 import constants as go2

FR = slice(3, 6)  # the front-right leg's joints
RANGE_COLS = slice(11, 13)  # joint range columns of the description


def make(changes, n: int = 2, terms=None, episode_length: int = 1000) -> TransformedEnv:
    t = EmbodimentRandomization(terms or fixed_embodiment(), schedule=changes, seed=0)
    cfg = Go2EnvConfig(episode_length=episode_length)
    return TransformedEnv(Go2Env(n, seed=0, cfg=cfg, nthread=1), t)


def run(env: TransformedEnv, steps: int, action=None):
    """Step by hand, recording (step_count, next tensordict, joint positions) per step."""
    n = env.batch_size[0]
    td, out = env.reset(), []
    for k in range(steps):
        a = torch.zeros(n, 12) if action is None else action(k)
        td = env.step(td.set("action", a))
        out.append(
            (
                int(td["next", "step_count"][0]),
                td["next"].clone(),
                env.base_env.sim.qpos[:, 7:].clone(),
            )
        )
        td = step_mdp(td)
    return out


def test_change_acts_and_shows_at_exactly_the_scheduled_step():
    k = 10
    env = make([EmbodimentChange(k, env_ids=[0], joint_limit_scale={"FR": 0.2})])
    pushing = torch.zeros(2, 12)
    pushing[:, FR] = 4.0
    trace = run(env, 14, lambda i: pushing)
    full = torch.tensor(go2.JOINT_RANGES)[FR] / torch.pi
    for step, nxt, q in trace:
        scale = nxt["embodiment", "joint_limit_scale"][:, 1]
        desc = nxt["embodiment", "joint_description"][:, FR, RANGE_COLS]
        if step < k:  # envs 0 and 1 are twins until the change
            assert scale.eq(1.0).all() and torch.allclose(desc[0], full)
            assert torch.equal(q[0], q[1]), step
        else:
            assert scale.tolist() == pytest.approx([0.2, 1.0])
            assert not torch.allclose(desc[0], full) and torch.allclose(desc[1], full)
        if step == k:  # the physics of this very step already differs
            assert not torch.equal(q[0], q[1])


def test_locked_leg_holds_while_the_policy_pushes_against_it():
    env = make([EmbodimentChange(1, env_ids=[0], joint_limit_scale={"FR": 0.0})])

    def flail(i: int) -> torch.Tensor:  # full-scale pushes on the front-right leg, both ways
        a = torch.zeros(2, 12)
        a[:, FR] = 4.0 if (i // 5) % 2 else -4.0
        return a

    trace = run(env, 60, flail)
    lock = env.base_env.body.joint_range[0, FR]
    assert torch.allclose(lock[:, 0], lock[:, 1])  # a locked joint: a point range
    assert torch.allclose(lock[:, 0], torch.tensor(go2.HOME_POSE[3:6]))
    deviation = torch.stack([(q[:, FR] - lock[:, 0]).abs().amax(-1) for _, _, q in trace])
    # MuJoCo's joint limits are soft: a few hundredths of a radian under load
    assert deviation[:, 0].max() < 0.05
    assert deviation[:, 1].max() > 0.5  # the same pushes move the intact twin's leg far


def test_payload_change_and_repetition_in_every_episode():
    k, length = 3, 6
    env = make([EmbodimentChange(k, trunk_mass_offset=5.0)], episode_length=length)
    n = 2
    policy = lambda td: td.set("action", torch.zeros(n, 12))  # noqa: E731
    data = env.rollout(2 * length, policy, break_when_any_done=False)
    offset = data["next", "embodiment", "trunk_mass_offset"][0, :, 0]
    body = data["next", "embodiment", "body_description"][0, :, 0]
    expected = torch.tensor([0, 0, 5, 5, 5, 5] * 2, dtype=torch.float32)
    assert torch.equal(offset, expected)  # the reset restores the nominal, step 3 adds it again
    assert torch.allclose(body, expected / MASS_SCALE)
    assert env.base_env.sim.models[1].body_mass[1] == pytest.approx(go2.TRUNK_MASS + 5.0)


def test_push_change_and_per_env_values():
    change = EmbodimentChange(2, env_ids=[1, 0], trunk_mass_offset=[1.0, 2.0], push=(0.5, 0.0))
    env = make([change])
    env.reset()
    vx = []
    for _ in range(3):
        env.rand_step()
        vx.append(env.base_env.sim.qvel[:, 0].clone())
    assert env.transform.trunk_mass_offset[:, 0].tolist() == [2.0, 1.0]
    assert (vx[1] - vx[0]).min() > 0.3  # the kick, in the step it was scheduled for


def test_set_values_changes_envs_now():
    env = make([])
    td = env.reset()
    env.transform.set_values([1], joint_limit_scale={"FR": 0.0}, trunk_mass_offset=2.5)
    td = env.step(td.set("action", torch.zeros(2, 12)))
    assert td["next", "embodiment", "trunk_mass_offset"][:, 0].tolist() == [0.0, 2.5]
    assert env.base_env.body.trunk_mass[1].item() == pytest.approx(go2.TRUNK_MASS + 2.5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"step": 5, "init_yaw": 1.0}, "unknown randomisation term 'init_yaw'"),
        ({"step": 5}, "at least one term"),
        ({"step": 2.5, "friction": 1.0}, "change step"),
        ({"step": 5, "env_ids": [0, 0], "friction": 1.0}, "distinct"),
        ({"step": 5, "env_ids": [0, 1], "friction": [1.0, 0.5, 0.2]}, "3 rows for 2 env ids"),
        ({"step": 5, "friction": -0.1}, "friction.*allowed range \\[0.0, 5.0\\]"),
    ],
)
def test_bad_changes_fail_at_construction(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EmbodimentChange(**kwargs)


def test_change_for_missing_envs_fails_when_bound():
    env = make([EmbodimentChange(5, env_ids=[7], friction=0.5)])
    with pytest.raises(ValueError, match=r"env ids must lie in \[0, 2\)"):
        env.reset()


def _snapshot(env: TransformedEnv) -> dict:
    t, b = env.transform, env.base_env
    return {
        "offset": t.trunk_mass_offset.clone(),
        "scale": t.joint_limit_scale.clone(),
        "mass": b.body.trunk_mass.clone(),
        "description": b.description()[1].clone(),
        "model": [b.sim.env_model(i).body_mass.copy() for i in range(b.num_envs)],
    }


@pytest.mark.parametrize(
    ("ids", "values", "exc", "message"),
    [
        ([-1], {"trunk_mass_offset": 5.0}, IndexError, r"in \[0, 4\), got \[-1\]"),
        ([1.5], {"trunk_mass_offset": 5.0}, TypeError, "1.5"),
        (["a"], {"trunk_mass_offset": 5.0}, TypeError, "'a'"),
        ([1], {"trunk_mass_offset": 5.0, "kp_scale": 1e6}, ValueError, "kp_scale"),
        ([1, 2], {"trunk_mass_offset": [1.0, 2.0, 3.0]}, ValueError, "3 rows.*2 env ids"),
        ([3], {"trunk_mass_offset": 1e9}, ValueError, "trunk_mass"),
    ],
)
def test_failed_set_values_writes_nothing(ids, values, exc, message):
    env = make([], n=4)
    env.reset()
    before = _snapshot(env)
    with pytest.raises(exc, match=message):
        env.transform.set_values(ids, **values)
    after = _snapshot(env)
    for key in ("offset", "scale", "mass", "description"):
        assert torch.equal(before[key], after[key]), key
    for a, b in zip(before["model"], after["model"], strict=True):
        assert (a == b).all()


def test_set_values_takes_a_bool_mask():
    env = make([], n=4)
    env.reset()
    env.transform.set_values(torch.tensor([True, False, True, False]), trunk_mass_offset=3.0)
    assert env.transform.trunk_mass_offset[:, 0].tolist() == [3.0, 0.0, 3.0, 0.0]
    masses = env.base_env.body.trunk_mass.tolist()
    assert masses == pytest.approx([go2.TRUNK_MASS + 3.0, go2.TRUNK_MASS] * 2)
