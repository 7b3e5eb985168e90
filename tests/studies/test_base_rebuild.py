"""The base-rebuild study: stages side by side and the card's criteria, on scripted files."""

import csv
import json

import pytest

from experiments.base_rebuild.compare import markdown, rebuilt_stages, shipped_stages, summary

FIELDS = ["stage_index", "frames", "wall_clock_s", "train/episode_return", "train/tracking_xy"]


def write_metrics(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerows(rows)


def row(stage, frames, seconds, ret=10.0, xy=0.8):
    return dict(zip(FIELDS, [stage, frames, seconds, ret, xy], strict=True))


def card(value):
    criterion = {"value": value, "op": ">=", "threshold": 0.7, "passed": value >= 0.7}
    return {"criteria": {"nominal/tracking_xy": criterion}}


def test_stages_pair_in_pipeline_order_and_the_last_row_of_each_counts(tmp_path):
    pipeline = tmp_path / "runs" / "pipelines" / "base_policy"
    write_metrics(pipeline / "1_nominal" / "metrics.csv", [row(0, 100, 1), row(0, 200, 4)])
    write_metrics(pipeline / "2_base" / "metrics.csv", [row(1, 50, 5, ret=30.0)])
    (pipeline / "3_trim").mkdir()  # not started: no metrics, no row
    write_metrics(tmp_path / "shipped.csv", [row(0, 200, 2), row(1, 60, 3), row(2, 10, 1)])
    rebuilt = rebuilt_stages(pipeline)
    assert list(rebuilt) == ["1_nominal", "2_base"]
    assert rebuilt["1_nominal"]["frames"] == 200 and rebuilt["1_nominal"]["frames_per_s"] == 50
    result = summary(rebuilt, shipped_stages(tmp_path / "shipped.csv"), None, card(0.9))
    assert result["stages_done"] == 2 and result["stages_total"] == 3
    assert result["wall_clock_s"] == {"rebuilt": 9.0, "shipped": 5.0}  # the stages run only
    assert result["criteria_met"] is None  # no verdict yet
    text = markdown(result)
    assert "| 2_base | 50 / 60 | 5 / 3 | 10 / 20 | 30.0 / 10.0 | 0.80 / 0.80 |" in text
    assert "| nominal/tracking_xy | >= 0.7 | 0.900 | not run |" in text


def test_the_verdict_counts_each_criterion_of_the_card(tmp_path):
    shipped = [
        {"frames": 1.0, "wall_clock_s": 1.0, "return": 1.0, "tracking_xy": 1.0, "frames_per_s": 1.0}
    ]
    stages = {"1_nominal": shipped[0]}
    missed = summary(stages, shipped, card(0.65), card(0.9))
    assert missed["criteria_met"] == 0 and missed["criteria_total"] == 1
    assert "| nominal/tracking_xy | >= 0.7 | 0.900 | 0.650 (missed) |" in markdown(missed)
    assert summary(stages, shipped, card(0.75), card(0.9))["criteria_met"] == 1
    with pytest.raises(ValueError, match="the rebuild has 2 stages, the shipped lineage 1"):
        summary({**stages, "2_extra": stages["1_nominal"]}, shipped, None, card(0.9))


def test_the_study_writes_its_summary(tmp_path, monkeypatch):
    from experiments.base_rebuild import compare

    pipeline = tmp_path / "clone" / "runs" / "pipelines" / "base_policy"
    write_metrics(pipeline / "1_nominal" / "metrics.csv", [row(0, 100, 1)])
    shipped = tmp_path / "shipped"
    write_metrics(shipped / "metrics.csv", [row(0, 100, 2)])
    (shipped / "eval.json").write_text(json.dumps(card(0.9)))
    verdict = tmp_path / "clone" / "runs" / "verdict" / "eval.json"
    verdict.parent.mkdir(parents=True)
    verdict.write_text(json.dumps(card(0.8)))
    monkeypatch.setattr(compare, "SHIPPED", shipped)
    result = compare.main(["--clone", str(tmp_path / "clone"), "--out", str(tmp_path / "s.json")])
    assert result["criteria_met"] == 1
    assert json.loads((tmp_path / "s.json").read_text())["stages_done"] == 1
    with pytest.raises(SystemExit, match="does not exist"):
        compare.main(["--clone", str(tmp_path / "nowhere")])


def test_the_stage_probe_evaluates_the_missed_criteria_on_the_cards_conditions(tmp_path):
    from experiments.base_rebuild.stages import eval_command

    cmd = eval_command(tmp_path / "s.pt", tmp_path / "run")
    assert f"checkpoint={tmp_path / 's.pt'}" in cmd and "descriptions=[true]" in cmd
    assert "eval_conditions=[nominal_forward,nominal_lateral]" in cmd
    criteria = cmd[cmd.index("~criteria") + 1]
    assert "heading_deviation_rad: '<= 0.1745'" in criteria and "vy: '>= 0.2'" in criteria


def test_the_stage_table_marks_a_missed_criterion_in_bold():
    from experiments.base_rebuild.stages import CRITERIA, markdown

    names = [f"{c}/{m}" for c, ms in CRITERIA.items() for m in ms]
    rebuilt = {n: {"value": 0.1, "passed": n != "nominal_lateral/vy"} for n in names}
    shipped = {n: {"value": 0.3, "passed": True} for n in names}
    text = markdown({"8_base_trim": {"rebuilt": rebuilt, "shipped": shipped}})
    assert "nominal_lateral/vy (>= 0.2)" in text.splitlines()[0]
    row = "| 8_base_trim | 0.100 / 0.300 | 0.100 / 0.300 | **0.100** / 0.300 |"
    assert text.splitlines()[2] == row
