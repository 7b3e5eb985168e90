"""Adapter sweeps (embodyrl.training.adapter_sweep, embodyrl.reports.adapter_sweep) on a tiny
dataset with the smoke adapter: one json with every variant on the same budget, finished
variants not retrained, a raised budget resuming, the table and PNG, errors that name."""

import json

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import embodyrl.training.adapter_sweep as sweep
from embodyrl.data import Collection
from embodyrl.reports.adapter_sweep import plot_sweep, ranking_line, sweep_lines
from embodyrl.signals import Interrupted
from tests.data.conftest import ROOT, tiny_config
from tests.data.test_adapter_sl_training import _one_thread  # noqa: F401 (autouse: one thread)

VARIANTS = {"lstm": {"encoder": "lstm"}, "mlp": {"encoder": "mlp"}}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep_data") / "tiny"
    Collection(tiny_config(root, env={"episode_length": 10})).run()
    return root


@pytest.fixture
def calls(monkeypatch):
    """Every run folder train_adapter is called on."""
    seen = []

    def counted(cfg, run_dir):
        seen.append(run_dir.name)
        return train_adapter(cfg, run_dir)

    train_adapter = sweep.train_adapter
    monkeypatch.setattr(sweep, "train_adapter", counted)
    return seen


def base(dataset):
    """The recipe's config (configs/adapter_sweep.yaml on adapter_sl.yaml) with the smoke preset."""
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        c = compose("adapter_sweep", ["adapter_sl=smoke", f"dataset={dataset}"])
    plain = OmegaConf.to_container(c, resolve=True)
    plain.pop("hydra", None)
    assert plain["budget"] == {"max_steps": 30, "max_minutes": None}  # the train section's
    for key in ("sweep", "out_dir", "budget"):
        plain.pop(key)
    return plain


def test_sweep_trains_each_variant_on_one_budget_and_a_rerun_skips_finished(
    dataset, tmp_path, calls
):
    budget = {"max_steps": 10, "max_minutes": None}
    data = sweep.run_sweep(base(dataset), VARIANTS, tmp_path, budget, name="encoders")
    assert json.loads((tmp_path / "encoders.json").read_text()) == data
    assert calls == ["lstm", "mlp"] and list(data["variants"]) == ["lstm", "mlp"]
    assert data["protocol"]["budget"] == budget and data["binding"] == ["max_steps"]
    assert data["protocol"]["base_policy"]["sha256"] and data["protocol"]["dataset_card_sha256"]
    for name, entry in data["variants"].items():
        assert entry["budget"] == budget and entry["steps"] == 10
        assert entry["adapter"]["encoder"] == name and entry["params"] > 0
        assert entry["val_rmse"]["all_norm"] > 0 and entry["val_rmse"]["trunk_mass_norm"] > 0
        assert entry["wall_clock_s"] > 0 and entry["run_dir"] == str(tmp_path / "runs" / name)
        split = entry["body_errors"]["by_class"]  # the tiny grid: FR 0.0 and 0.1 bodies
        assert set(split) <= {"reaching", "unreached"} and split["reaching"]["width"]["windows"]
    mtime = (tmp_path / "runs/lstm/best.pt").stat().st_mtime_ns

    again = sweep.run_sweep(base(dataset), VARIANTS, tmp_path, budget, name="encoders")
    assert calls == ["lstm", "mlp"]  # nothing retrained
    assert again["variants"] == data["variants"]
    assert (tmp_path / "runs/lstm/best.pt").stat().st_mtime_ns == mtime

    more = sweep.run_sweep(base(dataset), {"lstm": VARIANTS["lstm"]}, tmp_path,
                           {"max_steps": 20, "max_minutes": None}, name="encoders")  # fmt: skip
    assert calls[2:] == ["lstm"]  # continued from latest.pt, not restarted
    assert more["variants"]["lstm"]["steps"] == 20
    steps = [r.split(",")[0] for r in (tmp_path / "runs/lstm/metrics.csv").read_text().split()]
    assert steps[1:] == ["10", "20"]

    lines = sweep_lines(data)
    assert "paper Table I" in lines[0] and "2.02e-02" in lines[2] and "2.53e-02" in lines[3]
    assert any("normalised" in line and "paper does not state" in line for line in lines)
    assert "paper" not in sweep_lines({**data, "sweep": "windows"})[0]
    for kind in ("encoders", "windows"):
        png = plot_sweep({**data, "sweep": kind}, tmp_path / f"{kind}.png")
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_encoder_ranking_is_compared_with_the_papers_order():
    def variant(enc, rmse):
        return {"val_rmse": {"all_norm": rmse}, "adapter": {"encoder": enc, "window": 20}}

    def ranking(**rmse):
        variants = {enc: variant(enc, r) for enc, r in rmse.items()}
        return ranking_line(variants)

    assert ranking(mlp=0.9, lstm=0.5, gru=0.6, transformer=0.7) == (
        "Ranking, best first: ours lstm, gru, transformer, mlp; the paper's lstm, gru, "
        "transformer, mlp (the same order)."
    )
    assert ranking(lstm=0.9, gru=0.5).endswith("the paper's lstm, gru (a different order).")


def test_named_sweeps():
    enc = sweep.sweep_variants("encoders")
    assert list(enc) == ["lstm", "gru", "mlp", "transformer"]
    assert {(v["window"], v["representation"]) for v in enc.values()} == {(20, "explicit")}
    win = sweep.sweep_variants("windows")
    assert [v["window"] for v in win.values()] == [5, 10, 20, 50, 100]
    assert {(v["encoder"], v["representation"]) for v in win.values()} == {("lstm", "explicit")}


def test_unknown_names_are_named(dataset, tmp_path, calls):
    with pytest.raises(ValueError, match="unknown sweep 'archs'"):
        sweep.run_named_sweep(base(dataset), "archs", tmp_path, {"max_steps": 10})
    with pytest.raises(ValueError, match="encodr.*sweep variant 'bad'"):
        sweep.run_sweep(base(dataset), {"bad": {"encodr": "gru"}}, tmp_path, {"max_steps": 10})
    with pytest.raises(ValueError, match="unknown budget keys \\['steps'\\]"):
        sweep.run_sweep(base(dataset), VARIANTS, tmp_path, {"steps": 10})
    union = {**base(dataset), "dataset": [str(dataset), str(dataset)]}
    with pytest.raises(ValueError, match="a sweep compares variants on one dataset"):
        sweep.run_sweep(union, VARIANTS, tmp_path, {"max_steps": 10})
    assert calls == []


def test_a_killed_call_counts_its_minutes_up_to_its_last_checkpoint(tmp_path):
    (tmp_path / sweep.LATEST).write_bytes(b"")
    end = (tmp_path / sweep.LATEST).stat().st_mtime
    sweep._write_json(tmp_path / sweep.STATE, {"seconds": 60.0, "running_since": end - 30.0})
    assert sweep._spent_seconds(tmp_path) == pytest.approx(90.0)


def test_a_variant_stopped_by_a_signal_is_not_recorded_and_the_rerun_finishes_it(
    dataset, tmp_path, monkeypatch
):
    real = sweep.train_adapter

    def stopped_at_five(cfg, run_dir):  # trains 5 steps, then reports a SIGTERM after saving
        result = real({**cfg, "train": {**cfg["train"], "max_steps": 5}}, run_dir)
        return {**result, "stopped": "interrupted", "signal": 15}

    monkeypatch.setattr(sweep, "train_adapter", stopped_at_five)
    with pytest.raises(Interrupted, match="sweep variant 'lstm'") as stop:
        sweep.run_sweep(base(dataset), VARIANTS, tmp_path, {"max_steps": 10})
    assert stop.value.exit_code == 143
    assert not (tmp_path / "runs" / "lstm" / sweep.RESULT).exists()
    assert not (tmp_path / "runs" / "mlp").exists()  # the sweep stopped there
    monkeypatch.setattr(sweep, "train_adapter", real)
    data = sweep.run_sweep(base(dataset), VARIANTS, tmp_path, {"max_steps": 10})
    assert {v: e["steps"] for v, e in data["variants"].items()} == {"lstm": 10, "mlp": 10}
    assert data["binding"] == ["max_steps"]
