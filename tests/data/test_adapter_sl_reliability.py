"""Adapter training is reproducible and its resume exact (issue 25, 5): two fresh runs are
bit-identical; resume takes the run's own config and budget, refuses a folder without a
checkpoint, drops the CSV rows after the checkpoint; killed (SIGKILL at a random step) and
resumed equals uninterrupted; bad settings fail before any work (7)."""

from __future__ import annotations

import csv
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from embodyrl.checkpoint import load_checkpoint, save_checkpoint
from embodyrl.training import adapter_sl
from embodyrl.training.adapter_sl import BEST, LATEST, train_adapter
from tests.data.conftest import ROOT
from tests.data.test_adapter_sl_training import _one_thread  # noqa: F401 (autouse: one thread)
from tests.training.kill_run import sigkill_when
from tests.training.test_signals import default_signals, signal_after_dead_pipe

RECIPE = ROOT / "recipes" / "adapter_sl.py"


def compose_cfg(*overrides: str) -> dict:
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        c = compose("adapter_sl", list(overrides))
    plain = OmegaConf.to_container(c, resolve=True)
    plain.pop("hydra", None)
    return plain


def smoke(dataset, *overrides: str) -> dict:
    return compose_cfg("adapter_sl=smoke", f"dataset={dataset}", *overrides)


def rows(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def assert_same_state(a: dict, b: dict, what: str) -> None:
    for name, value in a["adapter"].items():
        assert torch.equal(b["adapter"][name], value), f"{what}: adapter.{name} differs"
    for i, (x, y) in enumerate(
        zip(a["optimizer"]["state"].values(), b["optimizer"]["state"].values(), strict=True)
    ):
        for key in x:
            assert torch.equal(torch.as_tensor(x[key]), torch.as_tensor(y[key])), (what, i, key)
    assert a["step"] == b["step"] and a["best"] == b["best"], what


def test_two_fresh_runs_are_bit_identical(tiny_dataset, tmp_path):
    for run in ("a", "b"):
        train_adapter(smoke(tiny_dataset), tmp_path / run)
    assert rows(tmp_path / "a") == rows(tmp_path / "b")
    a, b = (load_checkpoint(tmp_path / r / LATEST) for r in ("a", "b"))
    assert_same_state(a, b, "fresh runs")


def test_plain_resume_keeps_the_runs_own_config_and_budget(tiny_dataset, tmp_path):
    from embodyrl.training.adapter_config import resume_config

    run_dir = tmp_path / "run"
    train_adapter(smoke(tiny_dataset, "train.max_steps=20", "train.lr=5e-4"), run_dir)
    plain = compose_cfg(f"resume={run_dir}")  # no preset: the YAML says max_steps=20000
    cfg = resume_config(plain, [f"resume={run_dir}"])
    assert cfg["train"]["max_steps"] == 20 and cfg["train"]["lr"] == 5e-4
    assert cfg["adapter"]["embed_dim"] == 16 and cfg["dataset"] == str(tiny_dataset)
    more = compose_cfg(f"resume={run_dir}", "train.max_steps=30")
    cfg = resume_config(more, [f"resume={run_dir}", "train.max_steps=30"])
    assert cfg["train"]["max_steps"] == 30
    with pytest.raises(ValueError, match=r"resume: train\.lr=0\.01 differs from the run's"):
        lr = compose_cfg(f"resume={run_dir}", "train.lr=0.01")
        resume_config(lr, [f"resume={run_dir}", "train.lr=0.01"])


def test_resume_refuses_what_it_cannot_continue(tiny_dataset, tmp_path):
    from embodyrl.training.adapter_config import resume_config

    with pytest.raises(FileNotFoundError, match="no such run folder"):
        resume_config(compose_cfg(f"resume={tmp_path / 'missing'}"), [])
    empty = tmp_path / "killed_before_its_first_checkpoint"
    empty.mkdir()
    (empty / "metrics.csv").write_text("step\n")
    with pytest.raises(FileNotFoundError, match=r"holds no checkpoint \(latest\.pt\)"):
        resume_config(compose_cfg(f"resume={empty}"), [])
    run_dir = tmp_path / "run"
    train_adapter(smoke(tiny_dataset, "train.max_steps=10"), run_dir)
    with pytest.raises(ValueError, match=rf"is a file.*init_from={run_dir / BEST}"):
        resume_config(compose_cfg(f"resume={run_dir / BEST}"), [])
    shipped = tmp_path / "artifacts" / "adapter"
    shipped.mkdir(parents=True)
    with pytest.raises(ValueError, match=r"lies in an artifacts/ folder.*init_from="):
        resume_config(compose_cfg(f"resume={shipped}"), [])
    weights_only = tmp_path / "inference"
    weights_only.mkdir()
    state = load_checkpoint(run_dir / LATEST)
    save_checkpoint(weights_only / LATEST, {k: state[k] for k in ("adapter", "adapter_config")})
    with pytest.raises(ValueError, match=r"not a training checkpoint.*init_from="):
        resume_config(compose_cfg(f"resume={weights_only}"), [])


class Killed(BaseException):
    """Stands for a SIGKILL: nothing after it runs."""


def test_a_kill_between_the_csv_row_and_latest_pt_leaves_no_duplicate(
    tiny_dataset, tmp_path, monkeypatch
):
    real, saves = adapter_sl.save_checkpoint, []

    def killed_at_the_second_latest(path, state):
        saves.append(Path(path).name)
        if saves.count(LATEST) == 2:  # step 20: its row is logged, latest.pt not yet written
            raise Killed
        return real(path, state)

    monkeypatch.setattr(adapter_sl, "save_checkpoint", killed_at_the_second_latest)
    with pytest.raises(Killed):
        train_adapter(smoke(tiny_dataset), tmp_path)
    assert [r["step"] for r in rows(tmp_path)] == ["10", "20"]
    assert load_checkpoint(tmp_path / LATEST)["step"] == 10
    monkeypatch.setattr(adapter_sl, "save_checkpoint", real)
    train_adapter(smoke(tiny_dataset), tmp_path)
    assert [r["step"] for r in rows(tmp_path)] == ["10", "20", "30"]
    train_adapter(smoke(tiny_dataset), tmp_path / "straight")
    assert rows(tmp_path) == rows(tmp_path / "straight")


def test_sigkill_at_a_random_step_then_resume_equals_the_uninterrupted_run(tiny_dataset, tmp_path):
    """Weights, optimiser, counters and every metric row, whatever step the kill lands on."""
    args = ["adapter_sl=smoke", f"dataset={tiny_dataset}", "train.max_steps=400",
            "train.eval_every=10", "train.patience=1000"]  # fmt: skip
    straight, split = tmp_path / "straight", tmp_path / "split"
    train_adapter(smoke(tiny_dataset, *args[2:]), straight)
    expected = rows(straight)
    kill_after = random.Random().randrange(1, len(expected) - 1)  # rows logged before the kill
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
    sigkill_when(
        [sys.executable, str(RECIPE), *args, f"hydra.run.dir={split}"],
        tmp_path,
        env,
        # a row is logged just before its checkpoint is saved: wait for the first checkpoint
        # too, or a kill between the two (on a slow machine) leaves nothing to resume
        lambda: (split / LATEST).is_file() and len(rows(split)) >= kill_after,
        poll=0.005,
    )
    killed_at = load_checkpoint(split / LATEST)["step"]
    assert 0 < killed_at < 400, killed_at
    resumed = subprocess.run(
        [sys.executable, str(RECIPE), f"resume={split}", f"hydra.run.dir={tmp_path / 'unused'}"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert rows(split) == expected, f"killed after step {killed_at}"
    a, b = load_checkpoint(straight / LATEST), load_checkpoint(split / LATEST)
    assert_same_state(a, b, f"killed after step {killed_at}")
    assert a["metrics"] == b["metrics"] and a["best_metrics"] == b["best_metrics"]


@pytest.mark.parametrize(
    "override, message",
    [
        ("train.lr=abc", r"train\.lr must be >= 0, got 'abc'"),
        ("train.device=gpu", r"train\.device must be cpu, cuda or cuda:K, got 'gpu'"),
        ("seed=abc", r"bad config value seed='abc'"),
        ("+bogus=1", r"unknown config keys \['bogus'\] \(bogus=1\)"),
        ("logging.wandb_mode=on", r"logging\.wandb_mode='on'"),
        ("verify=maybe", r"verify='maybe'"),
        ("adapter.encoder=foo", r"encoder 'foo' is not one of \['lstm', 'gru', 'mlp'"),
        ("adapter.heads=0", r"adapter heads must be an integer >= 1, got 0"),
        ("+adapter.bogus=1", r"unknown config keys \['bogus'\] in adapter \(adapter.bogus=1\)"),
    ],
)
def test_bad_settings_are_named_before_any_work(tiny_dataset, tmp_path, override, message):
    from embodyrl.training.adapter_config import check_config
    from embodyrl.training.adapter_sl import run_recipe

    cfg = smoke(tiny_dataset, override)
    with pytest.raises(ValueError, match=message):
        check_config(cfg)
    with pytest.raises(ValueError, match=message):
        run_recipe(cfg, str(tmp_path / "run"), [override])
    assert not (tmp_path / "run").exists()


def test_a_window_longer_than_the_trajectories_is_refused_before_training(tiny_dataset, tmp_path):
    with pytest.raises(ValueError, match=r"adapter\.window=100: allowed 1\.\.24"):
        train_adapter(smoke(tiny_dataset, "adapter.window=100"), tmp_path)
    assert not (tmp_path / "metrics.csv").exists() and not (tmp_path / LATEST).exists()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGHUP], ids=["SIGINT", "SIGHUP"])
def test_a_signal_saves_the_adapter_run_after_its_stdout_died(tiny_dataset, tmp_path, signum):
    """The same interrupts as PPO's (tests/training/test_signals.py), in adapter training."""
    run_dir = tmp_path / "run"
    args = ["adapter_sl=smoke", f"dataset={tiny_dataset}", "train.max_steps=100000000",
            "train.eval_every=5", "train.patience=100000000",
            f"hydra.run.dir={run_dir}"]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
    proc = subprocess.Popen(
        [sys.executable, str(RECIPE), *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        preexec_fn=default_signals,
    )

    def wait_for_rows(n: int) -> None:
        deadline = time.time() + 900
        while not ((run_dir / "metrics.csv").is_file() and len(rows(run_dir)) >= n):
            assert proc.poll() is None and time.time() < deadline, proc.returncode
            time.sleep(0.02)

    signal_after_dead_pipe(proc, wait_for_rows, signum)
    assert proc.returncode == 128 + signum
    saved = load_checkpoint(run_dir / LATEST)
    assert saved["step"] >= 5 * len(rows(run_dir)) >= 15 and saved["stopped"] is None
