"""``recipes/evaluate.py experiment=identification``: the paper's Table I and window sweep as
one experiment (collect, then every variant on the same data and budget), resumable, with its
settings refused before any work when bad."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from embodyrl.eval.paper.suite import planned
from embodyrl.paths import config_dir
from embodyrl.training.identification import KIND, identification_config

ROOT = Path(__file__).resolve().parents[2]
ENCODERS = ["lstm", "gru", "mlp", "transformer"]
#: The paper's Table I (validation MSE), typed from the paper, not read from the package.
PAPER_TABLE_I_TYPED = {"mlp": 2.53e-2, "gru": 2.28e-2, "lstm": 2.02e-2, "transformer": 2.39e-2}


def spec() -> dict:
    return yaml.safe_load((config_dir() / "experiment" / "identification.yaml").read_text())


def evaluate(out: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "recipes/evaluate.py", "experiment=identification", "size=smoke",
           f"out_dir={out}", "wandb_mode=disabled"]  # fmt: skip
    return subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)


def test_smoke_collects_trains_every_encoder_on_one_budget_and_a_rerun_trains_nothing(tmp_path):
    evaluate(tmp_path)
    doc = json.loads((tmp_path / "results.json").read_text())
    table = doc["tables"]["encoders"]
    assert list(doc["tables"]) == ["encoders"] and list(table["variants"]) == ENCODERS
    assert {e["steps"] for e in table["variants"].values()} == {3}  # the smoke budget, for all
    assert table["protocol"]["budget"] == {"max_steps": 3, "max_minutes": None}
    assert table["protocol"]["dataset"] == str(tmp_path / "dataset") == doc["dataset"]
    assert table["protocol"]["dataset_counts"]["trajectories_finished"] == 10
    assert doc["protocol"]["experiment"] == KIND
    assert "experiment=identification" in doc["protocol"]["command"]
    rows = list(csv.DictReader((tmp_path / "table.csv").read_text().splitlines()))
    assert [r["variant"] for r in rows] == ENCODERS
    for r in rows:
        assert float(r["paper_table_i"]) == PAPER_TABLE_I_TYPED[r["encoder"]]
        assert float(r["val_rmse_all_norm"]) > 0 and r["window"] == "20"  # Table I: T = 20
        assert float(r["width_rmse_reaching"]) > 0 and float(r["mass_rmse_kg"]) > 0
    assert (tmp_path / "encoders.png").stat().st_size > 1000
    trained = {v: (tmp_path / "runs" / v / "latest.pt").stat().st_mtime_ns for v in ENCODERS}
    evaluate(tmp_path)
    again = {v: (tmp_path / "runs" / v / "latest.pt").stat().st_mtime_ns for v in ENCODERS}
    assert again == trained  # finished variants are kept, not retrained
    assert json.loads((tmp_path / "results.json").read_text())["tables"] == doc["tables"]


@pytest.mark.parametrize(
    "change, words",
    [
        ({"tables": ["encoder"]}, ["experiment.tables=['encoder']", "encoders", "windows"]),
        ({"tables": []}, ["experiment.tables=[]"]),
        ({"budget": {"max_steps": 0}}, ["experiment.budget.max_steps=0", "> 0"]),
        ({"budget": {"max_steps": None}}, ["experiment.budget=", "max_steps or max_minutes"]),
        ({"budget": {"steps": 10}}, ["experiment.budget={'steps': 10}", "max_minutes"]),
        ({"collect": ["out_dir=elsewhere"]}, ["experiment.collect='out_dir=elsewhere'"]),
        ({"train": ["dataset=other"]}, ["experiment.train='dataset=other'"]),
        ({"train": "threads=2"}, ["experiment.train='threads=2'", "Hydra override strings"]),
        ({"seed": -1}, ["experiment.seed=-1"]),
        ({"tabels": ["encoders"]}, ["unknown keys ['tabels']"]),
    ],
)
def test_bad_settings_name_the_key_and_the_value(change, words):
    with pytest.raises(ValueError) as e:
        identification_config({**spec(), **change})
    for w in words:
        assert w in str(e.value)


def test_an_override_the_recipes_do_not_know_is_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match=r"experiment.train=\['nope=1'\].*nope"):
        identification_config({**spec(), "train": ["nope=1"]})
    with pytest.raises(ValueError, match=r"experiment.collect=\['trajectorie=3'\].*trajectorie"):
        identification_config({**spec(), "collect": ["trajectorie=3"]})
    cmd = [sys.executable, "recipes/evaluate.py", "experiment=identification", "size=smoke",
           f"out_dir={tmp_path}", "experiment.budget.max_steps=-5"]  # fmt: skip
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode != 0 and "experiment.budget.max_steps=-5" in done.stderr
    assert list(tmp_path.iterdir()) == []  # nothing collected, nothing trained


def test_all_plans_identification_beside_the_evaluations_with_the_common_seed():
    common = {"seed": 7, "trials": 3}
    plan = planned("all", {"experiments": ["hardware", KIND], **common}, "full",
                   {KIND: identification_config})  # fmt: skip
    assert list(plan) == ["hardware", KIND]
    assert plan["hardware"][1].trials == 3 and plan["hardware"][1].seed == 7
    ident = plan[KIND][1]
    assert ident.seed == 7 and ident.tables == ["encoders", "windows"]
    assert ident.budget == {"max_steps": 2000, "max_minutes": None}
    assert plan[KIND][0]["trials"] == 3  # the protocol records what was given
    smoke = identification_config(spec(), "smoke")
    assert smoke.tables == ["encoders"] and smoke.dataset is None and smoke.seed == 0
    at_smoke = planned(
        "all", {"experiments": [KIND], **common}, "smoke", {KIND: identification_config}
    )
    assert at_smoke[KIND][1].seed == 7 and at_smoke[KIND][1].tables == ["encoders"]
    with pytest.raises(ValueError, match="experiment.kind='sweeps'"):
        identification_config({**spec(), "kind": "sweeps"})
