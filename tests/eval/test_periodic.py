"""PeriodicEvaluator (the trainer's evaluator): config checked up front, metrics named
eval/<metric> and eval/<condition>/<metric> (+ .../no_adaptation/<metric> when asked), nothing
when not due, videos or a warning."""

from __future__ import annotations

import pytest
import torch

from embodyrl.eval import video as video_mod
from embodyrl.eval.conditions import evaluate_conditions
from embodyrl.eval.periodic import PeriodicEvaluator
from embodyrl.modules import URMAConfig, make_urma_actor
from tests.eval.test_video import FakeRenderer

SMALL = URMAConfig(latent_dim=8, mask_dim=4, core_sizes=(16,), decoder_hidden=8, critic_sizes=(16,))
QUICK = {"every": 2, "num_envs": 2, "steps": 4, "conditions": ["payload_5kg"], "video_steps": 4}


def policy():
    torch.manual_seed(0)
    return make_urma_actor(SMALL)


@pytest.mark.parametrize(
    "override, message",
    [
        (
            {"conditions": ["fr_leg_0.7"]},
            r"eval.conditions=.*unknown condition or set 'fr_leg_0.7'",
        ),
        ({"num_envs": 0}, r"eval.num_envs=0 is not allowed: use an integer >= 1"),
        ({"every": -1}, r"eval.every=-1 is not allowed: use an integer >= 0"),
        ({"steps": 0}, r"eval.steps=0 is not allowed: use an integer >= 1 or null"),
        ({"video": "yes"}, r"eval.video='yes' is not allowed"),
        ({"video_condition": "mars"}, r"eval.video_condition=\['mars'\]"),
        ({"eval_every": 3}, r"unknown eval keys \['eval_every'\] \(eval_every=3\); allowed"),
        ({"descriptions": ["fr_leg_0.3"]}, r"eval.descriptions=\['fr_leg_0.3'\] is not allowed"),
        ({"descriptions": []}, r"eval.descriptions=\[\] is not allowed: use a non-empty list"),
        ({"descriptions": "nominal"}, r"eval.descriptions='nominal' is not allowed"),
        ({"descriptions": [True, "true"]}, r"distinct entries of \[true, nominal\]"),
    ],
)
def test_bad_config_fails_in_the_constructor(override, message):
    with pytest.raises(ValueError, match=message):
        PeriodicEvaluator({**QUICK, **override}, None, seed=0)


def test_metrics_when_due_and_nothing_otherwise():
    evaluator = PeriodicEvaluator(QUICK, None, seed=0)
    assert evaluator(policy(), 3) == ({}, {})
    metrics, videos = evaluator(policy(), 4)
    assert videos == {}
    # 4 steps (0.08 s) from standing: neither body can fall or reach 15 rad/s, so both survive,
    # and the Wilson 95 % interval of 2/2 reaches down to n / (n + z^2) = 2 / (2 + 1.96^2).
    assert metrics["eval/trials"] == 2.0 and metrics["eval/survival"] == 1.0
    assert metrics["eval/overspeed"] == 0.0
    assert metrics["eval/survival_ci_low"] == pytest.approx(2 / (2 + 1.96**2), abs=1e-4)
    assert "eval/payload_5kg/distance_m" in metrics and "eval/payload_5kg/overspeed" in metrics
    assert all(isinstance(v, float) for v in metrics.values())
    again, _ = evaluator(policy(), 6)
    assert again == metrics  # every evaluation meets the same trials
    assert PeriodicEvaluator({**QUICK, "every": 0}, None, seed=0)(policy(), 4) == ({}, {})


def test_a_video_or_a_warning(monkeypatch):
    monkeypatch.setattr(video_mod.mujoco, "Renderer", FakeRenderer)
    evaluator = PeriodicEvaluator(
        {**QUICK, "video": True, "video_condition": "payload_5kg"}, None, 0
    )
    _, videos = evaluator(policy(), 2)
    frames, fps = videos["eval_video"]
    assert frames.shape[0] == 2 and fps == 25  # 4 steps, every 2nd rendered, real time

    def no_context(*args, **kwargs):
        raise video_mod.mujoco.FatalError("no display")

    monkeypatch.setattr(video_mod.mujoco, "Renderer", no_context)
    with pytest.warns(UserWarning, match="no evaluation video at iteration 2"):
        assert evaluator(policy(), 2)[1] == {}


def test_no_adaptation_is_logged_beside_the_oracle_on_the_same_trials():
    oracle_only, _ = PeriodicEvaluator(QUICK, None, seed=0)(policy(), 2)
    both = PeriodicEvaluator({**QUICK, "descriptions": [True, "nominal"]}, None, seed=0)
    metrics, _ = both(policy(), 2)
    assert {k: metrics[k] for k in oracle_only} == oracle_only  # names and values unchanged
    added = set(metrics) - set(oracle_only)
    assert added == {
        k.replace("eval/", "eval/no_adaptation/", 1)
        if k.count("/") == 1
        else k.replace("eval/payload_5kg/", "eval/payload_5kg/no_adaptation/", 1)
        for k in oracle_only
    }
    # the same trials as a direct No Adaptation run, and not the Oracle's numbers
    direct = evaluate_conditions(
        policy(), ["payload_5kg"], trials=2, seed=0, num_steps=4, descriptions=["nominal"]
    )["payload_5kg"]["nominal"]
    assert metrics["eval/payload_5kg/no_adaptation/return"] == pytest.approx(direct["return"])
    assert metrics["eval/payload_5kg/no_adaptation/return"] != metrics["eval/payload_5kg/return"]
    assert metrics["eval/no_adaptation/trials"] == 2.0
