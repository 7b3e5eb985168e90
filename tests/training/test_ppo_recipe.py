"""``recipes/ppo_urma.py`` end to end (subprocesses, smoke preset): the run folder, resume from
the checkpoint's config alone, refused overrides, kills at the worst moments."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from embodyrl.checkpoint import load_checkpoint
from embodyrl.training.resume import run_dir_for_resume
from tests.training.kill_run import sigkill_when

REPO = Path(__file__).resolve().parents[2]
RECIPE = REPO / "recipes" / "ppo_urma.py"
QUICK = ["preset=smoke", "logging.wandb_mode=disabled", "threads=1"]
TIMING = ("wall_clock_s", "perf/")
# Runs the recipe with torch.save killing the process (SIGKILL) on its N-th call, after it
# wrote part of the file: a kill in the middle of that checkpoint save.
KILL_ON_SAVE = """
import os, runpy, signal, sys, torch
n, real, calls = int(sys.argv[1]), torch.save, [0]
def save(obj, f, *args, **kwargs):
    calls[0] += 1
    if calls[0] == n:
        f.write(b"half a checkpoint"); f.flush(); os.kill(os.getpid(), signal.SIGKILL)
    real(obj, f, *args, **kwargs)
torch.save = save
sys.argv = [sys.argv[2], *sys.argv[3:]]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def recipe(*args: str, cwd: Path, prefix: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
    cmd = [sys.executable, *prefix, str(RECIPE), *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def rows_of(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def steps_of(run_dir: Path) -> list[int]:
    return [int(r["step"]) for r in rows_of(run_dir)]


def deterministic(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if not k.startswith(TIMING)} for r in rows]


def check(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return proc.stdout


def test_recipe_script_smoke(tmp_path):
    """The one-line smoke test: ``python recipes/ppo_urma.py preset=smoke``."""
    run_dir = tmp_path / "run"
    out = check(recipe(*QUICK, f"hydra.run.dir={run_dir}", cwd=tmp_path))
    assert f"run dir: {run_dir}" in out and "train/reward" in out
    assert (run_dir / "checkpoints" / "latest.pt").is_file()
    assert steps_of(run_dir) == [1, 2, 3]
    assert (run_dir / "config.yaml").is_file() and (run_dir / ".hydra").is_dir()
    assert not (run_dir / "wandb").exists()


@pytest.mark.parametrize(
    "override, message",
    [
        ("eval.conditions=[nope]", "nope"),
        ("eval.num_envs=0", "eval.num_envs=0"),
    ],
)
def test_bad_settings_fail_before_anything_is_built(tmp_path, override, message):
    run_dir = tmp_path / "run"
    proc = recipe(*QUICK, override, f"hydra.run.dir={run_dir}", cwd=tmp_path)
    assert proc.returncode != 0 and message in proc.stderr, proc.stderr[-3000:]
    assert not (run_dir / "checkpoints").exists() and not (run_dir / "metrics.csv").exists()


def test_resume_alone_takes_the_runs_config_and_stays_in_its_folder(tmp_path):
    run_dir = tmp_path / "run"
    check(recipe(*QUICK, "total_frames=128", f"hydra.run.dir={run_dir}", cwd=tmp_path))
    assert steps_of(run_dir) == [1, 2]
    hydra_snapshot = (run_dir / ".hydra" / "config.yaml").read_text()
    config = (run_dir / "config.yaml").read_text()
    latest = run_dir / "checkpoints" / "latest.pt"

    # No preset, only a resumable override: the checkpoint's config (smoke, 8 envs) is used.
    out = check(recipe(f"resume={latest}", "total_frames=192", cwd=tmp_path))
    assert f"run dir: {run_dir}" in out
    assert steps_of(run_dir) == [1, 2, 3]
    assert load_checkpoint(latest)["config"]["num_envs"] == 8
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no stray Hydra folder
    assert (run_dir / ".hydra" / "config.yaml").read_text() == hydra_snapshot
    assert (run_dir / "config.yaml").read_text() == config


def test_kill_during_the_first_checkpoint_save_leaves_a_resumable_run(tmp_path):
    run_dir = tmp_path / "run"
    # torch.save call 1: the iteration-0 checkpoint; call 2: iteration 1's, killed midway.
    killed = recipe(
        *QUICK, f"hydra.run.dir={run_dir}", cwd=tmp_path, prefix=("-c", KILL_ON_SAVE, "2")
    )
    assert killed.returncode == -signal.SIGKILL
    ckpts = run_dir / "checkpoints"
    assert list(ckpts.glob(".*.tmp"))  # the half-written save
    latest = ckpts / "latest.pt"
    assert load_checkpoint(latest)["counters"]["iteration"] == 0
    check(recipe(f"resume={latest}", cwd=tmp_path))
    assert steps_of(run_dir) == [1, 2, 3]  # row 1 of the killed run dropped, logged again
    assert not list(ckpts.glob(".*.tmp"))  # stale temp files cleared on start


def test_sigkill_mid_run_then_resume_equals_the_uninterrupted_run(tmp_path):
    """N iterations straight == k iterations + SIGKILL + resume + N - k, metric for metric
    (evaluation included) and weight for weight."""
    args = [*QUICK, "total_frames=1920", "+randomization.curriculum={initial_level:0.5,step:0.1}"]
    straight = tmp_path / "straight"
    check(recipe(*args, f"hydra.run.dir={straight}", cwd=tmp_path))

    split = tmp_path / "split"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
    sigkill_when(
        [sys.executable, str(RECIPE), *args, f"hydra.run.dir={split}"],
        tmp_path,
        env,
        lambda: (split / "checkpoints" / "latest.pt").is_file() and len(rows_of(split)) >= 4,
        poll=0.02,
    )
    latest = split / "checkpoints" / "latest.pt"
    killed_at = load_checkpoint(latest)["counters"]["iteration"]
    assert 0 < killed_at < 30
    check(recipe(f"resume={latest}", cwd=tmp_path))

    expected, actual = deterministic(rows_of(straight)), deterministic(rows_of(split))
    assert [r["step"] for r in actual] == [str(i) for i in range(1, 31)]
    for want, got in zip(expected, actual, strict=True):
        assert got == want, f"iteration {want['step']} differs (killed after {killed_at})"
    a, b = load_checkpoint(straight / "checkpoints" / "latest.pt"), load_checkpoint(latest)
    for part in ("actor", "critic"):
        for name, weight in a[part].items():
            assert b[part][name].equal(weight), f"{part}.{name} differs"


def test_run_dir_for_resume(tmp_path):
    ckpt = tmp_path / "run" / "checkpoints" / "latest.pt"
    ckpt.parent.mkdir(parents=True)
    ckpt.write_bytes(b"")
    assert run_dir_for_resume(ckpt) == (tmp_path / "run").resolve()
    other = tmp_path / "elsewhere.pt"
    other.write_bytes(b"")
    assert run_dir_for_resume(other) == tmp_path.resolve()
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        run_dir_for_resume(tmp_path / "missing.pt")
