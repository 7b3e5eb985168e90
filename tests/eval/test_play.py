"""``recipes/play.py``'s library: settings checked before any work, captions that name the
condition, the command, what the policy is told and the estimate beside the truth."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from embodyrl.eval.adaptive_env import make_adaptive_env
from embodyrl.eval.play import (
    captioned_frames,
    changed_legs,
    check_play_config,
    play,
    play_episode,
)
from embodyrl.tasks.conditions import resolve_conditions
from tests.eval.test_adaptive_env import checkpoints  # noqa: F401 (fixture)
from tests.eval.test_adaptive_eval import POLICY


def settings(tmp_path, **overrides):
    cfg = {"policy": str(POLICY), "condition": "fr_leg_0.1", "steps": 5, "every": 1}
    cfg.update(width=64, height=48, seed=0, viewer=False, adapter=None, description=True)
    cfg["out"] = str(tmp_path / "play.gif")
    return {**cfg, **overrides}


def test_settings_are_checked_before_any_work(tmp_path):
    ok = check_play_config(settings(tmp_path))
    assert ok.condition.name == "fr_leg_0.1" and ok.description == "true"
    bad = [
        ({"steps": 0}, ValueError, r"steps=0: need an integer in \[1, 50000\]"),
        ({"every": 1.5}, ValueError, "every=1.5"),
        ({"condition": "fr_leg_7"}, ValueError, "fr_leg_7"),
        ({"policy": str(tmp_path / "x.pt")}, FileNotFoundError, "policy="),
        ({"adapter": "nope.pt"}, FileNotFoundError, "adapter='nope.pt'"),
        ({"out": str(tmp_path / "a.mp4")}, ValueError, "need a .gif path"),
        ({"description": 3}, ValueError, "description=3"),
        ({"bogus": 1}, ValueError, r"unknown play settings \['bogus'\]"),
    ]
    for override, error, match in bad:
        with pytest.raises(error, match=match):
            check_play_config(settings(tmp_path, **override))


def test_viewer_without_a_display_is_refused(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="needs a display"):
        check_play_config(settings(tmp_path, viewer=True))


def test_changed_legs_are_those_below_scale_one():
    names = ["fr_leg_0.1", "fl_locked", "payload_5kg", "nominal_forward"]
    assert [changed_legs(c) for c in resolve_conditions(names)] == [["FR"], ["FL"], [], []]


def test_caption_strip_sits_above_the_frame():
    frames = np.full((2, 40, 64, 3), 7, dtype=np.uint8)
    out = captioned_frames(frames, [["a"], ["b", "c"]])
    assert out.shape[0] == 2 and out.shape[2] == 64 and out.shape[1] > 40
    assert (out[:, -40:] == 7).all()  # the frame itself is untouched, below the strip
    assert out[0, : out.shape[1] - 40].max() > 200  # white (antialiased) text in the strip
    assert out[0, : out.shape[1] - 40].min() == 0  # on black
    with pytest.raises(ValueError, match="2 frames but 1 captions"):
        captioned_frames(frames, [["a"]])


def test_adaptive_captions_show_the_estimate_beside_the_truth(checkpoints):  # noqa: F811
    torch.manual_seed(0)
    setup = make_adaptive_env(*checkpoints, condition="fr_leg_0.1", num_envs=1, nthread=1)
    cond = resolve_conditions(["fr_leg_0.1"])[0]
    ep = play_episode(
        setup.env, setup.actor, cond, "adapter: tiny", 4, columns=setup.columns, truth=setup.truth
    )
    assert ep.poses.shape == (4, ep.model.nq) and len(ep.captions) == 4
    first = ep.captions[0]
    assert first[0] == "fr_leg_0.1: vx +0.5 m/s, vy +0.0 m/s, yaw +0.0 rad/s"
    assert first[1] == "adapter: tiny"
    true_lo = setup.truth["range_min"][0, 5].item()
    assert first[2].startswith("FR calf range est [") and f"true [{true_lo:+.2f}," in first[2]
    assert first[3].endswith("true 6.9 kg")
    assert [c[-1] for c in ep.captions[:2]] == ["t = 0.00 s", "t = 0.02 s"]


def test_an_implicit_policy_plays_on_its_history_and_refuses_a_description(tmp_path, make_implicit):
    implicit = make_implicit(tmp_path / "implicit.pt")
    episode, frames, _ = play(check_play_config(settings(tmp_path, policy=str(implicit))))
    assert episode.captions[0][1] == "its history window (implicit: no description)"
    assert frames.shape[0] == 5
    with pytest.raises(ValueError, match="an implicit policy reads no description"):
        play(check_play_config(settings(tmp_path, policy=str(implicit), description="nominal")))
