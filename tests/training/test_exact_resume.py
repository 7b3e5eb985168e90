"""Exact resume: N iterations straight == k iterations + stop + resume + N - k iterations,
metric for metric and weight for weight, on the smoke preset."""

from __future__ import annotations

import csv
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from embodyrl.checkpoint import load_checkpoint
from embodyrl.training.ppo import PPOTrainer

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
FRAMES_PER_ITERATION = 64  # smoke preset: 8 envs x 8 steps
# Curriculum and randomisation on (transform state and its generator matter), episodes of 20
# steps so that envs are mid-episode at the stop, W&B off; eval is the evaluator's business.
BASE = [
    "preset=smoke",
    "logging.wandb_mode=disabled",
    "threads=1",
    "+randomization.curriculum={initial_level:0.5,step:0.1}",
    "total_frames=320",
]
TIMING = ("wall_clock_s", "perf/")


def make_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        return compose("ppo_urma", overrides=[*BASE, *overrides])


def deterministic_rows(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if not k.startswith(TIMING)} for r in rows]


def test_stop_and_resume_continues_exactly(tmp_path, monkeypatch):
    straight = PPOTrainer(make_cfg(), tmp_path / "straight")
    straight.train()

    # The same run, stopped after 2 iterations (as a kill would), then resumed.
    stopped = PPOTrainer(make_cfg("total_frames=128"), tmp_path / "split")
    stopped.train()
    latest = tmp_path / "split" / "checkpoints" / "latest.pt"
    assert load_checkpoint(latest)["counters"]["iteration"] == 2
    resumed = PPOTrainer(make_cfg(f"resume={latest}"), tmp_path / "split")
    resumed.train()

    expected, actual = (
        deterministic_rows(tmp_path / "straight"),
        deterministic_rows(tmp_path / "split"),
    )
    assert [r["step"] for r in actual] == ["1", "2", "3", "4", "5"]
    for want, got in zip(expected, actual, strict=True):
        assert got == want, f"iteration {want['step']} differs after the resume"
    for name, weight in straight.actor.state_dict().items():
        torch.testing.assert_close(resumed.actor.state_dict()[name], weight, rtol=0, atol=0)
    for name, weight in straight.critic.state_dict().items():
        torch.testing.assert_close(resumed.critic.state_dict()[name], weight, rtol=0, atol=0)
