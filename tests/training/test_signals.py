"""Interrupts never lose work (issue 25, 8): SIGINT, SIGTERM and SIGHUP save a checkpoint even
when stdout is a pipe that died, say so at once, print the resume command and exit with
130 / 143 / 129; an iteration stopped before its evaluation is evaluated on resume."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from embodyrl.checkpoint import load_checkpoint
from embodyrl.training.interrupts import Interrupts
from embodyrl.training.ppo import PPOTrainer
from tests.training.test_exact_resume import deterministic_rows, make_cfg

REPO = Path(__file__).resolve().parents[2]
RECIPE = REPO / "recipes" / "ppo_urma.py"
# Runs until stopped; only the interrupt saves after iteration 0.
ENDLESS = ["preset=smoke", "logging.wandb_mode=disabled", "threads=1", "total_frames=100000000",
           "max_minutes=null", "checkpoint.every=100000", "eval.every=0"]  # fmt: skip
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]


def logged_steps(run_dir: Path) -> int:
    path = run_dir / "metrics.csv"
    if not path.is_file():
        return 0
    with path.open(newline="") as f:
        return len(list(csv.DictReader(f)))


def wait_for_rows(proc: subprocess.Popen, run_dir: Path, n: int, timeout: float = 900) -> None:
    deadline = time.time() + timeout
    while logged_steps(run_dir) < n:
        assert proc.poll() is None, f"the run ended early (rc {proc.returncode})"
        assert time.time() < deadline, "the run did not log in time"
        time.sleep(0.05)


def signal_after_dead_pipe(proc: subprocess.Popen, wait_for_rows, signum: int) -> None:
    """Let ``proc`` log a row, close its stdout (the reader died), let it train on into the
    dead pipe, then send ``signum`` and wait for it to exit."""
    try:
        wait_for_rows(1)
        proc.stdout.close()  # the reader is gone (tee killed by Ctrl-C, a closed SSH session)
        wait_for_rows(3)  # it trains on, writing into the dead pipe
        proc.send_signal(signum)
        proc.wait(timeout=120)
    finally:
        proc.kill()
        proc.wait()


def default_signals() -> None:
    """In the child: the signals' default actions (a test run in the background inherits
    SIGINT ignored, and an ignored signal stays ignored by design)."""
    for signum in SIGNALS:
        signal.signal(signum, signal.SIG_DFL)


def start(run_dir: Path, stdout) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
    cmd = [sys.executable, str(RECIPE), *ENDLESS, f"hydra.run.dir={run_dir}"]
    return subprocess.Popen(
        cmd,
        cwd=REPO,
        env=env,
        stdout=stdout,
        stderr=subprocess.STDOUT,
        preexec_fn=default_signals,
    )


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_a_signal_saves_even_after_the_output_pipe_died(tmp_path, signum):
    run_dir = tmp_path / "run"
    proc = start(run_dir, subprocess.PIPE)
    signal_after_dead_pipe(proc, lambda n: wait_for_rows(proc, run_dir, n), signum)
    assert proc.returncode == 128 + signum
    rows = logged_steps(run_dir)
    saved = load_checkpoint(run_dir / "checkpoints" / "latest.pt")["counters"]["iteration"]
    assert rows >= 3 and saved >= rows  # the iterations trained are saved, not iteration 0


def test_the_message_comes_at_once_and_the_resume_command_at_exit(tmp_path):
    run_dir, log = tmp_path / "run", tmp_path / "log.txt"
    with log.open("wb") as out:
        proc = start(run_dir, out)
        try:
            wait_for_rows(proc, run_dir, 2)
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=120)
        finally:
            proc.kill()
            proc.wait()
    text = log.read_text(errors="replace")
    assert proc.returncode == 143, text[-3000:]
    assert "SIGTERM: " in text and "saving" in text
    latest = run_dir / "checkpoints" / "latest.pt"
    assert f"resume with: python recipes/ppo_urma.py resume={latest}" in text


def test_the_handler_says_what_happens_at_once_and_handles_sighup(capfd):
    from embodyrl.training.interrupts import HELD

    with Interrupts() as stop:
        with stop.protected():
            os.kill(os.getpid(), signal.SIGHUP)
            assert stop.pending  # held: the update goes on
            assert HELD in capfd.readouterr().err  # said before the update ends
        with pytest.raises(KeyboardInterrupt):
            stop.check()
    assert stop.signum == signal.SIGHUP and stop.exit_code == 129


def test_an_ignored_signal_stays_ignored():
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup
    try:
        with Interrupts():
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGHUP)  # nothing happens
    finally:
        signal.signal(signal.SIGHUP, previous)


def test_a_dead_stream_never_raises():
    from embodyrl.signals import SafeStream

    read, write = os.pipe()
    os.close(read)
    stream = os.fdopen(write, "w")
    safe = SafeStream(stream)
    safe.write("x" * 100_000)  # EPIPE: swallowed
    safe.flush()
    safe.write("more\n")  # the descriptor now points at /dev/null
    safe.flush()
    stream.close()


class IterationEvaluator:
    """Records which iteration it evaluated (as eval/* metrics)."""

    def __call__(self, policy, iteration):
        return {"eval/iteration": float(iteration)}, {}


def test_sigterm_while_learning_keeps_the_pending_evaluation_for_the_resume(tmp_path):
    straight = PPOTrainer(make_cfg(), tmp_path / "straight", IterationEvaluator())
    straight.train()

    run_dir = tmp_path / "split"
    trainer = PPOTrainer(make_cfg(), run_dir, IterationEvaluator())
    learn, calls = trainer._learn, []

    def learn_with_sigterm_in_iteration_three(data):
        calls.append(1)
        if len(calls) == 3:
            os.kill(os.getpid(), signal.SIGTERM)  # held until the update is done
        return learn(data)

    trainer._learn = learn_with_sigterm_in_iteration_three
    trainer.train()
    assert trainer.interrupted == signal.SIGTERM
    latest = run_dir / "checkpoints" / "latest.pt"
    saved = load_checkpoint(latest)
    assert saved["counters"]["iteration"] == 3 and saved["pending_eval"] is not None
    assert [r["step"] for r in deterministic_rows(run_dir)] == ["1", "2"]

    PPOTrainer(make_cfg(f"resume={latest}"), run_dir, IterationEvaluator()).train()
    rows = deterministic_rows(run_dir)
    assert [r["eval/iteration"] for r in rows] == ["1.0", "2.0", "3.0", "4.0", "5.0"]
    assert rows == deterministic_rows(tmp_path / "straight")
