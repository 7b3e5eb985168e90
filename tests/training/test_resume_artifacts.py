"""``resume=`` never writes into ``artifacts/`` and never continues from an inference
checkpoint: both are refused before anything is written, pointing to ``init_from=``
(issue 25, 9)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from embodyrl.checkpoint import load_checkpoint, save_checkpoint
from embodyrl.training.resume import check_resumable

REPO = Path(__file__).resolve().parents[2]
RECIPE = REPO / "recipes" / "ppo_urma.py"
SHIPPED = REPO / "artifacts" / "base_policy" / "policy.pt"


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.fixture
def inference_checkpoint(tmp_path) -> Path:
    """A weights-only checkpoint (actor, critic, config: no optimiser, env or RNG state)."""
    state = load_checkpoint(SHIPPED)
    path = tmp_path / "exported" / "policy.pt"
    save_checkpoint(path, {k: state[k] for k in ("actor", "critic", "config", "counters")})
    return path


def run(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
    cmd = [sys.executable, str(RECIPE), *args]
    return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)


def test_resume_from_an_artifacts_folder_writes_nothing_there(tmp_path, inference_checkpoint):
    shipped = tmp_path / "artifacts" / "base_policy"
    shipped.mkdir(parents=True)
    shutil.copy(inference_checkpoint, shipped / "policy.pt")
    before = listing(shipped)
    out = run(tmp_path, f"resume={shipped / 'policy.pt'}")
    assert out.returncode != 0
    assert "lies in an artifacts/ folder" in out.stderr, out.stderr[-3000:]
    assert f"init_from={shipped / 'policy.pt'}" in out.stderr
    assert listing(shipped) == before  # no config.yaml, wandb/ or checkpoints/


def test_resume_from_an_inference_checkpoint_points_to_init_from(tmp_path, inference_checkpoint):
    before = listing(inference_checkpoint.parent)
    out = run(tmp_path, f"resume={inference_checkpoint}")
    assert out.returncode != 0
    assert "is not a training checkpoint" in out.stderr, out.stderr[-3000:]
    assert f"init_from={inference_checkpoint}" in out.stderr
    assert listing(inference_checkpoint.parent) == before


def test_check_resumable(tmp_path):
    state = {"optimizer": {}, "env": {}, "counters": {}}
    check_resumable(tmp_path / "run" / "checkpoints" / "latest.pt", state)  # fine
    with pytest.raises(ValueError, match="artifacts/ folder"):
        check_resumable(tmp_path / "artifacts" / "run" / "latest.pt", state)
    with pytest.raises(ValueError, match=r"has no env state"):
        check_resumable(tmp_path / "x.pt", {"optimizer": {}}, needs=("optimizer", "env"))
