"""Behaviour tests of ``Go2Env``: specs, resets, seeding, standing, per-env embodiment,
pushes, bad input, blow-ups and the terminated / truncated split."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs.utils import check_env_specs

from embodyrl.embodiment import scaled_joint_range
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.rewards import active
from embodyrl.robots.go2 import constants as go2
from embodyrl.robots.go2 import sensor_slice

J = go2.NUM_JOINTS
HOME = torch.tensor(go2.HOME_POSE)
STIFF = dict(kp=50.0, kd=1.0)
START_HEIGHT = go2.STANDING_HEIGHT + Go2EnvConfig().init_height_clearance
OBS_KEYS = ("joint_state", "body_state", "privileged", "command", "step_count", "foot_contact")


# ------------------------------------------------------------------------------ helpers
def zeros(env: Go2Env) -> torch.Tensor:
    return torch.zeros(env.num_envs, J)


def random_actions(n: int, steps: int, seed: int = 0, scale: float = 0.5) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return [scale * torch.randn(n, J, generator=g) for _ in range(steps)]


def torque_columns(env: Go2Env) -> list[int]:
    return [sensor_slice(env.sim.models[0], f"{j}_torque").start for j in go2.JOINT_NAMES]


def step(env: Go2Env, td: TensorDictBase, action: torch.Tensor) -> TensorDictBase:
    """One env step; returns the "next" tensordict with the simulator state added."""
    nxt = env.step(td.set("action", action))["next"]
    nxt["qpos"] = env.sim.qpos
    nxt["qvel"] = env.sim.qvel
    nxt["torque"] = env.sim.sensordata[:, -1, torque_columns(env)]
    return nxt


def run(env: Go2Env, actions, td: TensorDictBase | None = None) -> tuple[TensorDict, TensorDict]:
    """Step through ``actions`` without auto-reset; returns (stacked outputs [T, N], last)."""
    td = env.reset() if td is None else td
    outs = []
    for action in actions:
        td = step(env, td, action)
        outs.append(td.exclude("next").clone())
    return torch.stack(outs), td


def assert_td_equal(a: TensorDictBase, b: TensorDictBase, keys=None) -> None:
    keys = keys if keys is not None else a.keys(include_nested=True, leaves_only=True)
    for key in keys:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=lambda m, k=key: f"{k}: {m}")


def assert_all_finite(td: TensorDictBase) -> None:
    for key, value in td.items(include_nested=True, leaves_only=True):
        if value.is_floating_point():
            assert torch.isfinite(value).all(), key


def start_qpos(n: int) -> torch.Tensor:
    qpos = torch.zeros(n, 19)
    qpos[:, 2] = START_HEIGHT
    qpos[:, 3] = 1.0
    qpos[:, 7:] = HOME
    return qpos


def stiff_env(n: int, seed: int = 0, cfg: Go2EnvConfig | None = None) -> Go2Env:
    env = Go2Env(num_envs=n, seed=seed, cfg=cfg)
    env.set_embodiment(**STIFF)
    return env


# ------------------------------------------------------------------------------ specs
def test_check_env_specs():
    env = Go2Env(num_envs=4, seed=0)
    check_env_specs(env)
    td = env.reset()
    assert td["embodiment", "joint_description"].shape == (4, J, 13)
    assert td["embodiment", "body_description"].shape == (4, 1)
    assert td["joint_state"].shape == (4, J, 3)
    assert td["body_state"].shape == (4, 9)
    assert td["privileged"].shape == (4, 8)


def test_bad_num_envs_and_episode_length():
    for n in (0, -3, 2.5, "4"):
        with pytest.raises(ValueError, match="num_envs"):
            Go2Env(num_envs=n)
    with pytest.raises(ValueError, match="episode_length"):
        Go2Env(num_envs=1, cfg=Go2EnvConfig(episode_length=0))


def test_reset_state_and_observation():
    env = Go2Env(num_envs=2, seed=0)
    td = env.reset()
    torch.testing.assert_close(env.sim.qpos, start_qpos(2))
    assert (env.sim.qvel == 0).all()
    assert (td["step_count"] == 0).all() and not td["done"].any()
    assert (td["joint_state"] == 0).all()  # at the nominal pose, still, no previous action
    torch.testing.assert_close(td["body_state"][:, 6:], torch.tensor([[0.0, 0.0, -1.0]] * 2))
    torch.testing.assert_close(td["body_state"][:, 3:6], td["command"] * torch.tensor([2, 2, 0.25]))
    torch.testing.assert_close(td["privileged"][:, 3], torch.full((2,), START_HEIGHT))
    assert (td["embodiment", "body_description"] == 0).all()  # nominal trunk mass


def test_observations_follow_the_sim_state():
    env = Go2Env(num_envs=3, seed=1)
    td = env.reset()
    for action in random_actions(3, 5, seed=3):
        td = step(env, td, action)
    action = random_actions(3, 1, seed=9, scale=3.0)[0]
    action[0, :2] = torch.tensor([10.0, -7.0])  # beyond action_clip = 4
    with env.sim.recording() as calls:
        out = step(env, td, action)
    clipped = action.clamp(-4.0, 4.0)
    # The PD targets handed to the simulator: nominal + action_scale * clipped action.
    ((_, ctrl),) = calls
    torch.testing.assert_close(
        torch.from_numpy(ctrl[:, 0]).float(), HOME + go2.ACTION_SCALE * clipped
    )
    qpos, qvel = out["qpos"], out["qvel"]
    js = out["joint_state"]
    torch.testing.assert_close(js[..., 0], qpos[:, 7:] - HOME)
    torch.testing.assert_close(js[..., 1], qvel[:, 6:] * 0.05)
    torch.testing.assert_close(js[..., 2], clipped)
    torch.testing.assert_close(out["body_state"][:, :3], qvel[:, 3:6] * 0.25)
    torch.testing.assert_close(
        out["body_state"][:, 3:6], out["command"] * torch.tensor([2, 2, 0.25])
    )
    # Body-frame gravity and velocity, from the rotation matrix of the trunk quaternion.
    w, x, y, z = qpos[:, 3:7].unbind(-1)
    rot = torch.stack(  # body -> world
        [
            torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        dim=-2,
    )
    torch.testing.assert_close(out["body_state"][:, 6:], -rot[:, 2, :], atol=1e-5, rtol=0)
    lin_vel = torch.einsum("nji,nj->ni", rot, qvel[:, :3])
    torch.testing.assert_close(out["privileged"][:, :3], 2.0 * lin_vel, atol=1e-5, rtol=0)
    torch.testing.assert_close(out["privileged"][:, 3], qpos[:, 2])
    torch.testing.assert_close(out["privileged"][:, 4:], out["foot_contact"].float())
    # Reward: the clipped sum of the reported terms.
    total = sum(out["reward_terms"].values()).clamp(min=0.0)
    torch.testing.assert_close(out["reward"], total)


def test_penalty_scale_multiplies_only_negative_terms():
    cfg = Go2EnvConfig()
    cfg.commands.zero_prob = 1.0  # every command is zero: the two envs are identical
    env = Go2Env(num_envs=2, seed=0, cfg=cfg)
    env.set_penalty_scale([1], 0.25)
    td = env.reset()
    for action in [torch.full((2, J), 0.5)] * 3:
        td = step(env, td, action)
    torch.testing.assert_close(td["qpos"][0], td["qpos"][1], rtol=0, atol=0)
    for name in active(cfg.rewards):
        scale = cfg.rewards.scales[name]
        term = td["reward_terms", name]
        expected = term[0] * (0.25 if scale < 0 else 1.0)
        torch.testing.assert_close(term[1], expected, msg=name)
    assert td["reward_terms", "torques"][0] < 0


def test_editing_an_observation_does_not_leak_into_the_env():
    env = Go2Env(num_envs=2, seed=0)
    td = env.reset()
    truth = td["embodiment"].clone()
    td["embodiment", "joint_description"].zero_()  # e.g. an adapter overwriting it in place
    td["embodiment", "body_description"].fill_(3.0)
    out = step(env, td, torch.zeros(2, J))
    assert_td_equal(out["embodiment"], truth)
    torch.testing.assert_close(env.description()[0], truth["joint_description"])


# ------------------------------------------------------------------------- partial reset
def test_partial_reset_leaves_other_envs_untouched():
    env = Go2Env(num_envs=4, seed=3)
    _, last = run(env, random_actions(4, 8, seed=1))
    qpos, qvel, command = env.sim.qpos.clone(), env.sim.qvel.clone(), env.command.clone()
    assert (last["step_count"] == 8).all()

    mask = torch.tensor([[False], [True], [False], [True]])
    # What the env itself returns: current observations of every env, reset or not.
    own = env._reset(TensorDict({"_reset": mask}, batch_size=[4]))
    keep, reset = torch.tensor([0, 2]), torch.tensor([1, 3])
    torch.testing.assert_close(env.sim.qpos[keep], qpos[keep], rtol=0, atol=0)
    torch.testing.assert_close(env.sim.qvel[keep], qvel[keep], rtol=0, atol=0)
    torch.testing.assert_close(env.command[keep], command[keep], rtol=0, atol=0)
    assert_td_equal(own[keep], last[keep], OBS_KEYS + (("embodiment", "joint_description"),))

    torch.testing.assert_close(env.sim.qpos[reset], start_qpos(2))
    assert (env.sim.qvel[reset] == 0).all()
    assert own["step_count"].squeeze(-1).tolist() == [8, 0, 8, 0]
    assert (own["joint_state"][reset] == 0).all()
    assert not own["done"].any()

    # Through torchrl, as step_and_maybe_reset does it: the kept envs' entries come from the
    # input, the reset envs' from the env (which draws them fresh commands).
    out = env.reset(last.clone().set("_reset", mask))
    assert_td_equal(out[keep], last[keep], OBS_KEYS)
    torch.testing.assert_close(out["command"], env.command)
    assert out["step_count"].squeeze(-1).tolist() == [8, 0, 8, 0]
    assert (out["joint_state"][reset] == 0).all() and not out["done"].any()

    # The next step continues the kept envs' episodes.
    nxt = step(env, out, zeros(env))
    assert nxt["step_count"].squeeze(-1).tolist() == [9, 1, 9, 1]


# ---------------------------------------------------------------------------------- seeds
def test_same_seed_same_rollout_and_other_seed_other_commands():
    actions = random_actions(3, 25, seed=4)
    runs = [run(Go2Env(num_envs=3, seed=s), actions)[0] for s in (7, 7)]
    assert_td_equal(runs[0], runs[1])
    assert runs[0]["reward"].abs().sum() > 0

    first = [Go2Env(num_envs=3, seed=s).reset()["command"] for s in (7, 8)]
    torch.testing.assert_close(first[0], runs[0]["command"][0])
    assert not torch.equal(first[0], first[1])

    reseeded = Go2Env(num_envs=3, seed=123)
    reseeded.set_seed(7)
    torch.testing.assert_close(reseeded.reset()["command"], first[0], rtol=0, atol=0)


# ------------------------------------------------------------------ standing and the body
STAND_STEPS = 250  # 5 s at 50 Hz
CHANGE_AT = 50  # the heavy env gets its +5 kg after 1 s
LAST_SECOND = slice(-50, None)


@pytest.fixture(scope="module")
def standing_runs() -> dict[str, TensorDict]:
    """Zero action for 5 s: a stiff reference pair, the same pair with +5 kg on env 1's
    trunk from 1 s on, and one env at the nominal Kp 20."""
    actions = [torch.zeros(2, J)] * STAND_STEPS
    reference, _ = run(stiff_env(2), actions)

    heavy = stiff_env(2)
    before, last = run(heavy, actions[:CHANGE_AT])
    heavy.set_embodiment([1], trunk_mass=go2.TRUNK_MASS + 5.0)
    after, _ = run(heavy, actions[CHANGE_AT:], td=last)

    nominal, _ = run(Go2Env(num_envs=1, seed=0), [torch.zeros(1, J)] * STAND_STEPS)
    return {"reference": reference, "heavy": torch.cat([before, after]), "nominal": nominal}


def test_stiff_pd_stands_for_five_seconds(standing_runs):
    ref = standing_runs["reference"]
    height = ref["qpos"][..., 2]
    assert height.shape == (STAND_STEPS, 2)
    assert height.min() > 0.22 and height.max() < 0.32
    assert not ref["done"].any() and not ref["terminated"].any()
    assert (ref["body_state"][..., 8] < -0.95).all()  # upright
    assert ref["foot_contact"][LAST_SECOND].all()
    tau_max = torch.tensor(go2.TORQUE_LIMITS)
    assert (ref["torque"].abs() <= tau_max + 1e-4).all()
    assert_all_finite(ref)


def test_nominal_gains_sag_lower(standing_runs):
    stiff = standing_runs["reference"]["qpos"][LAST_SECOND, 0, 2].mean()
    nominal = standing_runs["nominal"]["qpos"][LAST_SECOND, 0, 2].mean()
    assert nominal < stiff - 0.02


def test_extra_trunk_mass_changes_only_that_env(standing_runs):
    ref, heavy = standing_runs["reference"], standing_runs["heavy"]
    # Env 0 never changed: bit-identical to the reference, at every step.
    assert_td_equal(heavy[:, 0], ref[:, 0])
    # Env 1 is identical until the change, then sits lower with larger knee torques.
    assert_td_equal(heavy[:CHANGE_AT, 1], ref[:CHANGE_AT, 1])
    h_ref = ref["qpos"][LAST_SECOND, 1, 2].mean()
    h_heavy = heavy["qpos"][LAST_SECOND, 1, 2].mean()
    assert h_heavy < h_ref - 0.005
    calf = [3 * i + 2 for i in range(4)]
    knee_ref = ref["torque"][LAST_SECOND, 1][:, calf].abs().mean()
    knee_heavy = heavy["torque"][LAST_SECOND, 1][:, calf].abs().mean()
    assert knee_heavy > 1.1 * knee_ref
    assert not heavy["terminated"].any()
    # The description reports the change for env 1 only: (+5 kg) / MASS_SCALE (5 kg) = 1.
    body = heavy["embodiment", "body_description"]
    assert (body[:CHANGE_AT] == 0).all() and (body[:, 0] == 0).all()
    torch.testing.assert_close(body[CHANGE_AT:, 1], torch.ones(STAND_STEPS - CHANGE_AT, 1))
    assert_td_equal(heavy[:, 0], ref[:, 0], [("embodiment", "joint_description")])


def test_set_embodiment_updates_description_and_model():
    env = Go2Env(num_envs=3, seed=0)
    env.set_embodiment([2], kp=30.0, kd=0.75, torque_limit=torch.full((J,), 10.0))
    joint_desc = env.reset()["embodiment", "joint_description"]
    torch.testing.assert_close(joint_desc[2, :, 9], torch.full((J,), 30.0 / 20.0))
    torch.testing.assert_close(joint_desc[2, :, 10], torch.full((J,), 0.75 / 0.5))
    torch.testing.assert_close(joint_desc[2, :, 7], torch.full((J,), 10.0 / 50.0))
    assert torch.equal(joint_desc[0], joint_desc[1])
    np.testing.assert_allclose(env.sim.models[2].actuator_gainprm[:, 0], 30.0)
    np.testing.assert_allclose(env.sim.models[0].actuator_gainprm[:, 0], go2.KP)
    np.testing.assert_allclose(env.sim.models[2].actuator_forcerange[:, 1], 10.0)


# ----------------------------------------------------------------------- joint ranges
def test_shrunk_joint_range_is_enforced():
    """FR leg (joints 3-5) at range scale 0.3 in env 1 and locked (scale 0) in env 2; the
    largest actions on every joint, ramped to +clip, held, ramped to -clip, held, push each
    joint against both of its limits (the robot falls on the way)."""
    env = Go2Env(num_envs=3, seed=0)
    scale = torch.ones(3, J)
    scale[1, 3:6], scale[2, 3:6] = 0.3, 0.0
    ranges = scaled_joint_range(env.body.joint_range, env.body.nominal, scale)
    env.set_embodiment([1, 2], joint_range=ranges[1:])
    c = env.cfg.action_clip
    profile = torch.cat(
        [
            torch.linspace(0, c, 10),
            torch.full((15,), c),
            torch.linspace(c, -c, 20),
            torch.full((15,), -c),
        ]
    )
    records, _ = run(env, [torch.full((3, J), float(a)) for a in profile])
    q = records["qpos"][..., 7:]  # [T, N, J]

    lo, hi = ranges[..., 0], ranges[..., 1]
    # MuJoCo limits are soft constraints (solref 2 dt = 0.01 s): under the falling robot's load
    # and its own PD the joints go a few hundredths of a radian past them.
    tol = 0.06
    fr = slice(3, 6)
    assert (q[:, 1, fr] >= lo[1, fr] - tol).all() and (q[:, 1, fr] <= hi[1, fr] + tol).all()
    assert (q[:, 2, fr] - HOME[fr]).abs().max() < tol
    # The actions do reach the shrunk limits, and go far beyond them where range is intact.
    assert ((q[:, 1, fr] - hi[1, fr]).abs() < 0.02).any(0).all()
    assert ((q[:, 1, fr] - lo[1, fr]).abs() < 0.02).any(0).all()
    assert ((q[:, 0, fr] > hi[1, fr] + 0.5) | (q[:, 0, fr] < lo[1, fr] - 0.5)).any(0).all()
    assert (q[:, 1, 6:] - HOME[6:]).abs().max() > 1.0  # env 1's other legs are free


# ------------------------------------------------------------------ push, friction, gravity
def test_push_changes_only_the_chosen_env():
    envs = [stiff_env(3), stiff_env(3)]
    lasts = [run(e, [torch.zeros(3, J)] * 10)[1] for e in envs]
    envs[1].push([1], torch.tensor([[0.8, 0.0, 0.0]]))
    outs = [step(e, td, torch.zeros(3, J)) for e, td in zip(envs, lasts, strict=True)]
    keep = torch.tensor([0, 2])
    assert_td_equal(outs[1][keep], outs[0][keep])
    dv = outs[1]["qvel"][1, :3] - outs[0]["qvel"][1, :3]
    assert dv[0] > 0.4 and dv[1:].abs().max() < 0.2
    # privileged lin_vel (body frame, scaled by 2) shows the kick too
    assert outs[1]["privileged"][1, 0] - outs[0]["privileged"][1, 0] > 0.8


def test_low_friction_slips_further_after_the_same_push():
    env = stiff_env(2)
    env.set_embodiment([1], friction=0.05)
    _, last = run(env, [torch.zeros(2, J)] * 25)
    x0 = env.sim.qpos[:, 0].clone()
    env.push(None, torch.tensor([0.5, 0.0, 0.0]))
    _, last = run(env, [torch.zeros(2, J)] * 25, td=last)
    slide = env.sim.qpos[:, 0] - x0
    assert slide[1] > 2 * slide[0]
    assert env.sim.qvel[1, 0] > env.sim.qvel[0, 0]


def test_gravity_setter_takes_effect():
    env = stiff_env(3)
    env.set_embodiment([1], gravity=torch.zeros(3))
    env.set_embodiment([2], gravity=torch.tensor([0.0, 0.0, 2.0]))
    records, _ = run(env, [torch.zeros(3, J)] * 25)
    height = records["qpos"][..., 2]
    assert height[-1, 0] < START_HEIGHT - 0.02  # lands and sags under normal gravity
    assert (height[:, 1] - START_HEIGHT).abs().max() < 1e-4  # floats in place
    assert height[-1, 2] > START_HEIGHT + 0.1  # "falls" upwards: 0.5 * 2 * 0.5^2 = 0.25 m
    assert not records["foot_contact"][:, 1:].any()


# ---------------------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def env4() -> Go2Env:
    return Go2Env(num_envs=4, seed=0)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_action_raises_naming_envs(env4, bad):
    td = env4.reset()
    qpos, count = env4.sim.qpos.clone(), env4.step_counter()
    action = torch.zeros(4, J)
    action[1, 3] = bad
    action[3, 0] = bad
    with pytest.raises(ValueError, match=r"NaN or inf.*\[1, 3\]"):
        env4.step(td.set("action", action))
    torch.testing.assert_close(env4.sim.qpos, qpos)  # nothing was simulated
    assert torch.equal(env4.step_counter(), count)


def test_wrong_action_shape_raises_stating_both_shapes(env4):
    td = env4.reset()
    with pytest.raises(ValueError, match=r"\(4, 11\).*\(4, 12\)"):
        env4.step(td.set("action", torch.zeros(4, 11)))
    with pytest.raises(ValueError, match=r"\(4, 12, 1\).*\(4, 12\)"):
        env4.step(td.set("action", torch.zeros(4, J, 1)))
    with pytest.raises(ValueError, match=r"\(3, 12\).*\(4, 12\)"):
        env4.step(TensorDict({"action": torch.zeros(3, J)}, batch_size=[3]))


@pytest.mark.parametrize("dtype", [torch.complex64, torch.long, torch.bool])
def test_action_of_a_non_real_float_dtype_is_refused(env4, dtype):
    td = env4.reset()
    with pytest.raises(TypeError, match=f"real floating.*{dtype}"):
        env4.step(td.set("action", torch.zeros(4, J, dtype=dtype)))


@pytest.mark.parametrize(
    ("values", "field"),
    [
        ({"trunk_mass": -1.0}, "trunk_mass"),
        ({"trunk_mass": 0.0}, "trunk_mass"),
        ({"kp": -5.0}, "kp"),
        ({"kd": float("nan")}, "kd"),
        ({"friction": -0.1}, "friction"),
        ({"torque_limit": 0.0}, "torque_limit"),
        ({"velocity_limit": -1.0}, "velocity_limit"),
        ({"gravity": torch.tensor([0.0, 0.0, float("inf")])}, "gravity"),
        ({"joint_range": torch.tensor(go2.JOINT_RANGES).flip(-1)}, "joint_range"),
        ({"leg_length": 0.3}, "leg_length"),
        ({"trunk_mass": 1e9}, r"trunk_mass.*1e\+09.*\[1.0, 50.0\]"),
        ({"kp": 1e6}, r"kp.*\[0.0, 200.0\]"),
        ({"gravity": torch.tensor([0.0, 0.0, -1e4])}, r"gravity.*\[-30.0, 30.0\]"),
        ({"torque_limit": 1e4}, "torque_limit.*multiple of the nominal"),
        (
            {"joint_range": torch.tensor(go2.JOINT_RANGES) * 2.0},
            r"joint_range.*FL_hip lies outside its mechanical range \[-1.0472, 1.0472\]",
        ),
        ({"nominal": torch.full((J,), 3.0)}, "nominal.*FL_hip.*mechanical range"),
    ],
)
def test_bad_embodiment_values_raise_naming_the_field(env4, values, field):
    with pytest.raises(ValueError, match=field):
        env4.set_embodiment([1], **values)


def test_rejected_embodiment_change_leaves_everything_unchanged():
    env = Go2Env(num_envs=2, seed=0)
    mass = env.sim.models[1].body_mass.copy()
    with pytest.raises(ValueError, match="kp"):
        env.set_embodiment([1], trunk_mass=12.0, kp=-1.0)
    assert env.body.trunk_mass[1] == pytest.approx(go2.TRUNK_MASS)
    np.testing.assert_array_equal(env.sim.models[1].body_mass, mass)
    assert (env.reset()["embodiment", "body_description"] == 0).all()


def test_push_beyond_a_hard_kick_is_refused(env4):
    with pytest.raises(ValueError, match=r"push.*100.*\[-5.0, 5.0\]"):
        env4.push([0], [100.0, 0.0, 0.0])


@pytest.mark.parametrize("n", ["abc", 2.5, 0, True])
def test_bad_num_envs_names_the_value(n):
    with pytest.raises(ValueError, match=f"num_envs must be an integer >= 1, got {n!r}"):
        Go2Env(num_envs=n)


def test_env_ids_out_of_range_raise(env4):
    with pytest.raises(IndexError):
        env4.set_embodiment([4], kp=30.0)
    with pytest.raises(IndexError):
        env4.push([-1], torch.zeros(3))


# ------------------------------------------------------------------------------- blow-up
def _inject(env: Go2Env, kind: str, i: int) -> None:
    """Corrupt env ``i``'s physics state (layout mjSTATE_FULLPHYSICS: time, qpos, qvel, ...)."""
    state = env.sim.state_dict()
    qpos_at, qvel_at = 1, 1 + env.sim.nq
    if kind == "nan_qpos":
        state["physics"][i, qpos_at + 8] = np.nan
    elif kind == "joint_qvel":
        state["physics"][i, qvel_at + 8] = 1e9
    elif kind == "trunk_qvel":
        state["physics"][i, qvel_at + 2] = 1e9  # straight up: no contact, no MuJoCo warning
    env.sim.load_state_dict(state)


@pytest.mark.parametrize("kind", ["nan_qpos", "joint_qvel", "trunk_qvel"])
def test_blowup_resets_only_that_env(kind):
    actions = random_actions(3, 6, seed=2)
    envs = [Go2Env(num_envs=3, seed=5), Go2Env(num_envs=3, seed=5)]
    lasts = [run(e, actions[:5])[1] for e in envs]
    _inject(envs[1], kind, 1)
    ref, out = (step(e, td, actions[5]) for e, td in zip(envs, lasts, strict=True))

    assert out["blowup"].squeeze(-1).tolist() == [False, True, False]
    assert envs[1].blowup_count == 1 and envs[0].blowup_count == 0
    assert_all_finite(out)
    # The blown-up env starts over; its episode ends as truncated (not the policy's fault).
    torch.testing.assert_close(out["qpos"][1], start_qpos(1)[0])
    assert out["step_count"][1].item() == 0
    assert out["truncated"][1] and out["done"][1] and not out["terminated"][1]
    assert out["reward"][1].item() == 0.0
    assert all(v[1].item() == 0.0 for v in out["reward_terms"].values())
    # The other envs are exactly as without the blow-up.
    keep = torch.tensor([0, 2])
    assert_td_equal(out[keep], ref[keep])
    # And the recovered env keeps running.
    nxt = step(envs[1], out, torch.zeros(3, J))
    assert not nxt["blowup"].any() and nxt["step_count"][1].item() == 1
    assert_all_finite(nxt)


# -------------------------------------------------------------- terminated vs truncated
def test_truncation_at_episode_length_is_not_termination():
    env = stiff_env(2, cfg=Go2EnvConfig(episode_length=5))

    def policy(td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.zeros(2, J))

    td = env.rollout(7, policy=policy, break_when_any_done=False)
    truncated, terminated = td["next", "truncated"].squeeze(-1), td["next", "terminated"]
    assert truncated.tolist() == [[False] * 4 + [True, False, False]] * 2
    assert not terminated.any()
    torch.testing.assert_close(td["next", "done"].squeeze(-1), truncated)
    # torchrl reset the envs after the truncation: the episode counter starts again.
    assert td["next", "step_count"].squeeze(-1).tolist() == [[1, 2, 3, 4, 5, 1, 2]] * 2


def test_fall_is_termination():
    env = stiff_env(2)
    env.set_start_pose([1], torch.tensor([math.pi, 0.0, 0.0]))
    td = env.reset()
    assert td["body_state"][1, 8] > 0.99  # upside down: gravity points up in the body frame
    out = step(env, td, torch.zeros(2, J))
    assert out["terminated"].squeeze(-1).tolist() == [False, True]
    assert not out["truncated"].any()
    assert out["done"].squeeze(-1).tolist() == [False, True]


# ---------------------------------------------------------------------------------- scale
def test_rollout_with_1024_envs():
    env = Go2Env(num_envs=1024, seed=0)
    torch.manual_seed(0)  # rollout's random actions come from the global generator
    td = env.rollout(100)  # random actions; stops at the first done
    n, t = td.batch_size
    assert n == 1024 and 1 <= t <= 100
    assert td["next", "joint_state"].shape == (1024, t, J, 3)
    assert td["action"].shape == (1024, t, J)
    assert td["next", "reward"].shape == (1024, t, 1)
    if t < 100:
        assert td["next", "done"][:, -1].any()
    assert not td["next", "done"][:, :-1].any()
    assert_all_finite(td)
