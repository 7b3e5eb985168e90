"""Term configs: defaults, sampled values inside and covering their ranges, fixed values,
grids, and construction errors that name the offending setting (no physics here)."""

from __future__ import annotations

import math

import pytest
import torch

from embodyrl.embodiment import (
    Curriculum,
    EmbodimentChange,
    EmbodimentRandomization,
    TermSampler,
    embodiment_grid,
    fixed_embodiment,
    grid_size,
    make_terms,
)
from embodyrl.embodiment.terms import STATE_TERMS, TERM_NAMES, TERM_WIDTH
from embodyrl.robots.go2 import constants as go2

DRAWS = 20_000


def draw(terms, level: float = 1.0, n: int = DRAWS, seed: int = 0) -> dict[str, torch.Tensor]:
    sampler = TermSampler(terms)
    g = torch.Generator().manual_seed(seed)
    return sampler.sample_all(torch.arange(n), torch.full((n, 1), level), g)


def test_defaults_are_the_papers_final_ranges():
    t = make_terms()
    assert t["joint_limit_scale"].range == (0.0, 0.5)
    assert t["trunk_mass_offset"].range == (-3.0, 7.0)
    assert t["motor_strength"].range == t["kp_scale"].range == t["kd_scale"].range == (0.5, 1.5)
    assert t["friction"].range == (0.05, 2.0)
    assert t["push"].range == (-1.0, 1.0)
    assert t["gravity_offset"].range == (-1.0, 1.0)
    assert t["init_roll_pitch"].range == pytest.approx((-math.radians(11.25), math.radians(11.25)))
    assert t["init_yaw"].range == pytest.approx((-math.pi, math.pi))
    assert t["nominal_offset"].range == (-0.05, 0.05)
    assert all(term.enabled for term in t.values())


def test_draws_stay_inside_and_cover_the_full_ranges():
    terms = make_terms({"joint_limit_scale": {"prob": 1.0}})
    values = draw(terms)
    for name in TERM_NAMES:
        lo, hi = terms[name].range
        v = values[name]
        assert v.shape == (DRAWS, TERM_WIDTH[name])
        assert v.min() >= lo and v.max() <= hi, name
        tol = 0.01 * (hi - lo)
        assert v.min() <= lo + tol and v.max() >= hi - tol, f"{name} does not cover its range"
        assert v.mean().item() == pytest.approx((lo + hi) / 2, abs=0.02 * (hi - lo)), name


def test_joint_limit_scale_constrains_each_leg_with_its_probability():
    values = draw(make_terms({"joint_limit_scale": {"prob": 0.3}}))["joint_limit_scale"]
    constrained = values < 1.0
    assert values[~constrained].eq(1.0).all()  # unconstrained legs keep the intact joint
    assert values[constrained].max() <= 0.5
    assert constrained.float().mean(0) == pytest.approx(torch.full((4,), 0.3), abs=0.02)


def test_lock_prob_locks_that_share_of_the_constrained_legs_and_leaves_other_streams_alone():
    terms = make_terms({"joint_limit_scale": {"prob": 0.4, "lock_prob": 0.5}})
    values = draw(terms)["joint_limit_scale"]
    constrained = values < 1.0
    locked = values == 0.0
    assert constrained.float().mean(0) == pytest.approx(torch.full((4,), 0.4), abs=0.02)
    assert locked.float().mean(0) == pytest.approx(torch.full((4,), 0.2), abs=0.02)
    partial = values[constrained & ~locked]  # the rest still spans the range
    assert partial.min() < 0.01 and partial.max() > 0.49
    # lock_prob = 0 draws no extra numbers: every other term's stream is unchanged
    plain, zero = (
        draw(make_terms({"joint_limit_scale": {"prob": 0.4}})),
        draw(make_terms({"joint_limit_scale": {"prob": 0.4, "lock_prob": 0.0}})),
    )
    assert all(torch.equal(plain[k], zero[k]) for k in plain)
    assert (plain["joint_limit_scale"] == 0.0).sum() == 0


def test_lock_prob_per_leg_locks_only_the_named_legs():
    terms = make_terms({"joint_limit_scale": {"prob": 0.4, "lock_prob": {"RL": 0.5, "RR": 1.0}}})
    locked = (draw(terms)["joint_limit_scale"] == 0.0).float().mean(0)
    assert locked[:2].eq(0.0).all()  # FL, FR: never locked
    assert locked[2:] == pytest.approx(torch.tensor([0.2, 0.4]), abs=0.02)


def test_curriculum_level_interpolates_from_nominal_to_full_range():
    terms = make_terms({"joint_limit_scale": {"prob": 1.0}})
    at0 = draw(terms, level=0.0, n=500)
    for name in STATE_TERMS:
        if terms[name].curriculum:
            assert at0[name].eq(terms[name].nominal).all(), name
    assert at0["init_yaw"].abs().max() > 3.0  # yaw ignores the curriculum by default
    half = draw(terms, level=0.5)
    assert half["trunk_mass_offset"].min() >= -1.5 and half["trunk_mass_offset"].max() <= 3.5
    assert half["trunk_mass_offset"].max() > 3.4
    assert half["joint_limit_scale"].min() >= 0.5 and half["joint_limit_scale"].max() <= 0.75


def test_disabled_and_fixed_terms():
    terms = make_terms({"friction": False, "trunk_mass_offset": 2.5, "motor_strength": [0.7] * 12})
    v = draw(terms, n=10)
    assert v["friction"].eq(1.0).all()
    assert v["trunk_mass_offset"].eq(2.5).all()
    assert v["motor_strength"].eq(0.7).all()


def test_fixed_embodiments_for_the_hardware_conditions():
    fr = draw(fixed_embodiment(joint_limit_scale={"FR": 0.3}), n=3)
    assert torch.equal(fr["joint_limit_scale"], torch.tensor([[1.0, 0.3, 1.0, 1.0]] * 3))
    assert fr["trunk_mass_offset"].eq(0.0).all() and fr["friction"].eq(1.0).all()
    assert fr["init_yaw"].eq(0.0).all() and fr["push"].eq(0.0).all()
    payload = draw(fixed_embodiment(trunk_mass_offset=5.0), n=3)
    assert payload["trunk_mass_offset"].eq(5.0).all()
    assert payload["joint_limit_scale"].eq(1.0).all()


def test_embodiment_grid_gives_each_env_one_point():
    grid = embodiment_grid([0.1, 0.3, 1.0], [0.0, 5.0], legs="FR", repeats=2)
    n = grid_size(grid)
    assert n == 12
    v = draw(fixed_embodiment(**grid), n=n)
    points = {
        (round(a[1].item(), 3), b.item())
        for a, b in zip(v["joint_limit_scale"], v["trunk_mass_offset"], strict=True)
    }
    assert points == {(s, m) for s in (0.1, 0.3, 1.0) for m in (0.0, 5.0)}
    assert v["joint_limit_scale"][:, [0, 2, 3]].eq(1.0).all()
    assert v["trunk_mass_offset"][:2].eq(0.0).all()  # repeats are consecutive


BAD_CONFIGS = [
    ({"terms": {"friction": {"range": (2.0, 0.05)}}}, "friction.*inverted range"),
    (
        {"terms": {"joint_limit_scale": {"range": (0.0, 1.5)}}},
        "joint_limit_scale.*outside the allowed range \\[0.0, 1.0\\]",
    ),
    ({"terms": {"joint_limit_scale": {"range": (-0.1, 0.5)}}}, "joint_limit_scale.*outside"),
    ({"terms": {"joint_limit_scale": {"FR": 1.3}}}, "joint_limit_scale.*outside"),
    ({"terms": {"joint_limit_scale": {"XX": 0.3}}}, "joint_limit_scale.*unknown leg 'XX'"),
    ({"terms": {"joint_limit_scale": {"prob": 1.2}}}, "joint_limit_scale.*prob=1.2 is outside"),
    ({"terms": {"joint_limit_scale": {"lock_prob": -0.1}}}, "lock_prob \\(FL\\)=-0.1 is outside"),
    ({"terms": {"joint_limit_scale": {"lock_prob": {"RR": 1.5}}}}, "lock_prob \\(RR\\)=1.5"),
    ({"terms": {"joint_limit_scale": {"lock_prob": {"XX": 0.5}}}}, "lock_prob: unknown leg 'XX'"),
    (
        {"terms": {"trunk_mass_offset": {"range": (-7.0, 7.0)}}},
        "trunk_mass_offset.*'trunk_mass'.*allowed range \\[1.0, 50.0\\]",
    ),
    ({"terms": {"trunk_mass_offset": -6.921}}, "trunk_mass_offset.*'trunk_mass'"),
    ({"terms": {"trunk_mass_offset": 1e9}}, "trunk_mass_offset.*'trunk_mass'"),
    ({"terms": {"motor_strength": {"range": (0.0, 1.5)}}}, "motor_strength.*torque_limit"),
    ({"terms": {"kp_scale": {"range": (-0.5, 1.5)}}}, "kp_scale"),
    ({"terms": {"kp_scale": 1e6}}, "kp_scale.*'kp'.*allowed range \\[0.0, 200.0\\]"),
    ({"terms": {"kd_scale": {"range": (0.5, 100.0)}}}, "kd_scale.*'kd'"),
    ({"terms": {"gravity_offset": 1e4}}, "gravity_offset.*'gravity'.*\\[-30.0, 30.0\\]"),
    ({"terms": {"friction": {"range": (0.05, 50.0)}}}, "friction.*\\[0.0, 5.0\\]"),
    ({"terms": {"motor_strength": {"range": (0.5, 20.0)}}}, "motor_strength.*'torque_limit'"),
    ({"terms": {"nominal_offset": 2.0}}, "nominal_offset.*mechanical range"),
    ({"terms": {"push": {"range": (-100.0, 100.0)}}}, "push.*\\[-5.0, 5.0\\]"),
    ({"terms": {"init_roll_pitch": 4.0}}, "init_roll_pitch.*allowed range"),
    ({"terms": {"frcition": False}}, "unknown randomisation term 'frcition'"),
    ({"terms": {"friction": {"rnage": (0, 1)}}}, "friction.*unknown fields \\['rnage'\\]"),
    ({"terms": {"push": {"interval_s": 0.0}}}, "push.*interval_s"),
    ({"mid_episode_prob": 1.5}, "mid_episode_prob"),
    ({"mid_episode_terms": ("payload",)}, "unknown randomisation term 'payload'"),
    ({"curriculum": {"penalty_floor": 2.0}}, "curriculum penalty_floor"),
    ({"schedule": [{"step": 5, "trunk_mass_offset": -9.0}]}, "trunk_mass_offset.*'trunk_mass'"),
    ({"schedule": [{"step": 5, "push": 100.0}]}, "push.*\\[-5.0, 5.0\\]"),
    ({"schedule": [{"step": 5, "joint_limit_scale": {"FR": 1.5}}]}, "joint_limit_scale.*outside"),
    (
        {"schedule": [{"step": 5, "gravty_offset": 1.0}]},
        "unknown randomisation term 'gravty_offset'",
    ),
    ({"schedule": [{"step": 0, "trunk_mass_offset": 1.0}]}, "change step"),
]


@pytest.mark.parametrize(("kwargs", "message"), BAD_CONFIGS)
def test_bad_configuration_fails_at_construction(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EmbodimentRandomization(**kwargs, seed=0)


def test_mass_bound_applies_to_the_resulting_trunk_mass():
    lowest = 1.0 - go2.TRUNK_MASS + 0.01  # a 1.01 kg trunk: allowed
    EmbodimentRandomization({"trunk_mass_offset": {"range": (lowest, 0.0)}}, seed=0)
    with pytest.raises(ValueError, match="trunk_mass_offset.*0.99"):
        fixed_embodiment(trunk_mass_offset=1.0 - go2.TRUNK_MASS - 0.01)


@pytest.mark.parametrize(
    ("override", "exc", "message"),
    [
        ({"enabled": "no"}, TypeError, "enabled must be true or false, got 'no'"),
        ({"curriculum": 1}, TypeError, "curriculum must be true or false"),
        ({"range": ("a", 1.0)}, ValueError, "range must be two numbers"),
        ({"nominal": "x"}, TypeError, "nominal must be a real number"),
    ],
)
def test_term_fields_of_the_wrong_type_are_refused(override, exc, message):
    with pytest.raises(exc, match=message):
        EmbodimentRandomization({"friction": override}, seed=0)


def test_curriculum_and_change_accept_plain_mappings():
    t = EmbodimentRandomization(
        curriculum={"penalty_floor": 0.5}, schedule=[{"step": 3, "trunk_mass_offset": 5.0}], seed=0
    )
    assert isinstance(t.curriculum, Curriculum) and t.curriculum.penalty_floor == 0.5
    assert isinstance(t.schedule.changes[0], EmbodimentChange)
