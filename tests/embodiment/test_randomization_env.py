"""``EmbodimentRandomization`` on a real ``Go2Env``: specs, what a reset writes into physics and
the description, partial resets, seeding, checkpoints, initial orientation, pushes and
mid-episode redraws."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import copy
import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from embodyrl.checkpoint import load_checkpoint, save_checkpoint
from embodyrl.embodiment import (
    EmbodimentRandomization,
    PushTerm,
    describe,
    embodiment_grid,
    fixed_embodiment,
    grid_size,
)
from embodyrl.embodiment.terms import STATE_TERMS
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.kinematics import from_roll_pitch_yaw
from embodyrl.robots.go2 import constants as go2

FIELDS = ("trunk_mass", "joint_range", "nominal", "torque_limit", "kp", "kd", "friction", "gravity")
ALL_ON = {"joint_limit_scale": {"prob": 1.0}}


def make(n: int = 8, terms=None, seed: int = 0, env_seed: int = 0, **kwargs) -> TransformedEnv:
    t = EmbodimentRandomization(ALL_ON if terms is None else terms, seed=seed, **kwargs)
    return TransformedEnv(Go2Env(n, seed=env_seed, nthread=1), t)


def state(td) -> dict[str, torch.Tensor]:
    return {k: td["embodiment", k].clone() for k in (*STATE_TERMS, "curriculum_level")}


def body(env) -> dict[str, torch.Tensor]:
    return {f: getattr(env.base_env.body, f).clone() for f in FIELDS}


def test_specs_and_rollout():
    env = make(4)
    check_env_specs(env)
    data = env.rollout(3, break_when_any_done=False)
    assert data["next", "embodiment", "joint_limit_scale"].shape == (4, 3, 4)
    assert data["next", "embodiment", "curriculum_level"].eq(1.0).all()  # no curriculum


def test_reset_writes_physics_and_the_reset_observation_describes_it():
    env = make(6)
    td = env.reset()
    s, base = state(td), env.base_env
    b = base.body
    assert torch.allclose(b.trunk_mass, go2.TRUNK_MASS + s["trunk_mass_offset"][:, 0])
    assert torch.allclose(b.torque_limit, torch.tensor(go2.TORQUE_LIMITS) * s["motor_strength"])
    assert torch.allclose(b.kp, go2.KP * s["kp_scale"]) and torch.allclose(
        b.kd, go2.KD * s["kd_scale"]
    )
    assert torch.allclose(b.friction, s["friction"][:, 0])
    assert torch.allclose(b.gravity, torch.tensor([0, 0, -9.81]) + s["gravity_offset"])
    nominal = torch.tensor(go2.HOME_POSE) + s["nominal_offset"]
    assert torch.allclose(b.nominal, nominal)
    f = s["joint_limit_scale"].repeat_interleave(3, -1).unsqueeze(-1)
    full = torch.tensor(go2.JOINT_RANGES)
    assert torch.allclose(b.joint_range, f * full + (1 - f) * nominal.unsqueeze(-1), atol=1e-6)
    for i, m in enumerate(base.sim.models):  # the simulator holds the same values
        assert m.body_mass[1] == pytest.approx(b.trunk_mass[i].item(), rel=1e-6)
        assert torch.allclose(
            torch.from_numpy(m.jnt_range[1:]).float(), b.joint_range[i], atol=1e-6
        )
        assert torch.allclose(
            torch.from_numpy(m.actuator_ctrlrange).float(), b.joint_range[i], atol=1e-6
        )
        assert torch.allclose(
            torch.from_numpy(m.actuator_forcerange[:, 1]).float(), b.torque_limit[i]
        )
        assert torch.allclose(torch.from_numpy(m.actuator_gainprm[:, 0]).float(), b.kp[i])
        assert torch.allclose(torch.from_numpy(m.opt.gravity).float(), b.gravity[i])
    joint, mass = describe(b, base._structure)
    assert torch.equal(td["embodiment", "joint_description"], joint)
    assert torch.equal(td["embodiment", "body_description"], mass)
    assert mass.abs().max() > 0  # the masses really were drawn
    assert torch.allclose(base.sim.qpos[:, 7:], b.nominal)  # the robot starts at its nominal pose


def test_initial_orientation_follows_the_drawn_angles():
    env = make(16)
    td = env.reset()
    rp, yaw = td["embodiment", "init_roll_pitch"], td["embodiment", "init_yaw"]
    assert rp.abs().max() <= math.radians(11.25) and yaw.abs().max() <= math.pi
    quat = from_roll_pitch_yaw(torch.cat([rp, yaw], -1))
    assert torch.allclose(env.base_env.sim.qpos[:, 3:7], quat, atol=1e-6)


def test_partial_reset_leaves_other_envs_alone():
    env = make(4)
    t = env.transform
    td = env.reset()
    for _ in range(3):
        td = step_mdp(env.rand_step(td))
    before_state, before_body = state(td), body(env)
    before_buffers = {k: getattr(t, k).clone() for k in before_state}
    before_q = env.base_env.sim.qpos.clone()
    td["_reset"] = torch.tensor([True, False, True, False]).unsqueeze(-1)
    td_reset = env.reset(td)
    after_state, after_body = state(td_reset), body(env)
    keep, redo = torch.tensor([1, 3]), torch.tensor([0, 2])
    for k in before_state:
        assert torch.equal(after_state[k][keep], before_state[k][keep]), k
        assert torch.equal(getattr(t, k)[keep], before_buffers[k][keep]), k
        assert torch.equal(getattr(t, k), after_state[k]), k
    for k in before_body:
        assert torch.equal(after_body[k][keep], before_body[k][keep]), k
    assert torch.equal(env.base_env.sim.qpos[keep], before_q[keep])
    for k in ("trunk_mass_offset", "motor_strength", "friction"):
        assert (after_state[k][redo] != before_state[k][redo]).all(), k
    assert env.base_env.step_counter()[keep].eq(3).all()
    assert env.base_env.step_counter()[redo].eq(0).all()


def test_seeded_draws():
    a, b, c = (state(make(4, seed=s).reset()) for s in (7, 7, 8))
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not torch.equal(a["trunk_mass_offset"], c["trunk_mass_offset"])


def test_checkpoint_restores_levels_draws_and_generator(tmp_path):
    env = make(4, curriculum=True)
    td = env.reset()
    for _ in range(2):
        td = step_mdp(env.rand_step(td))
    env.reset()
    t = env.transform
    t.curriculum_level[:] = torch.tensor([[0.1], [0.2], [0.3], [0.4]])
    path = save_checkpoint(tmp_path / "ckpt.pt", {"transforms": env.transform.state_dict()})
    first = state(env.reset())

    env.transform.load_state_dict(load_checkpoint(path)["transforms"])
    again = state(env.reset())
    assert all(torch.equal(first[k], again[k]) for k in first)

    fresh = make(4, curriculum=True, seed=123)  # another seed: the checkpoint wins
    fresh.transform.load_state_dict(load_checkpoint(path)["transforms"])
    restored = fresh.transform
    assert torch.equal(restored.curriculum_level, torch.tensor([[0.1], [0.2], [0.3], [0.4]]))
    other = state(fresh.reset())
    assert all(torch.equal(first[k], other[k]) for k in first)


def test_restored_state_reaches_physics_before_the_next_step():
    env = make(3)
    env.reset()
    saved = copy.deepcopy(env.transform.state_dict())  # state_dict() aliases the buffers
    saved_body = body(env)
    env.reset()
    env.transform.load_state_dict(saved)
    td = env.rand_step(env.reset(TensorDict({"_reset": torch.zeros(3, 1, dtype=torch.bool)}, [3])))
    assert all(torch.equal(body(env)[k], saved_body[k]) for k in saved_body)
    assert torch.equal(td["next", "embodiment", "trunk_mass_offset"], saved["trunk_mass_offset"])


def test_state_for_another_batch_size_is_refused():
    env = make(3)
    env.reset()
    other = make(5)
    other.transform.load_state_dict(env.transform.state_dict())
    with pytest.raises(ValueError, match="state for 3 envs, but the env has 5"):
        other.reset()


def test_requires_a_go2_like_base_env():
    from torchrl.envs import EnvBase

    class Dummy(EnvBase):
        def __init__(self):
            super().__init__(batch_size=[2])

        def _reset(self, td=None, **kw):
            return TensorDict({}, [2])

        def _step(self, td):
            return TensorDict({}, [2])

        def _set_seed(self, seed):
            pass

    env = TransformedEnv(Dummy(), EmbodimentRandomization(seed=0))
    with pytest.raises(TypeError, match="Go2Env-like base env.*set_embodiment"):
        env.reset()


def test_pushes_at_random_times_within_range():
    env = make(16, {**fixed_embodiment(), "push": PushTerm(interval_s=0.2)})  # mean 10 steps
    kicks = []
    base = env.base_env
    original = base.push
    base.push = lambda ids, v: (kicks.append((ids.clone(), v.clone())), original(ids, v))[1]
    td = env.reset()
    for _ in range(50):
        td = step_mdp(env.step(td.set("action", torch.zeros(16, 12))))
    count = sum(len(ids) for ids, _ in kicks)
    assert 40 <= count <= 130  # 16 envs x 50 steps x 0.1, generously bounded
    v = torch.cat([v for _, v in kicks])
    assert v[:, :2].abs().max() <= 1.0 and v[:, 2].eq(0).all() and v[:, :2].abs().max() > 0.5


def test_mid_episode_redraws_change_physics_and_description_in_the_same_step():
    env = make(4, mid_episode_prob=1.0)
    td = env.reset()
    td = env.step(td.set("action", torch.zeros(4, 12)))
    nxt = td["next"]
    b = env.base_env.body
    assert not torch.equal(
        nxt["embodiment", "trunk_mass_offset"], td["embodiment", "trunk_mass_offset"]
    )
    assert torch.allclose(
        b.trunk_mass, go2.TRUNK_MASS + nxt["embodiment", "trunk_mass_offset"][:, 0]
    )
    joint, mass = describe(b, env.base_env._structure)
    assert torch.equal(nxt["embodiment", "body_description"], mass)
    assert torch.equal(nxt["embodiment", "friction"], td["embodiment", "friction"])  # not redrawn


def test_disabled_terms_leave_the_env_untouched():
    env = TransformedEnv(
        Go2Env(2, seed=0, cfg=Go2EnvConfig(floor_friction=0.7), nthread=1),
        EmbodimentRandomization(fixed_embodiment(trunk_mass_offset=5.0), seed=0),
    )
    env.base_env.set_start_pose(None, torch.tensor([0.0, 0.0, 0.5]))
    env.reset()
    b = env.base_env.body
    assert b.friction.eq(0.7).all() and torch.allclose(
        b.trunk_mass, torch.tensor(go2.TRUNK_MASS + 5.0)
    )
    assert env.base_env.start_pose()[:, 2].eq(0.5).all()


def test_evaluation_grid_puts_one_point_in_each_env():
    grid = embodiment_grid([0.1, 0.3], [0.0, 5.0], legs="FR")
    env = make(grid_size(grid), fixed_embodiment(**grid))
    td = env.reset()
    b = env.base_env.body
    scale = td["embodiment", "joint_limit_scale"][:, 1]
    assert scale.tolist() == pytest.approx([0.1, 0.1, 0.3, 0.3])
    assert torch.allclose(b.trunk_mass - go2.TRUNK_MASS, torch.tensor([0.0, 5.0, 0.0, 5.0]))
    width = b.joint_range[:, 3:6].diff(dim=-1).squeeze(-1)  # FR leg's range widths
    full = torch.tensor(go2.JOINT_RANGES)[3:6].diff(dim=-1).squeeze(-1)
    assert torch.allclose(width, scale.unsqueeze(-1) * full, atol=1e-6)
    assert torch.allclose(b.joint_range[:, :3], torch.tensor(go2.JOINT_RANGES)[:3])  # FL intact
    with pytest.raises(ValueError, match="joint_limit_scale.*4 rows for 3 envs"):
        make(3, fixed_embodiment(**grid)).reset()
