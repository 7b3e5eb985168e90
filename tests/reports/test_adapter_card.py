"""Adapter export and card (embodyrl.reports.adapter_card, recipes/export_adapter.py) on a
tiny dataset with the smoke adapter: every file written, the card's numbers those of best.pt,
errors that name the missing path, an idempotent re-render."""

import hashlib
import json
import shutil

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from embodyrl.checkpoint import load_checkpoint
from embodyrl.data import Collection
from embodyrl.inference import ADAPTER_FORMAT
from embodyrl.io import file_sha256
from embodyrl.modules.adapters import AdapterConfig
from embodyrl.provenance import machine_label
from embodyrl.reports.adapter_card import (
    BASE_POLICY,
    export_adapter,
    render_adapter_card,
    target_line,
)
from embodyrl.tasks.band import EvaluationBand
from embodyrl.training.adapter_sl import train_adapter
from tests.data.conftest import ROOT, tiny_config
from tests.data.test_adapter_sl_training import _one_thread  # noqa: F401 (autouse: one thread)

FILES = {"adapter.pt", "metrics.csv", "dataset_card.json", "training.json", "MODEL_CARD.md",
         "learning_curve.png"}  # fmt: skip


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A smoke adapter run (30 steps) on its own tiny dataset (deletable by tests)."""
    tmp = tmp_path_factory.mktemp("adapter_card")
    data = tmp / "tiny"
    Collection(tiny_config(data, env={"episode_length": 10})).run()
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        c = compose("adapter_sl", ["adapter_sl=smoke", f"dataset={data}"])
    cfg = OmegaConf.to_container(c, resolve=True)
    cfg.pop("hydra", None)
    train_adapter(cfg, tmp / "run")
    return tmp / "run"


def test_export_writes_every_file_and_the_card_shows_best_pt(run, tmp_path):
    out = tmp_path / "adapter_explicit_lstm"
    card = export_adapter(run, out, notes="a smoke adapter")
    assert card == out / "MODEL_CARD.md" and {p.name for p in out.iterdir()} == FILES
    best, shipped = load_checkpoint(run / "best.pt"), load_checkpoint(out / "adapter.pt")
    assert shipped["format"] == ADAPTER_FORMAT and "optimizer" not in shipped  # inference form
    assert shipped["converted_from"]["sha256"] == file_sha256(run / "best.pt")
    assert all(torch.equal(v, best["adapter"][k]) for k, v in shipped["adapter"].items())
    text = card.read_text()
    assert "a smoke adapter" in text and f"best, step {best['step']})" in text
    assert f"- trained on {machine_label()}" in text  # whose wall-clock the card gives
    for group in ("nominal", "torque_limit", "range_min", "range_max", "trunk_mass"):
        norm, units = (
            best["metrics"][f"val/rmse_{group}_norm"],
            best["metrics"][f"val/rmse_{group}"],
        )
        assert f"| {group} | {norm:.4e} | {units:.4e} |" in text
    assert f"| all | {best['metrics']['val/rmse_all_norm']:.4e} | - |" in text
    targets = "the true joint columns nominal, torque_limit, range_min, range_max and the trunk"
    assert f"- targets: {targets}" in text
    training = json.loads((out / "training.json").read_text())
    assert training["steps"] == 30 and training["stopped"] == "max_steps"
    assert f"committed `{BASE_POLICY}` matches" in text  # the dataset's base policy
    assert "python recipes/adapter_sl.py " in text and "train.max_steps=30" in text
    assert f"out_dir={best['dataset']['path']}" in text  # the collect command


def test_rerender_is_idempotent_and_uses_only_the_folder(run, tmp_path):
    out = tmp_path / "a"
    first = export_adapter(run, out).read_text()
    moved = tmp_path / "b"
    shutil.copytree(out, moved)
    assert render_adapter_card(out).read_text() == first
    renamed = first.replace("# a\n", "# b\n", 1)
    renamed = renamed.replace('"base_policy", "a")', '"base_policy", "b")')
    assert render_adapter_card(moved).read_text() == renamed  # the folder's name only


def test_the_dataset_lines_say_which_nuisance_the_data_drew(run, tmp_path):
    text = export_adapter(run, tmp_path).read_text()
    assert "the embodiment randomisation's defaults at full range" in text
    data = json.loads((tmp_path / "dataset_card.json").read_text())
    data["config"]["nuisance_terms"] = "band"
    data["nuisance_terms"] = EvaluationBand().as_terms()
    (tmp_path / "dataset_card.json").write_text(json.dumps(data))
    text = render_adapter_card(tmp_path).read_text()
    assert "nuisance terms: the evaluation band's ranges (" in text and "kp_scale 0.9-1.1" in text
    assert "off: gravity_offset, push" in text and "at full range" not in text


def test_eval_json_without_an_adaptive_row_is_said(run, tmp_path):
    export_adapter(run, tmp_path)
    (tmp_path / "eval.json").write_text(json.dumps({"results": {"nominal": {"true": {}}}}))
    assert "holds no adaptive row" in render_adapter_card(tmp_path).read_text()


def test_missing_inputs_raise_naming_the_path(run, tmp_path):
    with pytest.raises(FileNotFoundError, match="run folder not found: .*nowhere"):
        export_adapter(tmp_path / "nowhere", tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="empty/best.pt not found"):
        export_adapter(tmp_path / "empty", tmp_path / "out")
    card = load_checkpoint(run / "best.pt")["dataset"]["path"] + "/card.json"
    shutil.move(card, tmp_path / "card.json")
    try:
        with pytest.raises(FileNotFoundError, match=f"dataset card not found: {card}"):
            export_adapter(run, tmp_path / "out")
    finally:
        shutil.move(tmp_path / "card.json", card)
    assert not (tmp_path / "out").exists()


def test_eval_json_with_an_adaptive_row_adds_the_closed_loop_table(run, tmp_path):
    export_adapter(run, tmp_path)
    md5 = hashlib.md5((tmp_path / "adapter.pt").read_bytes()).hexdigest()
    row = {"survival": 0.75, "trunk_mass_abs_error_kg": 1.25}
    adapter = {"checkpoint": "x/best.pt", "checkpoint_md5": md5}
    protocol = {"trials": 4, "seed": 0, "episode_s": 10.0, "band": {"sensor_noise": True},
                "failure": {"joint_speed_limit": 15.0}, "adapter": adapter}  # fmt: skip
    results = {"fr_leg_0.3": {"adaptive": row}}
    evaluation = {"results": results, "criteria": {}, "protocol": protocol}
    (tmp_path / "eval.json").write_text(json.dumps(evaluation))
    text = render_adapter_card(tmp_path).read_text()
    assert "## Closed-loop evaluation" in text and "is this card's `adapter.pt`" in text
    assert "| fr_leg_0.3 |" in text and "1.25" in text  # comparison and estimate tables


def test_the_target_line_names_what_each_kind_of_adapter_learnt():
    gains = AdapterConfig("explicit", columns=("nominal", "kp", "kd"))
    assert target_line(gains).startswith("the true joint columns nominal, kp, kd")
    assert "whole true description" in target_line(AdapterConfig("latent", latent_target="full"))
    assert "canonical Go2 elsewhere" in target_line(AdapterConfig("latent"))


def _ret(value: float, trials: int = 4) -> dict:
    return {"trials": trials, "survival": 1.0, "return": value, "return_ci_low": value - 1.0,
            "return_ci_high": value + 1.0}  # fmt: skip


def test_the_headline_sets_the_adapter_beside_the_base_policys_rows_on_the_same_trials(
    run, tmp_path
):
    out, base = tmp_path / "adapter", tmp_path / "base_policy"
    export_adapter(run, out)
    base.mkdir()
    protocol = {"trials": 4, "seed": 0, "episode_s": 10.0, "band": {"sensor_noise": True},
                "failure": {"joint_speed_limit": 15.0}, "checkpoint_md5": "a" * 32}  # fmt: skip
    base_eval = {
        "protocol": protocol,
        "results": {"fr_leg_0.1": {"true": _ret(110.0), "nominal": _ret(90.0)}},
    }
    (base / "eval.json").write_text(json.dumps(base_eval))
    adaptive = {"protocol": protocol, "results": {"fr_leg_0.1": {"adaptive": _ret(100.0)}}}
    (out / "eval.json").write_text(json.dumps(adaptive))
    text = render_adapter_card(out, base_policy=base / "policy.pt").read_text()
    headline = text[text.index("## Headline") : text.index("## Adapter")]
    assert "Oracle: return" in headline and "No Adaptation: return" in headline
    assert "| fr_leg_0.1 | yes | 110.0 ± 1.0 | 90.0 ± 1.0 | 20.0 | 0.50 |" in headline
    assert "Explicit, closes >= 80% of the gap" in headline
    adaptable = {"protocol": protocol, "results": {"fr_leg_0.1": {"adaptable": _ret(105.0)}}}
    (base / "eval_adaptable.json").write_text(json.dumps(adaptable))  # the decided Oracle
    told = render_adapter_card(out, base_policy=base / "policy.pt").read_text()
    assert "| fr_leg_0.1 | yes | 105.0 ± 1.0 | 90.0 ± 1.0 | 15.0 | 0.67 |" in told
    assert "and `" + str(base / "eval_adaptable.json") + "`" in told
    (base / "eval.json").write_text(json.dumps({**base_eval, "protocol": {**protocol, "seed": 1}}))
    other = render_adapter_card(out, base_policy=base / "policy.pt").read_text()
    assert "not compared with" in other and "protocol.seed is 0" in other
    assert "Oracle: return" not in other
