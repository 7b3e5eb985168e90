"""Adapter SL training (embodyrl.training.adapter_sl) on the recipe's smoke preset: logs and
checkpoints, resume, early stopping, errors for a dataset or settings that do not fit."""

import csv
import json
import os
import re
import shutil
import signal
import time

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from embodyrl.checkpoint import save_checkpoint
from embodyrl.data import EmbodimentDataset
from embodyrl.data.targets import normalised_loss
from embodyrl.envs.description import KP_SCALE
from embodyrl.io import file_sha256
from embodyrl.modules.adapters import AdapterConfig, load_adapter
from embodyrl.provenance import machine_label
from embodyrl.robots.go2 import constants as go2
from embodyrl.training import adapter_sl
from embodyrl.training.adapter_sl import AdapterTrainConfig, adaptable_latent, train_adapter
from tests.data.conftest import POLICY, ROOT


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def cfg(dataset, *overrides):
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        c = compose("adapter_sl", ["adapter_sl=smoke", f"dataset={dataset}", *overrides])
    plain = OmegaConf.to_container(c, resolve=True)
    plain.pop("hydra", None)
    return plain


def rows(run_dir):
    with (run_dir / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("representation", ["explicit", "latent"])
def test_smoke_run_logs_group_rmse_and_keeps_a_loadable_best_checkpoint(
    tiny_dataset, tmp_path, representation
):
    result = train_adapter(cfg(tiny_dataset, f"adapter.representation={representation}"), tmp_path)
    assert result["stopped"] == "max_steps"
    logged = rows(tmp_path)
    assert [int(r["step"]) for r in logged] == [10, 20, 30]
    groups = ["nominal", "torque_limit", "range_min", "range_max"]
    groups = groups if representation == "explicit" else ["joint_latent"]
    for group in [*groups, "trunk_mass"]:
        assert float(logged[-1][f"val/rmse_{group}_norm"]) > 0
    adapter, state = load_adapter(tmp_path / "best.pt")  # weights_only=True
    assert adapter.module.cfg.representation == representation
    assert state["base_policy"]["sha256"] == file_sha256(POLICY)
    assert state["step"] == result["step"]


def test_the_gains_preset_estimates_the_pd_gains_as_two_more_groups(tiny_dataset, tmp_path):
    train_adapter(cfg(tiny_dataset, "+adapter_sl@_global_=gains"), tmp_path)
    adapter, _ = load_adapter(tmp_path / "best.pt")
    assert adapter.module.cfg.columns == (
        "nominal", "torque_limit", "kp", "kd", "range_min", "range_max"
    )  # fmt: skip
    first, last = rows(tmp_path)[0], rows(tmp_path)[-1]
    for group in ("kp", "kd", "range_min", "trunk_mass"):
        assert float(last[f"val/rmse_{group}_norm"]) > 0
    # learned, not only logged: Kp's error falls (Kd's does not move on 10 trajectories)
    assert float(last["val/rmse_kp_norm"]) < float(first["val/rmse_kp_norm"])
    # the normalisers are the dataset's own gains: the Go2's Kp / KP_SCALE on average
    kp = adapter.module.joint_mean[:, 2] * KP_SCALE
    assert torch.all((kp > 0.5 * go2.KP) & (kp < 1.5 * go2.KP))


def _same_training_state(a: dict, b: dict) -> None:
    """Weights, optimizer moments, both generators and every counter and metric equal."""
    assert a["adapter"].keys() == b["adapter"].keys()
    for name, value in a["adapter"].items():
        assert torch.equal(b["adapter"][name], value), name
    x, y = a["optimizer"]["state"], b["optimizer"]["state"]
    assert len(x) == len(y) > 0
    for i in x:
        for key in x[i]:
            assert torch.equal(torch.as_tensor(x[i][key]), torch.as_tensor(y[i][key])), (i, key)
    assert torch.equal(a["generator"], b["generator"])
    for key in ("step", "best", "bad_evals", "metrics", "best_metrics", "stopped"):
        assert a[key] == b[key], key


def test_resume_continues_exactly_as_the_uninterrupted_run(tiny_dataset, tmp_path, monkeypatch):
    straight, split = tmp_path / "straight", tmp_path / "split"
    train_adapter(cfg(tiny_dataset), straight)  # 30 steps in one session
    train_adapter(cfg(tiny_dataset, "train.max_steps=20"), split)
    first = torch.load(split / "latest.pt", weights_only=True)
    assert first["step"] == 20
    assert first["stopped"] == "max_steps" and first["wall_clock_s"] > 0
    losses = []  # the training steps the second session runs

    def counted(net, batch, kind):
        losses.append(batch.batch_size[0])
        return normalised_loss(net, batch, kind)

    monkeypatch.setattr(adapter_sl, "normalised_loss", counted)
    # only the budget is taken from the new command: the run keeps its own batch size
    more = cfg(tiny_dataset, "train.max_steps=30", "train.batch_size=16")
    result = train_adapter(more, split)
    assert losses == [32] * 10  # steps 21-30 only, with the run's batch size
    assert result["stopped"] == "max_steps" and result["step"] == 30
    assert rows(split) == rows(straight)  # every logged metric of steps 10, 20, 30
    second = torch.load(split / "latest.pt", weights_only=True)
    _same_training_state(torch.load(straight / "latest.pt", weights_only=True), second)
    assert second["wall_clock_s"] > first["wall_clock_s"]  # the sessions' times add up
    # a resume that names no train settings keeps the run's own (its 30 steps are done)
    minimal = {"seed": 0, "dataset": str(tiny_dataset), "adapter": {}}
    assert train_adapter(minimal, split)["step"] == 30
    assert [int(r["step"]) for r in rows(split)] == [10, 20, 30]


def test_the_last_step_is_validated_and_max_minutes_stops_after_a_validation(
    tiny_dataset, tmp_path
):
    result = train_adapter(cfg(tiny_dataset, "train.max_steps=25"), tmp_path / "a")
    assert [int(r["step"]) for r in rows(tmp_path / "a")] == [10, 20, 25]
    assert result["stopped"] == "max_steps"
    result = train_adapter(cfg(tiny_dataset, "train.max_minutes=1e-9"), tmp_path / "b")
    assert result["stopped"] == "max_minutes"
    assert [int(r["step"]) for r in rows(tmp_path / "b")] == [1]  # out of time after step 1
    latest = torch.load(tmp_path / "b" / "latest.pt", weights_only=True)
    assert latest["step"] == 1 and latest["stopped"] == "max_minutes"


def test_a_non_finite_loss_stops_the_run_naming_the_step(tiny_dataset, tmp_path):
    message = (
        r"^step \d+: the training loss is (nan|inf) "
        rf"\(dataset {tiny_dataset}\); latest\.pt keeps step \d+ or earlier$"
    )
    with pytest.raises(FloatingPointError, match=message):
        train_adapter(cfg(tiny_dataset, "train.lr=1e30", "train.max_grad_norm=1e30"), tmp_path)
    assert not (tmp_path / "latest.pt").exists()


def test_early_stopping_when_validation_stops_improving(tiny_dataset, tmp_path):
    result = train_adapter(
        cfg(tiny_dataset, "train.lr=0.0", "train.patience=1", "train.max_steps=1000"), tmp_path
    )
    assert result["stopped"] == "early_stopping"
    latest = torch.load(tmp_path / "latest.pt", weights_only=True)
    assert latest["step"] == 20 and latest["stopped"] == "early_stopping"


def test_init_from_starts_a_new_run_from_a_trained_adapter(tiny_dataset, tmp_path):
    first = train_adapter(cfg(tiny_dataset, "train.max_steps=30"), tmp_path / "first")
    trained = torch.load(tmp_path / "first" / "best.pt", weights_only=True)
    second = train_adapter(
        cfg(
            tiny_dataset,
            f"init_from={tmp_path / 'first' / 'best.pt'}",
            "train.lr=0.0",  # no updates: the new run validates exactly the loaded weights
            "train.max_steps=10",
            "adapter.embed_dim=8",  # ignored: the architecture is the checkpoint's
        ),
        tmp_path / "second",
    )
    assert second["step"] == 10  # a new run: its own step count
    assert second["val/rmse_all_norm"] == pytest.approx(first["val/rmse_all_norm"], rel=1e-5)
    state = torch.load(tmp_path / "second" / "best.pt", weights_only=True)
    assert state["adapter_config"] == trained["adapter_config"]
    for name, value in trained["adapter"].items():
        torch.testing.assert_close(state["adapter"][name], value, rtol=0, atol=0)


def test_init_from_a_missing_or_foreign_adapter_is_refused(tiny_dataset, tmp_path):
    with pytest.raises(FileNotFoundError, match="init_from=.*nowhere.pt: no such adapter"):
        train_adapter(cfg(tiny_dataset, f"init_from={tmp_path / 'nowhere.pt'}"), tmp_path / "a")
    train_adapter(cfg(tiny_dataset, "train.max_steps=10"), tmp_path / "b")
    state = torch.load(tmp_path / "b" / "best.pt", weights_only=True)
    state["base_policy"] = {**state["base_policy"], "sha256": "0" * 64}
    foreign = tmp_path / "foreign.pt"
    save_checkpoint(foreign, state)
    sha = file_sha256(POLICY)[:12]
    message = (
        rf"^init_from={re.escape(str(foreign))} was trained for base policy sha256 000000000000,"
        rf" but dataset {re.escape(str(tiny_dataset))} was collected with {sha}$"
    )
    with pytest.raises(ValueError, match=message):
        train_adapter(cfg(tiny_dataset, f"init_from={foreign}"), tmp_path / "c")
    anonymous = tmp_path / "anonymous.pt"  # weights that name no base policy at all
    save_checkpoint(anonymous, {k: state[k] for k in ("adapter", "adapter_config")})
    with pytest.raises(ValueError, match="was trained for base policy sha256 None, but"):
        train_adapter(cfg(tiny_dataset, f"init_from={anonymous}"), tmp_path / "d")


def test_dataset_mismatches_are_named(tiny_dataset, tmp_path):
    other = tmp_path / "other_policy.pt"
    save_checkpoint(other, {"actor": {}, "config": {}})
    sha, root = file_sha256(POLICY)[:12], re.escape(str(tiny_dataset))
    message = (
        rf"^base policy {re.escape(str(other))} \(sha256 {file_sha256(other)[:12]}\) is not the "
        rf"policy dataset {root} was collected with \({re.escape(POLICY)}, sha256 {sha}\)$"
    )
    with pytest.raises(ValueError, match=message):
        train_adapter(cfg(tiny_dataset, f"base_policy={other}"), tmp_path / "a")
    message = rf"^adapter.latent_dim=5 but dataset {root} holds 32-dim latents .*sha256 {sha}\)$"
    with pytest.raises(ValueError, match=message):
        train_adapter(
            cfg(tiny_dataset, "adapter.representation=latent", "+adapter.latent_dim=5"),
            tmp_path / "b",
        )
    with pytest.raises(FileNotFoundError, match="does not exist"):
        train_adapter(cfg(tmp_path / "nowhere"), tmp_path / "c")
    with pytest.raises(ValueError, match=r"^bad config value adapter\.window=25: allowed 1\.\.24,"):
        train_adapter(cfg(tiny_dataset, "adapter.window=25"), tmp_path / "d")
    whole = cfg(tiny_dataset, "adapter.window=24", "train.max_steps=1")
    whole = train_adapter(whole, tmp_path / "e")
    assert whole["step"] == 1  # a window as long as the trajectories is allowed


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("batch_size", 0, r"train.batch_size must be an integer >= 1, got 0"),
        ("eval_every", 2.5, r"train.eval_every must be an integer >= 1, got 2.5"),
        ("max_minutes", 0, r"train.max_minutes must be > 0 or null, got 0"),
        ("lr", -1.0, r"train.lr must be >= 0, got -1.0"),
        ("lr_schedule", "linear", r"train.lr_schedule must be one of \['constant', 'cosine'\]"),
        ("min_lr", 0.01, r"train.min_lr must be in \[0, train.lr\], got 0.01"),
    ],
)
def test_bad_train_settings_are_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        AdapterTrainConfig(**{field: value})


def test_the_cosine_schedule_falls_from_lr_to_min_lr_and_constant_stays():
    cosine = AdapterTrainConfig(lr=1e-3, min_lr=1e-5, max_steps=100, lr_schedule="cosine")
    assert cosine.lr_at(0) == pytest.approx(1e-3)
    assert cosine.lr_at(50) == pytest.approx((1e-3 + 1e-5) / 2)
    assert cosine.lr_at(100) == pytest.approx(1e-5)
    assert cosine.lr_at(150) == pytest.approx(1e-5)  # a resumed run given fewer steps
    rates = [cosine.lr_at(k) for k in range(101)]
    assert all(a >= b for a, b in zip(rates, rates[1:], strict=False))
    assert AdapterTrainConfig(lr=1e-3, max_steps=100).lr_at(99) == 1e-3


def test_a_cosine_run_steps_with_the_schedules_rate(tiny_dataset, tmp_path, monkeypatch):
    seen = []
    step = torch.optim.AdamW.step

    def record(self, *args, **kwargs):
        seen.append(self.param_groups[0]["lr"])
        return step(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.AdamW, "step", record)
    overrides = ["train.lr_schedule=cosine", "train.min_lr=0.0", "train.max_steps=30"]
    train_adapter(cfg(tiny_dataset, *overrides), tmp_path)
    expected = AdapterTrainConfig(lr=seen[0], max_steps=30, lr_schedule="cosine")
    assert seen == pytest.approx([expected.lr_at(k) for k in range(30)])
    assert seen[-1] < seen[0] / 50


def test_unknown_train_key_is_refused_before_any_work(tiny_dataset, tmp_path):
    with pytest.raises(ValueError, match=r"unknown config keys \['max_step'\] in train"):
        train_adapter(cfg(tiny_dataset, "+train.max_step=5"), tmp_path)
    assert not (tmp_path / "metrics.csv").exists()


def test_validation_rmse_is_read_against_the_mean_predictor_and_the_shipped_adapter():
    from embodyrl.training.adapter_sl import rmse_context, shipped_rmse

    shipped = shipped_rmse()
    assert shipped is not None and 0.0 < shipped < 1.0  # the shipped explicit adapter beats it
    better = rmse_context(0.62)
    assert better.startswith("val/rmse_all_norm 0.620: 1.0 is the mean predictor")
    assert "better than it" in better and "no better" not in better
    assert f"the shipped adapter_explicit reached {shipped:.3f}" in better
    assert "no better than it" in rmse_context(1.013)
    assert "no better than it" in rmse_context(1.0)  # equal to the mean predictor
    assert rmse_context(None) is None
    assert shipped_rmse("base_policy") is None  # a shipped model without a validation RMSE
    assert shipped_rmse("no_such_model") is None


def test_adaptable_latent_targets_need_the_datasets_own_base_policy(tiny_dataset, tmp_path):
    """The targets come from the base policy the card names, or from ``base_policy`` (the
    same file elsewhere); a card whose policy is gone is refused naming what to pass."""
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    card = json.loads((copy / "card.json").read_text())
    gone = tmp_path / "moved_away.pt"
    card["base_policy"]["path"] = str(gone)
    (copy / "card.json").write_text(json.dumps(card))
    latent = ["adapter.representation=latent", "train.max_steps=10"]
    message = (
        rf"^a latent adapter with latent_target='adaptable' needs the dataset's base policy "
        rf"\(sha256 {card['base_policy']['sha256'][:12]}\) to compute its targets; "
        rf"{re.escape(str(gone))} is not it: pass base_policy=<that checkpoint>$"
    )
    with pytest.raises(ValueError, match=message):
        train_adapter(cfg(copy, *latent), tmp_path / "a")
    moved = tmp_path / "elsewhere.pt"
    shutil.copy(POLICY, moved)
    result = train_adapter(cfg(copy, *latent, f"base_policy={moved}"), tmp_path / "b")
    assert result["step"] == 10
    labeller = adaptable_latent({}, EmbodimentDataset(tiny_dataset), AdapterConfig(latent_dim=32))
    assert not labeller.encoder.training  # the frozen E_lat: eval mode, no gradients
    assert not any(p.requires_grad for p in labeller.parameters())


def test_the_recipe_trains_prints_its_result_and_how_to_resume(tiny_dataset, tmp_path, capsys):
    from embodyrl.training.adapter_sl import run_recipe

    run = tmp_path / "run"
    assert run_recipe(cfg(tiny_dataset, "train.max_steps=10", "threads=2"), run, []) == 0
    assert torch.get_num_threads() == 2
    out = capsys.readouterr().out.splitlines()
    # said first, for a run killed without a word, and again at its end
    assert out[0] == f"if it stops (even killed): python recipes/adapter_sl.py resume={run}"
    assert out[1] == f"resume with: python recipes/adapter_sl.py resume={run}"
    result = dict(line.split(": ", 1) for line in out[2:-1])
    assert list(result) == sorted(result)
    assert result["run_dir"] == str(run) and result["step"] == "10"
    assert result["stopped"] == "max_steps"
    rmse = float(result["val/rmse_all_norm"])
    assert out[-1].startswith(f"val/rmse_all_norm {rmse:.3f}: 1.0 is the mean predictor")
    # resume: the run's own folder and config, however the output folder is given
    again = [f"resume={run}", "train.max_steps=20"]
    assert run_recipe(cfg(tiny_dataset, *again), tmp_path / "unused", again) == 0
    assert not (tmp_path / "unused").exists()
    assert torch.load(run / "latest.pt", weights_only=True)["step"] == 20
    assert [int(r["step"]) for r in rows(run)] == [10, 20]
    differs = [f"resume={run}", "train.lr=0.01"]  # not the run's own: refused, not trained
    with pytest.raises(ValueError, match=r"resume: train\.lr=0\.01 differs from the run's"):
        run_recipe(cfg(tiny_dataset, *differs), tmp_path / "unused", differs)


def test_a_finished_run_run_again_trains_and_writes_nothing(tiny_dataset, tmp_path):
    early = cfg(tiny_dataset, "train.lr=0.0", "train.patience=1", "train.max_steps=1000")
    first = train_adapter(early, tmp_path)
    files = {f: (tmp_path / f).read_bytes() for f in ("latest.pt", "best.pt", "metrics.csv")}
    again = train_adapter(early, tmp_path)  # early stopping is an end, not a pause
    assert again == first and again["stopped"] == "early_stopping"
    assert {f: (tmp_path / f).read_bytes() for f in files} == files
    state = torch.load(tmp_path / "latest.pt", weights_only=True)
    state.pop("stopped")  # a checkpoint from before it was recorded: its patience tells
    save_checkpoint(tmp_path / "latest.pt", state)
    files = {f: (tmp_path / f).read_bytes() for f in files}
    assert train_adapter(early, tmp_path)["stopped"] == "early_stopping"
    assert {f: (tmp_path / f).read_bytes() for f in files} == files
    train_adapter(cfg(tiny_dataset, "train.max_steps=20"), tmp_path / "b")
    files = (tmp_path / "b" / "latest.pt").read_bytes()
    assert train_adapter(cfg(tiny_dataset, "train.max_steps=20"), tmp_path / "b")["step"] == 20
    assert (tmp_path / "b" / "latest.pt").read_bytes() == files


def test_max_minutes_counts_the_training_time_of_every_session(tiny_dataset, tmp_path):
    """A killed and resumed run trains no longer than an uninterrupted one would."""
    train_adapter(cfg(tiny_dataset, "train.max_steps=10"), tmp_path)
    state = torch.load(tmp_path / "latest.pt", weights_only=True)
    save_checkpoint(tmp_path / "latest.pt", {**state, "wall_clock_s": 120.0})  # 2 min spent
    spent = train_adapter(cfg(tiny_dataset, "train.max_minutes=2"), tmp_path)
    assert spent["stopped"] == "max_minutes"
    assert torch.load(tmp_path / "latest.pt", weights_only=True)["step"] == 10  # none trained
    more = train_adapter(cfg(tiny_dataset, "train.max_minutes=60"), tmp_path)  # 58 min left
    assert more["stopped"] == "max_steps" and more["step"] == 30


def test_a_signal_during_the_recipe_saves_the_step_and_exits_128_plus_it(
    tiny_dataset, tmp_path, monkeypatch
):
    from embodyrl.training.adapter_sl import run_recipe

    steps = []

    def signalled(net, batch, kind):
        steps.append(batch.batch_size[0])
        if len(steps) == 3:
            os.kill(os.getpid(), signal.SIGTERM)  # held until step 3 is done
        return normalised_loss(net, batch, kind)

    monkeypatch.setattr(adapter_sl, "normalised_loss", signalled)
    assert run_recipe(cfg(tiny_dataset), tmp_path / "run", []) == 128 + signal.SIGTERM
    latest = torch.load(tmp_path / "run" / "latest.pt", weights_only=True)
    assert latest["step"] == 3 and latest["stopped"] is None  # an interrupted session: none
    # stopped before its first validation: nothing validated, nothing counted against patience
    assert latest["best"] == float("inf") and latest["bad_evals"] == 0
    assert latest["best_metrics"] == {} and not (tmp_path / "run" / "best.pt").exists()


def test_a_checkpoint_records_its_data_settings_and_normalisers(tiny_dataset, tmp_path):
    started = time.time()
    train_adapter(cfg(tiny_dataset, "train.max_steps=10", "train.lr=0.0"), tmp_path)
    elapsed = time.time() - started
    card = json.loads((tiny_dataset / "card.json").read_text())
    state = torch.load(tmp_path / "best.pt", weights_only=True)
    assert set(state) == {"adapter", "adapter_config", "optimizer", "generator", "rng", "step",
                          "best", "bad_evals", "best_metrics", "wall_clock_s", "stopped",
                          "metrics", "config", "dataset", "features", "base_policy", "commits",
                          "machines", "content_sha256"}  # fmt: skip
    assert state["machines"] == [machine_label()]  # what its wall-clock was measured on
    assert state["step"] == 10 and state["bad_evals"] == 0 and state["stopped"] is None
    assert 0 < state["wall_clock_s"] <= elapsed + 0.05  # this session's time only (rounded)
    group = state["optimizer"]["param_groups"][0]
    assert group["lr"] == 0.0 and group["weight_decay"] == 0.0  # the config's, not AdamW's
    assert state["dataset"] == {
        "path": str(tiny_dataset),
        "counts": card["counts"],
        "sha256": card["data_sha256"],
    }
    assert state["features"] == card["features"] and state["base_policy"] == card["base_policy"]
    assert state["config"]["train"] == {**AdapterTrainConfig().__dict__, "batch_size": 32,
                                        "max_steps": 10, "eval_every": 10, "val_windows": 64,
                                        "stats_windows": 256, "lr": 0.0}  # fmt: skip
    assert state["config"]["adapter"]["latent_dim"] == 32  # the dataset's, filled in
    # the normalisers: the mean and spread of the targets of 256 training rows drawn with the
    # run's seeded generator (seed 0), the first thing it draws
    train = EmbodimentDataset(tiny_dataset, "train")
    train.select_columns(state["adapter_config"]["columns"])
    rows_ = train.sample(256, 1, torch.Generator().manual_seed(0))
    joint, body = rows_["joint_params"], rows_["body_description"]
    torch.testing.assert_close(state["adapter"]["joint_mean"], joint.mean(0))
    torch.testing.assert_close(state["adapter"]["body_mean"], body.mean(0))
    torch.testing.assert_close(state["adapter"]["body_std"], body.std(0))


def test_a_union_of_datasets_is_recorded_part_by_part(tiny_dataset, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    both = f"dataset=[{tiny_dataset},{copy}]"
    train_adapter(cfg(tiny_dataset, both, "train.max_steps=10"), tmp_path / "run")
    state = torch.load(tmp_path / "run" / "best.pt", weights_only=True)
    sha = json.loads((tiny_dataset / "card.json").read_text())["data_sha256"]
    assert state["dataset"]["path"] == [str(tiny_dataset), str(copy)]
    assert state["dataset"]["sha256"] == [sha, sha]
    assert state["dataset"]["counts"]["train"]["steps"] == 2 * 192


def test_validation_covers_the_evenly_spaced_windows_it_is_given(tiny_dataset, tmp_path):
    from embodyrl.data.targets import GroupErrors
    from embodyrl.training.adapter_sl import validate

    train_adapter(cfg(tiny_dataset, "train.max_steps=10"), tmp_path)
    adapter, _ = load_adapter(tmp_path / "best.pt")
    net = adapter.module
    val = EmbodimentDataset(tiny_dataset, "val")
    val.select_columns(net.cfg.columns)
    first = GroupErrors(net)  # the one window of limit 1: the split's first row
    first.add(val.windows(val.rows[:1], 5))
    assert validate(net, val, 5, 1) == first.rmse()
    every = GroupErrors(net)
    every.add(val.windows(val.rows, 5))
    got = validate(net, val, 5, None)
    assert got.keys() == every.rmse().keys() and got != first.rmse()
    for key, value in every.rmse().items():
        assert got[key] == pytest.approx(value, rel=1e-5), key
    assert net.training  # left in training mode


def _flip_a_byte(path):
    data = bytearray(path.read_bytes())
    data[5] ^= 0x10
    path.write_bytes(bytes(data))


def test_damaged_data_is_refused_unless_verify_is_off(tiny_dataset, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    _flip_a_byte(copy / "val" / "features.memmap")  # the first validation trajectory: 4
    with pytest.raises(ValueError, match=r"trajectory 4 \(val\) has sha256"):
        train_adapter(cfg(copy, "train.max_steps=1"), tmp_path / "a")
    _flip_a_byte(copy / "train" / "features.memmap")  # and trajectory 0
    with pytest.raises(ValueError, match=r"trajectory 0 \(train\) has sha256"):
        train_adapter(cfg(copy, "train.max_steps=1"), tmp_path / "b")
    minimal = {"seed": 0, "dataset": str(copy), "adapter": {}, "train": {}}  # no verify: on
    with pytest.raises(ValueError, match=r"trajectory 0 \(train\) has sha256"):
        train_adapter(minimal, tmp_path / "c")
    unchecked = cfg(copy, "train.max_steps=1", "verify=false")
    assert train_adapter(unchecked, tmp_path / "d")["step"] == 1


def test_a_resumed_run_takes_only_its_budget_threads_verify_and_wandb_mode_from_the_command():
    from embodyrl.training.adapter_sl import _resumed_config

    saved = {"seed": 0, "threads": 1, "verify": True,
             "train": {"max_steps": 20, "max_minutes": None, "lr": 1e-3},
             "logging": {"project": "p", "wandb_mode": "disabled"}}  # fmt: skip
    given = {"seed": 5, "threads": 3, "verify": False,
             "train": {"max_steps": 40, "max_minutes": 2.0, "lr": 0.5},
             "logging": {"project": "q", "wandb_mode": "offline"}}  # fmt: skip
    assert _resumed_config(saved, given) == {
        "seed": 0,
        "threads": 3,
        "verify": False,
        "train": {"max_steps": 40, "max_minutes": 2.0, "lr": 1e-3},
        "logging": {"project": "p", "wandb_mode": "offline"},
    }
    assert _resumed_config(saved, {}) == saved  # nothing given: the run's own
    assert saved["train"]["max_steps"] == 20  # and the saved config is left as it was


def test_an_unknown_adapter_key_is_named(tiny_dataset, tmp_path):
    message = r"unknown config keys \['width'\] in adapter \(adapter\.width=3\)"
    with pytest.raises(ValueError, match=message):
        train_adapter(cfg(tiny_dataset, "+adapter.width=3"), tmp_path)


def test_a_run_started_from_an_adapter_resumes_from_its_own_weights(
    tiny_dataset, tmp_path, monkeypatch
):
    train_adapter(cfg(tiny_dataset, "train.max_steps=10"), tmp_path / "first")
    start = f"init_from={tmp_path / 'first' / 'best.pt'}"
    train_adapter(cfg(tiny_dataset, start, "train.max_steps=20"), tmp_path / "straight")
    train_adapter(cfg(tiny_dataset, start, "train.max_steps=10"), tmp_path / "split")
    steps = []

    def counted(net, batch, kind):
        steps.append(1)
        return normalised_loss(net, batch, kind)

    monkeypatch.setattr(adapter_sl, "normalised_loss", counted)
    train_adapter(cfg(tiny_dataset, start, "train.max_steps=20"), tmp_path / "split")
    assert len(steps) == 10  # it went on from step 10, not from the init_from weights again
    runs = ("straight", "split")
    _same_training_state(*(torch.load(tmp_path / r / "latest.pt", weights_only=True) for r in runs))
