"""Escalation of physics blow-ups, and a disk that refuses the checkpoint."""

from __future__ import annotations

import errno

import pytest
import torch

from embodyrl.checkpoint import CheckpointError, load_checkpoint
from embodyrl.training import ppo as ppo_mod
from embodyrl.training.config import BlowupConfig
from embodyrl.training.metrics import BlowupError, BlowupMonitor
from embodyrl.training.ppo import PPOTrainer
from tests.training.test_ppo_trainer import QUICK, make_cfg, read_csv, steps_of


def test_monitor_warns_at_the_rate_and_fails_when_it_persists():
    counters = {}
    monitor = BlowupMonitor(BlowupConfig(warn_rate=0.1, fail_after=3), counters)
    assert monitor.update(blowups=5, env_steps=100, iteration=1) == 0.05  # below: silent
    with pytest.warns(UserWarning, match=r"iteration 2: 0.200 physics blow-ups per env step"):
        monitor.update(blowups=20, env_steps=100, iteration=2)
    assert counters["blowup_streak"] == 1
    monitor.update(blowups=0, env_steps=100, iteration=3)  # one calm iteration resets it
    assert counters["blowup_streak"] == 0
    with pytest.warns(UserWarning):
        monitor.update(30, 100, 4)
        monitor.update(30, 100, 5)
        monitor.check()  # two in a row: not yet
        monitor.update(30, 100, 6)
    with pytest.raises(BlowupError, match=r"for 3 iterations \(blowup.fail_after=3\).*iteration 6"):
        monitor.check()


def test_fail_after_zero_only_warns():
    monitor = BlowupMonitor(BlowupConfig(warn_rate=0.1, fail_after=0), {})
    with pytest.warns(UserWarning):
        for it in range(50):
            monitor.update(100, 100, it)
            monitor.check()


class BlowingUp:
    """An evaluator that makes the env report one blow-up per env step from now on (as an
    env whose every step blows up would)."""

    def __init__(self) -> None:
        self.trainer = None

    def __call__(self, policy, iteration):
        self.trainer.env.base_env.blowup_count += self.trainer.cfg.frames_per_batch
        return {}, {}


def test_persistent_blowups_stop_training_after_a_checkpoint(tmp_path):
    evaluator = BlowingUp()
    cfg = make_cfg(*QUICK, "total_frames=640", "blowup.fail_after=2", "checkpoint.every=100")
    trainer = evaluator.trainer = PPOTrainer(cfg, tmp_path, evaluator)
    with pytest.warns(UserWarning, match="blow-ups"), pytest.raises(BlowupError):
        trainer.train()
    # Iteration 1 is calm, 2 and 3 blow up on every step: stopped at 3, checkpointed, logged.
    assert load_checkpoint(tmp_path / "checkpoints" / "latest.pt")["counters"]["iteration"] == 3
    header, rows = read_csv(tmp_path)
    assert steps_of(rows) == [1, 2, 3]
    assert [float(r["train/blowup_rate"]) for r in rows] == [0.0, 1.0, 1.0]


def test_full_disk_gives_one_clear_error_and_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    trainer = PPOTrainer(make_cfg(*QUICK, "checkpoint.every=2"), tmp_path)  # iteration 0 saved
    real_save = torch.save

    def disk_full(obj, f, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", disk_full)
    with pytest.raises(CheckpointError, match=r"ckpt_000002\.pt: No space left on device") as e:
        trainer.train()
    assert e.value.__context__ is None or not isinstance(e.value.__context__, CheckpointError)
    monkeypatch.setattr(torch, "save", real_save)
    assert load_checkpoint(tmp_path / "checkpoints" / "latest.pt")["counters"]["iteration"] == 0
    assert not list((tmp_path / "checkpoints").glob(".*.tmp"))


def test_unwritable_run_folder_is_one_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the run folder should go")
    with pytest.raises(CheckpointError, match=r"run folder .*file/run is not writable"):
        PPOTrainer(make_cfg(*QUICK), blocker / "run")


def test_resume_into_a_read_only_run_folder_is_one_clear_error(tmp_path, monkeypatch):
    PPOTrainer(make_cfg(*QUICK, "total_frames=64"), tmp_path).train()
    latest = tmp_path / "checkpoints" / "latest.pt"

    def read_only(*args, **kwargs):
        raise PermissionError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(ppo_mod.tempfile, "TemporaryFile", read_only)
    with pytest.raises(CheckpointError, match=r"run folder .* is not writable: Read-only file"):
        PPOTrainer(make_cfg(*QUICK, f"resume={latest}", "total_frames=128"), tmp_path)
    monkeypatch.undo()
    assert load_checkpoint(latest)["counters"]["iteration"] == 1
