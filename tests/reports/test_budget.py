"""An implicit policy's card states its frames against the base policy's after the nominal
stage, read from the base policy's lineage; a URMA policy's card has no such line."""

from __future__ import annotations

import json

from embodyrl.reports.budget import budget_lines, frames_after_nominal


def lineage(tmp_path):
    stages = [
        {"stage": "nominal", "frames": 100},
        {"stage": "embodiment", "frames": 300},
        {"stage": "base", "frames": 500},
    ]
    path = tmp_path / "lineage.json"
    path.write_text(json.dumps({"rebuild": None, "stages": stages}))
    return path


def implicit_state(frames):
    config = {"implicit": {"hidden_sizes": [8]}, "env": {"history_window": 50}}
    return {"config": config, "counters": {"frames": frames}, "init_from": "nominal.pt"}


def test_frames_after_the_nominal_stage(tmp_path):
    assert frames_after_nominal(lineage(tmp_path)) == (800, 900)


def test_the_implicit_card_states_its_budget_against_the_base_policys(tmp_path):
    (line,) = budget_lines(implicit_state(400), lineage(tmp_path))
    assert "400 frames from `nominal.pt`" in line and "0.50 of the base policy's 800" in line
    assert "900 from scratch" in line and "window 50 steps" in line


def test_no_budget_line_for_urma_or_without_the_base_lineage(tmp_path):
    urma = {**implicit_state(400), "config": {"implicit": None, "env": {}}}
    assert budget_lines(urma, lineage(tmp_path)) == []
    assert budget_lines(implicit_state(400), tmp_path / "missing.json") == []
