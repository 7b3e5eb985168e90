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


def test_a_pipelines_implicit_stages_count_together_and_the_urma_ancestors_do_not(tmp_path):
    chain = [  # newest first, as a card's lineage
        {"run_name": "trim", "frames": 150, "actor": "implicit", "init_from": "s1.pt"},
        {"run_name": "s1", "frames": 250, "actor": "implicit", "init_from": "nominal.pt"},
        {"run_name": "nominal", "frames": 100},  # the URMA policy both started from
    ]
    (line,) = budget_lines(implicit_state(150), lineage(tmp_path), chain)
    assert "400 frames in 2 stages from `nominal.pt`" in line and "0.50 of" in line


def test_an_implicit_runs_lineage_entry_says_so_and_a_urma_runs_does_not(tmp_path):
    from embodyrl.provenance import lineage as chain_of

    counters = {"iteration": 1, "frames": 10, "wall_clock_s": 1.0, "resumes": 0}
    (entry,) = chain_of({**implicit_state(10), "counters": counters, "init_from": None})
    assert entry["actor"] == "implicit"
    (urma,) = chain_of({"config": {"implicit": None}, "counters": counters})
    assert "actor" not in urma
