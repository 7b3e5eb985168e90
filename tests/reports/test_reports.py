"""Generated reports: tables and cards come from eval.json, only marked document sections are
rewritten, and the committed artifacts can be re-rendered without touching policy.pt."""

from __future__ import annotations

import json

import pytest
import torch

from embodyrl.checkpoint import CheckpointError
from embodyrl.reports.model_card import render_card, write_evaluation
from embodyrl.reports.results_doc import section_name, update_document, update_sections
from embodyrl.reports.tables import (
    comparison_table,
    criteria_lines,
    detail_table,
    estimate_table,
    survival_cell,
)

SUMMARY = {
    "trials": 100,
    "episode_s": 20.0,
    "survival": 0.93,
    "survival_ci_low": 0.862,
    "survival_ci_high": 0.966,
    "fell": 0.05,
    "overspeed": 0.02,
    "time_to_failure_s": 4.25,
    "distance_m": 8.123,
    "commanded_distance_m": 10.0,
    "return": 40.0,
    "return_ci_low": 38.0,
    "return_ci_high": 42.0,
    "cmd_vx": 0.5,
    "cmd_vy": 0.0,
    "cmd_yaw_rate": 0.0,
}
RESULTS = {
    "fr_leg_0.3": {
        "true": SUMMARY,
        "nominal": {**SUMMARY, "survival": 0.1, "time_to_failure_s": None},
    }
}
VERDICTS = {
    "fr_leg_0.3/survival": {"value": 0.93, "op": ">=", "threshold": 0.8, "passed": True},
    "fr_leg_0.3/progress_speed": {"value": 0.2, "op": ">=", "threshold": 0.25, "passed": False},
}
PROTOCOL = {
    "trials": 100,
    "seed": 123,
    "episode_s": 20.0,
    "band": {"sensor_noise": True},
    "failure": {"joint_speed_limit": 15.0},
    "commit": "abc123",
    "command": "python recipes/evaluate_locomotion.py checkpoint=x",
}


def test_tables_show_oracle_against_no_adaptation():
    table = comparison_table(RESULTS)
    assert table[0].count("Oracle") == 3 and table[0].count("No Adaptation") == 3
    assert table[2] == (
        "| fr_leg_0.3 | 0.50, 0.00, 0.00 | 0.93 [0.86, 0.97] (n=100) | 8.12 / 10.0 | 40.0 ± 2.0 "
        "| 0.10 [0.86, 0.97] (n=100) | 8.12 / 10.0 | 40.0 ± 2.0 |"
    )
    detail = detail_table(RESULTS)
    assert detail[2].startswith("| fr_leg_0.3 | Oracle | 0.05 | 0.02 | 4.2 |")
    assert detail[3].startswith("| fr_leg_0.3 | No Adaptation | 0.05 | 0.02 | - |")
    assert survival_cell({"survival": 1.0}) == "1.00"  # an older flat summary still renders
    assert criteria_lines(VERDICTS) == [
        "- fr_leg_0.3/survival: PASS (0.930; needs >= 0.8)",
        "- fr_leg_0.3/progress_speed: **FAIL** (0.200; needs >= 0.25)",
    ]


def fake_artifact(tmp_path):
    state = {
        "counters": {"frames": 1000, "iteration": 2, "wall_clock_s": 60.0, "resumes": 0},
        "config": {"run_name": "toy"},
        "commits": ["c1"],
    }
    torch.save(state, tmp_path / "policy.pt")
    write_evaluation(tmp_path, RESULTS, VERDICTS, notes="A toy.", protocol=PROTOCOL)
    return state


def test_the_card_is_rendered_from_eval_json(tmp_path):
    fake_artifact(tmp_path)
    before = (tmp_path / "policy.pt").read_bytes()
    text = render_card(tmp_path).read_text()
    assert (tmp_path / "policy.pt").read_bytes() == before
    assert "A toy." in text and "100 trials per condition (seed 123)" in text
    assert "**Fails 1 of 2 criteria: fr_leg_0.3/progress_speed.**" in text
    assert "| fr_leg_0.3 | 0.50, 0.00, 0.00 | 0.93 [0.86, 0.97]" in text
    assert PROTOCOL["command"] in text
    saved = json.loads((tmp_path / "eval.json").read_text())
    assert saved["results"] == RESULTS and saved["criteria"] == VERDICTS


def test_only_the_marked_sections_of_a_document_are_regenerated(tmp_path):
    art = tmp_path / "toy"
    art.mkdir()
    fake_artifact(art)
    doc = tmp_path / "results.md"
    doc.write_text(
        "# Results\nhand-written intro\n<!-- BEGIN GENERATED: toy -->\nold table\n"
        "<!-- END GENERATED: toy -->\nhand-written outro\n"
    )
    assert update_document(doc, [art]) == ["toy"]
    text = doc.read_text()
    assert "old table" not in text and "hand-written intro" in text and "hand-written outro" in text
    assert "| fr_leg_0.3 | 0.50, 0.00, 0.00 | 0.93" in text
    assert update_document(doc, [art]) == ["toy"] and doc.read_text() == text  # idempotent
    other = tmp_path / "other"
    other.mkdir()
    fake_artifact(other)
    with pytest.raises(
        ValueError, match=r"no '<!-- BEGIN GENERATED: name -->' section for \['other'\]"
    ):
        update_document(doc, [art, other])
    assert update_document(doc, []) == [] and doc.read_text() == text  # others left alone


def test_named_sections_are_replaced_and_an_unmarked_name_is_refused(tmp_path):
    doc = tmp_path / "results.md"
    doc.write_text(
        "a\n<!-- BEGIN GENERATED: sweep:encoders -->\nold\n"
        "<!-- END GENERATED: sweep:encoders -->\nb\n"
    )
    assert update_sections(doc, {"sweep:encoders": "| new |\n"}) == ["sweep:encoders"]
    assert doc.read_text() == (
        "a\n<!-- BEGIN GENERATED: sweep:encoders -->\n| new |\n"
        "<!-- END GENERATED: sweep:encoders -->\nb\n"
    )
    with pytest.raises(ValueError, match=r"\['sweep:windows'\]"):
        update_sections(doc, {"sweep:windows": "x\n"})
    assert section_name(tmp_path / "sweep", "windows.json") == "sweep:windows"
    assert section_name(tmp_path / "run", "eval.json") == "run"


class Payload:
    """Pickles to a call of ``exit``: a checkpoint that would run code when fully unpickled."""

    def __reduce__(self):
        return (exit, (3,))


def test_the_card_refuses_a_policy_that_would_run_code(tmp_path):
    state = fake_artifact(tmp_path)
    torch.save({**state, "payload": Payload()}, tmp_path / "policy.pt")
    with pytest.raises(CheckpointError, match=r"refusing to load checkpoint .*policy\.pt"):
        render_card(tmp_path)
    assert not (tmp_path / "MODEL_CARD.md").exists()


def test_an_adaptive_row_adds_its_columns_and_its_estimate_table():
    explicit = {**SUMMARY, "trunk_mass_abs_error_kg": 0.5, "trunk_mass_bias_kg": -0.25}
    explicit |= {"estimate_rmse": 0.02, "estimate_rmse_range_max": 0.04}
    latent = {**SUMMARY, "trunk_mass_abs_error_kg": 1.0, "trunk_mass_bias_kg": 0.5}
    results = {
        "fr_leg_0.3": {**RESULTS["fr_leg_0.3"], "adaptive": explicit},
        "payload_5kg": {"true": SUMMARY, "adaptive": latent},
    }
    assert comparison_table(results)[0].count("Adaptive") == 3
    assert comparison_table(RESULTS)[0].count("Adaptive") == 0
    assert estimate_table(RESULTS) == []
    table = estimate_table(results)
    assert table[0].startswith("| condition | trunk mass abs. error (kg) | trunk mass bias (kg) |")
    # only the joint columns some adapter estimated get a column (range max here)
    assert table[0].endswith("| joint RMSE (all) | range max |")
    assert table[2] == "| fr_leg_0.3 | 0.50 | -0.25 | 0.0200 | 0.0400 |"
    assert table[3] == "| payload_5kg | 1.00 | +0.50 | - | - |"
    gains = {**explicit, "estimate_rmse_kp": 0.1}
    with_gains = estimate_table({"fr_leg_0.3": {"adaptive": gains}})
    assert with_gains[0].endswith("| joint RMSE (all) | kp | range max |")


def test_criteria_in_one_sentence_count_and_mark_the_failures():
    from embodyrl.reports.tables import criteria_sentence

    verdicts = {
        "nominal/survival": {"value": 0.97, "op": ">=", "threshold": 0.95, "passed": True},
        "nominal/vx": {"value": 0.1, "op": ">=", "threshold": 0.25, "passed": False},
    }
    text = criteria_sentence(verdicts)
    assert text.startswith("Criteria met: 1 of 2.")
    assert "nominal/survival 0.970 (>= 0.95)" in text
    assert "**nominal/vx: FAIL** 0.100 (>= 0.25)" in text
