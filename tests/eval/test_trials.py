"""Real Go2 trials: N envs of a condition are N different trials, reruns reproduce them,
description probes meet the same trials, and a probe really changes what the policy sees."""

from __future__ import annotations

import pytest
import torch

from embodyrl.envs.description import ADAPTABLE_COLUMNS
from embodyrl.eval.conditions import as_conditions, evaluate_conditions, group_by_command
from embodyrl.eval.descriptions import probe_policy
from embodyrl.eval.locomotion import evaluate_trials
from embodyrl.eval.rollout import run_trials
from embodyrl.keys import BODY_DESCRIPTION, JOINT_DESCRIPTION
from embodyrl.modules import URMAConfig, make_urma_actor
from embodyrl.modules.description_source import (
    AdaptableTruthSource,
    DescriptionSource,
    adaptable_truth_source,
    nominal_description_source,
)
from embodyrl.tasks.band import EvaluationBand
from embodyrl.tasks.condition_env import make_condition_env
from embodyrl.tasks.conditions import resolve_conditions

SMALL = URMAConfig(latent_dim=8, mask_dim=4, core_sizes=(16,), decoder_hidden=8, critic_sizes=(16,))
BAND = EvaluationBand()


@pytest.fixture(scope="module")
def policy():
    torch.manual_seed(0)
    return make_urma_actor(SMALL)


def test_the_envs_of_one_condition_are_distinct_trials(policy):
    traj = run_trials(make_condition_env("nominal_forward", 4, seed=0, band=BAND), policy, 8)
    paths = traj["steps", "next", "eval", "base_pos"].reshape(4, -1)
    assert all(not torch.allclose(paths[i], paths[j]) for i in range(4) for j in range(i))
    clean = run_trials(make_condition_env("nominal_forward", 4, seed=0, band=None), policy, 8)
    same = clean["steps", "next", "eval", "base_pos"]
    assert torch.equal(same[0], same[3])  # without the band the "trials" would be copies


def test_the_seed_reproduces_the_trials(policy):
    def per_trial(seed):
        env = make_condition_env("fr_leg_0.3", 3, seed=seed, band=BAND)
        return evaluate_trials(env, policy, num_steps=10)

    a, b, c = per_trial(5), per_trial(5), per_trial(6)
    assert torch.equal(a["distance_m"], b["distance_m"]) and torch.equal(a["return"], b["return"])
    assert not torch.equal(a["distance_m"], c["distance_m"])


def test_description_sources_overwrite_what_the_policy_reads(policy):
    env = make_condition_env("payload_5kg", 2, seed=0, band=BAND)
    td = env.reset()
    assert not torch.allclose(td[BODY_DESCRIPTION], torch.zeros(2, 1))  # the payload shows
    fed = nominal_description_source()(td.clone())
    assert torch.equal(fed[BODY_DESCRIPTION], torch.zeros(2, 1))  # the canonical Go2 has none
    nominal = make_condition_env("nominal_forward", 1, seed=0, band=None).reset()
    assert torch.equal(fed[JOINT_DESCRIPTION], nominal[JOINT_DESCRIPTION].expand(2, -1, -1))
    with pytest.raises(ValueError, match="one joint description"):
        DescriptionSource(torch.zeros(2, 12, 13), torch.zeros(1))
    probed = probe_policy(policy, "fr_leg_0.1")(td.clone())
    scale = probed[JOINT_DESCRIPTION][:, 3:6, 11:13]  # the FR joints' range columns
    assert bool((scale != td[JOINT_DESCRIPTION][:, 3:6, 11:13]).any())
    assert probe_policy(policy, True) is policy  # YAML's `true` is the Oracle
    with pytest.raises(ValueError, match="description='nobody'"):
        probe_policy(policy, "nobody")


def test_the_adaptable_probe_keeps_the_truth_in_the_adapter_columns_only(policy):
    # The band draws Kp, Kd and motor strength per joint: the true description differs from the
    # canonical one both in an adaptable column (torque limit) and in others (Kp, Kd).
    td = make_condition_env("payload_5kg", 3, seed=0, band=BAND).reset()
    canonical = nominal_description_source().joint_description
    fed = adaptable_truth_source()(td.clone())
    kept = list(ADAPTABLE_COLUMNS.values())
    others = [c for c in range(canonical.shape[-1]) if c not in kept]
    true_joint = td[JOINT_DESCRIPTION]
    assert torch.equal(fed[JOINT_DESCRIPTION][..., kept], true_joint[..., kept])
    assert torch.equal(
        fed[JOINT_DESCRIPTION][..., others], canonical[..., others].expand(3, -1, -1)
    )
    assert not torch.equal(true_joint[..., others], fed[JOINT_DESCRIPTION][..., others])
    assert torch.equal(fed[BODY_DESCRIPTION], td[BODY_DESCRIPTION])  # the payload is kept
    assert probe_policy(policy, "adaptable")(td.clone())["action"].shape == (3, 12)
    with pytest.raises(ValueError, match="one joint description"):
        AdaptableTruthSource(torch.zeros(2, 12, 13))


def test_oracle_and_no_adaptation_meet_the_same_trials(policy):
    seen = []

    def record(condition, description, summary):
        seen.append((condition, description))

    conds = ["payload_5kg", "fr_leg_0.3"]
    results = evaluate_conditions(
        policy,
        conds,
        trials=2,
        seed=3,
        num_steps=6,
        descriptions=[True, "nominal"],
        on_result=record,
    )
    assert set(results) == set(conds) and all(
        set(r) == {"true", "nominal"} for r in results.values()
    )
    assert len(seen) == 4 and results["payload_5kg"]["nominal"]["trials"] == 2
    # the payload's true description differs from the nominal one, so the actions differ
    assert results["payload_5kg"]["true"]["return"] != results["payload_5kg"]["nominal"]["return"]
    # each probe rebuilds the env from the seed: the same starts, whatever the policy
    group = resolve_conditions(conds)
    oracle = run_trials(make_condition_env(group, 2, 3, band=BAND), policy, 3)
    blind = run_trials(
        make_condition_env(group, 2, 3, band=BAND), probe_policy(policy, "nominal"), 3
    )
    assert torch.equal(oracle["start", "base_quat"], blind["start", "base_quat"])
    assert torch.equal(oracle["start", "joint_pos"], blind["start", "joint_pos"])
    assert not torch.equal(
        oracle["steps", "next", "eval", "joint_pos"], blind["steps", "next", "eval", "joint_pos"]
    )


def test_conditions_that_share_a_command_share_a_batch():
    assert [c.name for c in as_conditions(["hardware", "nominal_commands"])].count(
        "nominal_forward"
    ) == 1  # listed by both sets, evaluated once
    conds = as_conditions(["hardware", "nominal_lateral", "locked_legs"])
    groups = group_by_command(conds)
    assert [len(g) for g in groups] == [9, 1]
    assert [c.name for c in groups[1]] == ["nominal_lateral"]
