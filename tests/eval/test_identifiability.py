"""Identifiability probe (embodyrl.eval.identifiability): windows cut from the right steps and
joints, a classifier that finds a real difference and stays at chance without one, the
condition-to-leg rule, argument errors, and the recipe end to end on a tiny policy."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from embodyrl.checkpoint import save_checkpoint
from embodyrl.eval.identifiability import (
    TRUNK_COLUMNS,
    identifiability,
    physics_change,
    probe_accuracy,
    restricted_leg,
    window_features,
)
from embodyrl.modules import URMAConfig, make_urma_actor
from embodyrl.reports.identifiability import identifiability_lines
from embodyrl.tasks.conditions import resolve_conditions

ROOT = Path(__file__).resolve().parents[2]
SMALL = URMAConfig(
    latent_dim=16, mask_dim=8, core_sizes=(32, 16), decoder_hidden=16, critic_sizes=(32, 16)
)


def test_windows_hold_consecutive_steps_of_the_probed_leg_only():
    n, s, j = 2, 12, 12
    joint = torch.arange(n * s * j * 3, dtype=torch.float32).reshape(n, s, j, 3)
    body = torch.randn(n, s, 9)
    w = window_features(joint, body, "RL", (0, 1), window=3, stride=4)
    assert w.shape == (n, 3, 3 * 3 * 2)  # windows end at steps 2, 6, 10; RL's 3 joints x 2 cols
    # The first window of trial 1: steps 0, 1, 2 of joints 6-8 (RL), columns 0 and 1.
    expected = joint[1, 0:3, 6:9][..., :2].flatten()
    torch.testing.assert_close(w[1, 0], expected)
    whole = window_features(joint, body, None, (2,), window=1, stride=1)
    assert whole.shape == (n, s, j + len(TRUNK_COLUMNS))
    torch.testing.assert_close(whole[0, 5, j:], body[0, 5, list(TRUNK_COLUMNS)])


def test_window_arguments_are_checked():
    joint, body = torch.zeros(1, 4, 12, 3), torch.zeros(1, 4, 9)
    with pytest.raises(ValueError, match="window=5 exceeds the 4 steps"):
        window_features(joint, body, "FL", (0,), window=5, stride=1)
    with pytest.raises(ValueError, match="leg='XX'"):
        window_features(joint, body, "XX", (0,), window=1, stride=1)
    with pytest.raises(ValueError, match="must be >= 1"):
        window_features(joint, body, "FL", (0,), window=0, stride=1)


def test_classifier_finds_a_difference_and_stays_at_chance_without_one():
    g = torch.Generator().manual_seed(0)
    neg = torch.randn(16, 20, 6, generator=g)
    shifted = torch.randn(16, 20, 6, generator=g) + torch.tensor(
        [6.0, 0, 0, 0, 0, 0]
    )  # Bayes accuracy 0.999
    same = torch.randn(16, 20, 6, generator=g)
    found = probe_accuracy(shifted, neg, iterations=200)
    assert found["accuracy"] > 0.95 and found["held_out_trials"] == 8
    chance = probe_accuracy(same, neg, iterations=200)
    assert 0.3 < chance["accuracy"] < 0.7
    assert chance["ci_low"] < 0.5 < chance["ci_high"]
    with pytest.raises(ValueError, match="leaves no training or no held-out trial"):
        probe_accuracy(same[:1], neg[:1])
    with pytest.raises(ValueError, match="windows differ"):
        probe_accuracy(same[:, :, :5], neg)


def test_only_a_single_restricted_leg_is_probed_on_that_leg():
    by_name = {c.name: c for c in resolve_conditions(["fr_leg_0.1", "rl_locked", "payload_7kg"])}
    assert restricted_leg(by_name["fr_leg_0.1"]) == "FR"
    assert restricted_leg(by_name["rl_locked"]) == "RL"
    assert restricted_leg(by_name["payload_7kg"]) is None
    combined = resolve_conditions(
        [
            {
                "name": "c",
                "joint_limit_scale": {"FR": 0.3},
                "trunk_mass_offset": 5.0,
                "command": {"vx": 0.5},
            }
        ]
    )[0]
    assert restricted_leg(combined) is None  # a leg and a payload: the whole body is probed


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    torch.manual_seed(0)
    actor = make_urma_actor(SMALL)
    path = tmp_path_factory.mktemp("ident") / "policy.pt"
    config = {
        "model": {k: getattr(SMALL, k) for k in ("latent_dim", "mask_dim", "decoder_hidden")}
        | {"core_sizes": list(SMALL.core_sizes), "critic_sizes": list(SMALL.critic_sizes)}
    }
    save_checkpoint(path, {"actor": actor.state_dict(), "config": config})
    return path


def test_identifiability_rows_and_refusals(checkpoint):
    kwargs = dict(trials=4, steps=12, skip=2, stride=2, windows=(1, 3), feature_sets=["q, qdot"])
    data = identifiability(checkpoint, ["fl_locked", "payload_7kg"], **kwargs)
    assert data["protocol"]["reference"] == "nominal_forward"
    assert data["protocol"]["description"] == "nominal" and data["protocol"]["trials"] == 4
    assert data["rows"]["fl_locked"]["probed"] == "FL"
    assert data["rows"]["payload_7kg"]["probed"] == "whole body"
    assert data["rows"]["fl_locked"]["trials_changed"] == 1.0  # a locked leg moves every trial
    assert set(data["rows"]["fl_locked"]["cells"]) == {"q, qdot / T=1", "q, qdot / T=3"}
    # 4 trials, 3/4 train: one held-out trial per side, each judged on its windows (10 steps
    # after the skip, stride 2: 5 windows at T=1, 4 at T=3). The interval of two values a, b is
    # (a+b)/2 +- 1.96 |a-b|/2, so each trial's accuracy is recovered and must be k / windows.
    for row in data["rows"].values():
        for name, cell in row["cells"].items():
            assert cell["held_out_trials"] == 2
            n_windows = 5 if name.endswith("T=1") else 4
            mean, half = cell["accuracy"], (cell["ci_high"] - cell["ci_low"]) / 2
            assert cell["ci_low"] + half == pytest.approx(mean)
            for per_trial in (mean - half / 1.96, mean + half / 1.96):
                hits = per_trial * n_windows
                assert hits == pytest.approx(round(hits), abs=1e-3)
                assert -1e-6 <= per_trial <= 1 + 1e-6
    # A locked leg's joints hardly move: over three steps every held-out window is told apart.
    assert data["rows"]["fl_locked"]["cells"]["q, qdot / T=3"]["accuracy"] == pytest.approx(1.0)
    text = "\n".join(identifiability_lines(data))
    assert "| fl_locked | FL |" in text and "q, qdot / T=3" in text
    with pytest.raises(ValueError, match="feature_sets"):
        identifiability(checkpoint, ["fl_locked"], feature_sets=["torque"])
    with pytest.raises(ValueError, match="reference's command"):
        identifiability(checkpoint, ["nominal_turning"], **kwargs)
    with pytest.raises(FileNotFoundError, match="no such file"):
        identifiability(checkpoint.parent / "missing.pt", ["fl_locked"])


@pytest.mark.parametrize(
    "change, message",
    [
        ({"windows": (0,)}, r"windows=\[0\]: each an integer in \[1, steps - skip = 10\]"),
        ({"windows": (11,)}, r"windows=\[11\]"),
        ({"windows": ()}, r"windows=\[\]"),
        ({"stride": 0}, r"stride=0 must be an integer >= 1"),
        ({"trials": 1}, r"trials=1: at least 2"),
    ],
)
def test_bad_windows_stride_or_trials_are_refused_before_any_rollout(
    checkpoint, monkeypatch, change, message
):
    import embodyrl.eval.identifiability as module

    monkeypatch.setattr(module, "load_policy", lambda *_: pytest.fail("loaded the policy"))
    kwargs = {"trials": 4, "steps": 12, "skip": 2, "stride": 2, "windows": (1, 3), **change}
    with pytest.raises(ValueError, match=message):
        identifiability(checkpoint, ["fl_locked"], **kwargs)


def test_recipe_writes_the_json(checkpoint, tmp_path):
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "recipes/identifiability.py",
        f"checkpoint={checkpoint}",
        f"out_dir={out}",
        "bodies=[fr_leg_0.1]",
        "trials=4",
        "steps=10",
        "skip=2",
        "stride=2",
        "windows=[2]",
        "feature_sets=[prev action]",
        f"hydra.run.dir={tmp_path / 'hydra'}",
    ]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    data = json.loads((out / "identifiability.json").read_text())
    assert list(data["rows"]) == ["fr_leg_0.1"]
    assert "| fr_leg_0.1 | FR |" in done.stdout
    assert data["protocol"]["command"].startswith("python recipes/identifiability.py")
    assert f"run the same command with out_dir={out}" in done.stdout
    assert not (out / "identifiability_partial.json").exists()  # the final file holds it all


def test_physics_change_is_zero_only_where_no_trial_moved():
    ref = torch.zeros(3, 5, 12)
    same = physics_change(ref.clone(), ref)
    assert same == {"max_joint_pos_change": 0.0, "trials_changed": 0.0}
    body = ref.clone()
    body[1, 4, 7] = 0.25
    moved = physics_change(body, ref)
    assert moved["max_joint_pos_change"] == pytest.approx(0.25)
    assert moved["trials_changed"] == pytest.approx(1 / 3)


def test_probe_is_seeded_and_leaves_the_callers_rng_alone():
    g = torch.Generator().manual_seed(1)
    pos, neg = torch.randn(8, 5, 3, generator=g) + 1.0, torch.randn(8, 5, 3, generator=g)
    torch.manual_seed(123)
    before = torch.get_rng_state()
    first = probe_accuracy(pos, neg, iterations=50, seed=4)
    assert torch.equal(torch.get_rng_state(), before)
    assert probe_accuracy(pos, neg, iterations=50, seed=4) == first


SMALL_RUN = dict(trials=4, steps=12, skip=2, stride=2, windows=(1,), feature_sets=["q, qdot"])


def test_rows_are_saved_as_they_come_and_a_rerun_measures_only_the_rest(
    checkpoint, tmp_path, monkeypatch
):
    import embodyrl.eval.identifiability as module

    partial = tmp_path / "partial.json"
    whole = identifiability(checkpoint, ["fl_locked", "payload_7kg"], partial=partial, **SMALL_RUN)
    saved = json.loads(partial.read_text())
    assert json.dumps(saved["rows"]) == json.dumps(whole["rows"])
    saved["rows"] = {"fl_locked": saved["rows"]["fl_locked"]}  # killed after its first row
    partial.write_text(json.dumps(saved))
    rolled, real = [], module.rollout_observations

    def counted(policy, cond, **kwargs):
        rolled.append(cond.name)
        return real(policy, cond, **kwargs)

    monkeypatch.setattr(module, "rollout_observations", counted)
    again = identifiability(checkpoint, ["fl_locked", "payload_7kg"], partial=partial, **SMALL_RUN)
    assert rolled == ["nominal_forward", "payload_7kg"]
    assert json.dumps(again["rows"]) == json.dumps(whole["rows"])  # as one uninterrupted run
    with pytest.raises(ValueError, match="measured with trials=4, this run has 6"):
        identifiability(checkpoint, ["fl_locked"], partial=partial, **{**SMALL_RUN, "trials": 6})


def test_a_trial_that_ends_its_episode_is_counted_in_its_row(checkpoint, monkeypatch):
    import embodyrl.eval.identifiability as module
    from embodyrl.keys import BLOWUP, NEXT

    real, calls = module.run_trials, []

    def one_blowup(env, policy, steps, **kwargs):
        rolled = real(env, policy, steps, **kwargs)
        calls.append(1)
        if len(calls) == 2:  # the body's rollout (the reference's comes first): trial 1 blows up
            rolled["steps"][NEXT, BLOWUP][1, 5] = True
        return rolled

    monkeypatch.setattr(module, "run_trials", one_blowup)
    data = identifiability(checkpoint, ["payload_7kg"], **SMALL_RUN)
    row = data["rows"]["payload_7kg"]
    assert (row["episodes_ended"], row["blowups"], row["reference_episodes_ended"]) == (1, 1, 0)
    assert "the reference 0; payload_7kg 1 (1 blow-up)." in identifiability_lines(data)[-1]
