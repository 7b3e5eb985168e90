"""Reward terms against hand-computed values, and how ``compute_rewards`` combines them."""

from __future__ import annotations

import math

import pytest
import torch

from embodyrl.envs.config import DEFAULT_REWARD_SCALES, RewardConfig
from embodyrl.envs.kinematics import from_roll_pitch_yaw, rotate_inverse
from embodyrl.envs.rewards import (
    REWARD_TERMS,
    StepState,
    active,
    check_reward_config,
    compute_rewards,
    unweighted_terms,
)
from embodyrl.robots.go2 import constants as go2

J = go2.NUM_JOINTS
HOME = torch.tensor(go2.HOME_POSE)
RANGES = torch.tensor(go2.JOINT_RANGES)
TAU_MAX = torch.tensor(go2.TORQUE_LIMITS)


def make_state(n: int = 1, **values) -> StepState:
    """A calm robot (upright, still, at home, on target height) with ``values`` overriding
    fields; each value is one env's row, repeated over ``n`` envs."""
    base = {
        "lin_vel": torch.zeros(3),
        "ang_vel": torch.zeros(3),
        "projected_gravity": torch.tensor([0.0, 0.0, -1.0]),
        "height": torch.tensor(0.28),
        "command": torch.tensor([1.0, 0.0, 0.0]),
        "q": HOME.clone(),
        "qdot": torch.zeros(J),
        "torque": torch.zeros(J),
        "nominal": HOME.clone(),
        "joint_range": RANGES.clone(),
        "torque_limit": TAU_MAX.clone(),
        "velocity_limit": torch.full((J,), 30.0),
        "action": torch.zeros(J),
        "prev_action": torch.zeros(J),
        "first_contact": torch.zeros(4, dtype=torch.bool),
        "air_time": torch.zeros(4),
        "heading_error": torch.tensor(0.0),
    }
    for key, value in values.items():
        base[key] = torch.as_tensor(value, dtype=base[key].dtype)
    return StepState(**{k: v.expand(n, *v.shape).clone() for k, v in base.items()})


def joint_vector(**entries: float) -> torch.Tensor:
    """[J] zeros with ``entries`` given as ``j<index>=value``."""
    v = torch.zeros(J)
    for key, value in entries.items():
        v[int(key[1:])] = value
    return v


def _tilted_gravity(roll: float, pitch: float) -> torch.Tensor:
    quat = from_roll_pitch_yaw(torch.tensor([roll, pitch, 0.3]))
    return rotate_inverse(quat, torch.tensor([0.0, 0.0, -1.0]))


# Soft limits by hand: the central 90 % of each range leaves 5 % of the width at each end.
_HIP_LO, _HIP_HI = go2.HIP_RANGE
_CALF_LO, _CALF_HI = go2.CALF_RANGE
_HIP_SOFT_HI = _HIP_HI - 0.05 * (_HIP_HI - _HIP_LO)
_CALF_SOFT_LO = _CALF_LO + 0.05 * (_CALF_HI - _CALF_LO)

# name -> (state fields, expected unweighted value); every term of REWARD_TERMS appears.
CASES: dict[str, tuple[dict, float]] = {
    "tracking_xy": (
        {"command": [1.0, 0.0, 0.0], "lin_vel": [0.5, 0.0, 0.7]},
        math.exp(-0.25 / 0.25),
    ),
    "tracking_yaw": (
        {"command": [0.0, 0.0, 0.5], "ang_vel": [3.0, -2.0, 0.0]},
        math.exp(-0.25 / 0.25),
    ),
    "pitch_roll": (
        {"projected_gravity": _tilted_gravity(0.1, 0.2)},
        # for z-y-x angles the trunk's up axis is tilted by acos(cos(roll) cos(pitch))
        math.acos(math.cos(0.1) * math.cos(0.2)) ** 2,
    ),
    "base_height": ({"height": 0.25}, 0.03**2),
    "base_z_velocity": ({"lin_vel": [1.0, 2.0, 0.3]}, 0.09),
    "air_time": (
        {
            "air_time": [0.6, 0.2, 0.5, 1.0],
            "first_contact": [True, True, False, False],
        },
        (0.6 - 0.5) + (0.2 - 0.5),
    ),
    "stand_still": (
        {"command": [0.0, 0.0, 0.0], "q": HOME + joint_vector(j0=0.1, j5=-0.2)},
        (0.1**2 + 0.2**2) / J,
    ),
    "joint_limit": (
        {"q": HOME + joint_vector(j0=1.0 - HOME[0], j2=-2.7 - HOME[2], j4=0.3)},
        ((1.0 - _HIP_SOFT_HI) + (_CALF_SOFT_LO + 2.7)) / J,
    ),
    "joint_torque_limit": (
        {"torque": joint_vector(j0=-23.0, j1=10.0, j2=45.0)},
        ((23.0 - 0.9 * 23.7) + (45.0 - 0.9 * 45.43)) / J,
    ),
    "joint_velocity_limit": ({"qdot": joint_vector(j1=-28.0, j7=26.0)}, (28.0 - 27.0) / J),
    "action_rate": (
        {"action": joint_vector(j0=1.0, j3=0.5), "prev_action": joint_vector(j0=0.5, j3=-0.5)},
        0.5**2 + 1.0**2,
    ),
    "torques": ({"torque": joint_vector(j4=3.0, j11=-4.0)}, 25.0),
    "roll_pitch_rate": ({"ang_vel": [0.3, -0.4, 5.0]}, 0.25),
    # soft limit 0.8 x 15 = 12 rad/s: excesses 2 and 1, squared, averaged over joints
    "hardware_joint_speed": ({"qdot": joint_vector(j1=-14.0, j7=13.0, j9=11.0)}, 5.0 / J),
    "heading": ({"heading_error": -0.3}, math.exp(-0.09 / 0.1)),
    "heading_drift": ({"heading_error": -2.5}, 2.5),  # linear in |e|, however far
}


def test_cases_cover_every_term():
    assert set(CASES) == set(REWARD_TERMS)


@pytest.mark.parametrize("name", sorted(CASES))
def test_term_matches_hand_computed_value(name):
    fields, expected = CASES[name]
    value = REWARD_TERMS[name](make_state(n=2, **fields), RewardConfig())
    assert value.shape == (2,)
    torch.testing.assert_close(value, torch.full((2,), expected), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    ("name", "calm"),
    [
        ("tracking_xy", 1.0),
        ("tracking_yaw", 1.0),
        ("pitch_roll", 0.0),
        ("base_height", 0.0),
        ("base_z_velocity", 0.0),
        ("air_time", 0.0),
        ("stand_still", 0.0),
        ("joint_limit", 0.0),
        ("joint_torque_limit", 0.0),
        ("joint_velocity_limit", 0.0),
        ("action_rate", 0.0),
        ("torques", 0.0),
        ("roll_pitch_rate", 0.0),
        ("hardware_joint_speed", 0.0),
        ("heading", 1.0),
        ("heading_drift", 0.0),
    ],
)
def test_terms_of_a_calm_robot(name, calm):
    # Default command (1, 0, 0) with lin_vel (1, 0, 0) and zero yaw rate: perfect tracking.
    state = make_state(lin_vel=[1.0, 0.0, 0.0])
    torch.testing.assert_close(REWARD_TERMS[name](state, RewardConfig()), torch.tensor([calm]))


def test_air_time_and_stand_still_depend_on_zero_command():
    touchdown = {"air_time": [0.9, 0.0, 0.0, 0.0], "first_contact": [True, False, False, False]}
    moving = make_state(command=[0.0, 0.3, 0.0], **touchdown)
    still = make_state(command=[0.0, 0.0, 0.0], **touchdown)
    cfg = RewardConfig()
    torch.testing.assert_close(REWARD_TERMS["air_time"](moving, cfg), torch.tensor([0.4]))
    torch.testing.assert_close(REWARD_TERMS["air_time"](still, cfg), torch.tensor([0.0]))
    off_pose = {"q": HOME + joint_vector(j1=0.3)}
    expected = torch.tensor([0.09 / J])
    moving = make_state(**off_pose)  # default command (1, 0, 0)
    torch.testing.assert_close(REWARD_TERMS["stand_still"](moving, cfg), torch.tensor([0.0]))
    still = make_state(command=[0.0, 0.0, 0.0], **off_pose)
    torch.testing.assert_close(REWARD_TERMS["stand_still"](still, cfg), expected)


def test_term_parameters_come_from_the_config():
    state = make_state(command=[1.0, 0.0, 0.0], lin_vel=[0.5, 0.0, 0.0], height=0.3)
    cfg = RewardConfig(tracking_sigma=0.5, base_height_target=0.2)
    torch.testing.assert_close(
        REWARD_TERMS["tracking_xy"](state, cfg), torch.tensor([math.exp(-0.5)])
    )
    torch.testing.assert_close(REWARD_TERMS["base_height"](state, cfg), torch.tensor([0.01]))


# ------------------------------------------------------------------------ compute_rewards
def _two_env_state() -> StepState:
    """Env 0 tracks well and stands at target height; env 1 tracks badly and sits low."""
    state = make_state(n=2, command=[1.0, 0.0, 0.0], lin_vel=[0.5, 0.0, 0.0])
    state.lin_vel[1] = torch.tensor([-1.0, 0.0, 0.0])
    state.height[1] = 0.08
    return state


def only(**scales: float) -> dict[str, float]:
    """Scales with every other term switched off (a partial mapping would keep defaults)."""
    return {**dict.fromkeys(DEFAULT_REWARD_SCALES, 0.0), **scales}


def test_compute_rewards_weights_by_scale_dt_and_penalty_scale():
    cfg = RewardConfig(scales=only(tracking_xy=2.0, base_height=-30.0, torques=0.0))
    dt = 0.02
    penalty = torch.tensor([1.0, 0.5])
    total, terms = compute_rewards(_two_env_state(), cfg, dt, penalty)

    assert set(terms) == {"tracking_xy", "base_height"}  # a zero scale switches a term off
    track = torch.tensor([math.exp(-1.0), math.exp(-4.0 / 0.25)]) * 2.0 * dt
    height = torch.tensor([0.0, 0.2**2]) * -30.0 * dt * penalty
    torch.testing.assert_close(terms["tracking_xy"], track)  # positive terms ignore penalty
    torch.testing.assert_close(terms["base_height"], height)
    torch.testing.assert_close(total, (track + height).clamp(min=0.0))
    assert total[1] == 0.0  # env 1's sum is negative and clipped


def test_compute_rewards_without_clip_or_penalty_scale():
    cfg = RewardConfig(scales=only(tracking_xy=2.0, base_height=-30.0), clip_at_zero=False)
    total, terms = compute_rewards(_two_env_state(), cfg, 0.02)
    torch.testing.assert_close(total, terms["tracking_xy"] + terms["base_height"])
    assert total[1] < 0.0
    torch.testing.assert_close(terms["base_height"][1], torch.tensor(-30.0 * 0.02 * 0.04))


def test_default_terms_are_weighted_with_config_scales():
    cfg = RewardConfig()
    state = make_state(n=2, lin_vel=[0.5, 0.1, 0.2], torque=joint_vector(j2=44.0))
    total, terms = compute_rewards(state, cfg, 0.02)
    assert set(terms) == {k for k, v in cfg.scales.items() if v != 0.0}
    for name, value in terms.items():
        expected = REWARD_TERMS[name](state, cfg) * cfg.scales[name] * 0.02
        torch.testing.assert_close(value, expected)
    torch.testing.assert_close(total, sum(terms.values()).clamp(min=0.0))


def test_default_scales_match_the_papers_reward_table():
    table = {
        "tracking_xy": 2.0,
        "tracking_yaw": 1.0,
        "pitch_roll": -5.0,
        "base_height": -30.0,
        "base_z_velocity": -2.0,
        "air_time": 0.2,
        "stand_still": -5.0,
        "joint_limit": -200.0,
        "joint_torque_limit": -200.0,
        "joint_velocity_limit": -10.0,
    }
    scales = RewardConfig().scales
    assert {k: scales[k] for k in table} == table
    check_reward_config(RewardConfig())


def test_unknown_reward_term_raises_naming_it():
    cfg = RewardConfig(scales={"tracking_xy": 1.0, "feet_dance": -1.0})
    with pytest.raises(ValueError, match="feet_dance"):
        check_reward_config(cfg)
    from embodyrl.envs import Go2Env, Go2EnvConfig

    with pytest.raises(ValueError, match="feet_dance"):
        Go2Env(num_envs=1, seed=0, cfg=Go2EnvConfig(rewards=cfg))


def test_hardware_speed_term_is_off_by_default_and_follows_its_limit():
    cfg = RewardConfig()
    assert cfg.scales["hardware_joint_speed"] == 0.0
    assert (cfg.hardware_speed_limit, cfg.hardware_speed_soft) == (15.0, 0.8)
    state = make_state(qdot=joint_vector(j0=11.0))
    _, terms = compute_rewards(state, cfg, 0.02)
    assert "hardware_joint_speed" not in terms
    lower = RewardConfig(hardware_speed_limit=10.0, hardware_speed_soft=1.0)
    value = REWARD_TERMS["hardware_joint_speed"](state, lower)
    torch.testing.assert_close(value, torch.tensor([1.0 / J]))


def test_unweighted_terms_undo_scale_dt_and_penalty_scale():
    cfg = RewardConfig()
    state = make_state(n=2, lin_vel=[0.5, 0.1, 0.2], torque=joint_vector(j2=44.0))
    penalty = torch.tensor([1.0, 0.25])
    _, terms = compute_rewards(state, cfg, 0.02, penalty)
    raw = unweighted_terms(terms, cfg, 0.02, penalty)
    assert set(raw) == set(terms)
    for name, value in raw.items():
        torch.testing.assert_close(value, REWARD_TERMS[name](state, cfg))
    # as the env writes them, [N, 1] under ("reward_terms", name)
    td = {k: v.unsqueeze(-1) for k, v in terms.items()}
    torch.testing.assert_close(
        unweighted_terms(td, cfg, 0.02, penalty.unsqueeze(-1))["tracking_xy"],
        REWARD_TERMS["tracking_xy"](state, cfg).unsqueeze(-1),
    )
    with pytest.raises(ValueError, match="feet_dance"):
        unweighted_terms({"feet_dance": torch.zeros(2)}, cfg, 0.02)


def test_unweighted_terms_leave_positive_terms_unscaled_and_refuse_inactive_ones():
    """air_time's scale 0.2 is positive (under 1): the penalty scale never touches it."""
    cfg = RewardConfig()
    assert cfg.scales["air_time"] == 0.2 and cfg.scales["heading"] == 0.0
    weighted = {"air_time": torch.tensor([0.2 * 0.02 * 0.3])}  # one foot down after 0.8 s
    raw = unweighted_terms(weighted, cfg, 0.02, torch.tensor([0.25]))
    torch.testing.assert_close(raw["air_time"], torch.tensor([0.3]))
    with pytest.raises(ValueError, match="'heading' is not an active reward term"):
        unweighted_terms({"heading": torch.zeros(1)}, cfg, 0.02)


def test_tracking_yaw_is_the_gap_between_commanded_and_measured_rate():
    """0.5 rad/s asked, 0.2 turned: exp(-(0.3^2) / 0.25); turning the other way, 0.7^2."""
    cfg = RewardConfig()
    for turned, gap in ((0.2, 0.3), (-0.2, 0.7)):
        state = make_state(command=[0.0, 0.0, 0.5], ang_vel=[0.0, 0.0, turned])
        value = REWARD_TERMS["tracking_yaw"](state, cfg)
        torch.testing.assert_close(value, torch.tensor([math.exp(-(gap**2) / 0.25)]))


def test_pitch_roll_survives_gravity_rounded_past_unit_length():
    """A float32 gravity z of -(1 + 2^-23) (upright) or +(1 + 2^-23) (upside down) is no NaN:
    0 and pi^2."""
    over = 1.0 + 2.0**-23
    cfg = RewardConfig()
    upright = REWARD_TERMS["pitch_roll"](make_state(projected_gravity=[0.0, 0.0, -over]), cfg)
    flipped = REWARD_TERMS["pitch_roll"](make_state(projected_gravity=[0.0, 0.0, over]), cfg)
    torch.testing.assert_close(upright, torch.tensor([0.0]))
    torch.testing.assert_close(flipped, torch.tensor([math.pi**2]))


def test_active_lists_the_terms_with_a_non_zero_scale_in_config_order():
    cfg = RewardConfig(scales={"heading": 0.5, "torques": 0.0})
    names = active(cfg)
    assert "heading" in names and "tracking_yaw" in names  # 0.5 and 1.0 count
    assert "torques" not in names and "hardware_joint_speed" not in names  # 0 does not
    assert names == [
        k for k in cfg.scales if k not in ("torques", "hardware_joint_speed", "heading_drift")
    ]


def test_the_penalty_scale_leaves_a_positive_term_under_one_alone():
    """air_time (scale 0.2): one foot down after 0.8 s gives 0.3 x 0.2 x dt whatever the
    penalty scale; torques (negative) is halved."""
    state = make_state(
        first_contact=[True, False, False, False],
        air_time=[0.8, 0.0, 0.0, 0.0],
        torque=joint_vector(j0=2.0),
    )
    cfg = RewardConfig()
    _, terms = compute_rewards(state, cfg, 0.02, torch.tensor([0.5]))
    torch.testing.assert_close(terms["air_time"], torch.tensor([0.3 * 0.2 * 0.02]))
    torques = 4.0 * cfg.scales["torques"] * 0.02 * 0.5
    torch.testing.assert_close(terms["torques"], torch.tensor([torques]))


def test_zero_command_terms_are_decided_per_env():
    """Env 0 stands still (zero command) off its pose, env 1 walks with a foot down after
    0.9 s: stand_still counts only env 0, air_time only env 1."""
    moving, still = make_state(), make_state(command=[0.0, 0.0, 0.0])
    state = StepState(
        **{k: torch.cat([getattr(still, k), getattr(moving, k)]) for k in vars(moving)}
    )
    state.q[0] = HOME + joint_vector(j1=0.3)
    state.q[1] = HOME + joint_vector(j1=0.6)
    state.first_contact[:, 0] = True
    state.air_time[:, 0] = 0.9
    cfg = RewardConfig()
    torch.testing.assert_close(
        REWARD_TERMS["stand_still"](state, cfg), torch.tensor([0.09 / J, 0.0])
    )
    torch.testing.assert_close(REWARD_TERMS["air_time"](state, cfg), torch.tensor([0.0, 0.4]))
