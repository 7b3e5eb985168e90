"""The PPO recipe end to end on the smoke preset: logs, checkpoints, resume, interrupts, configs."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import types
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from embodyrl.checkpoint import load_checkpoint
from embodyrl.robots.go2.constants import LEG_NAMES
from embodyrl.training import ppo as ppo_mod
from embodyrl.training.ppo import LOSS_KEYS, PPOTrainer, run_dir_for_resume

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
SMOKE_ITERATIONS = 3  # smoke preset: total_frames 192 = 3 x (8 envs x 8 steps)
FRAMES_PER_ITERATION = 64
# A few single-threaded iterations without W&B; most tests build on these.
QUICK = ["preset=smoke", "logging.wandb_mode=disabled", "threads=1"]
# Curriculum on, levels away from 0 and moving fast, so the transform state is not trivial.
CURRICULUM = ["+randomization.curriculum={initial_level:0.5,step:0.1}"]


def make_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        return compose("ppo_urma", overrides=list(overrides))


@pytest.fixture(autouse=True)
def _restore_torch_threads():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def read_csv(run_dir: Path) -> tuple[list[str], list[dict[str, str]]]:
    with (run_dir / "metrics.csv").open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


def steps_of(rows: list[dict[str, str]]) -> list[int]:
    return [int(r["step"]) for r in rows]


def assert_tensors_equal(actual, expected) -> None:
    """Nested dicts/lists of tensors and plain values are equal (tensors exactly)."""
    if isinstance(expected, torch.Tensor):
        torch.testing.assert_close(actual, expected, rtol=0, atol=0)
    elif isinstance(expected, dict):
        assert set(actual) == set(expected)
        for k in expected:
            assert_tensors_equal(actual[k], expected[k])
    elif isinstance(expected, (list, tuple)):
        assert len(actual) == len(expected)
        for a, e in zip(actual, expected, strict=True):
            assert_tensors_equal(a, e)
    else:
        assert actual == expected


# --------------------------------------------------------------------------- end to end


def test_smoke_run_writes_checkpoints_csv_and_offline_wandb(tmp_path):
    cfg = make_cfg("preset=smoke", "logging.wandb_mode=offline", "threads=1")
    assert cfg.eval.every == 2 and cfg.checkpoint.keep_last == 2
    previous_sigterm = signal.getsignal(signal.SIGTERM)
    trainer = PPOTrainer(cfg, tmp_path)
    metrics = trainer.train()
    assert signal.getsignal(signal.SIGTERM) is previous_sigterm

    assert trainer.counters["iteration"] == SMOKE_ITERATIONS
    assert trainer.counters["frames"] == cfg.total_frames
    ckpts = tmp_path / "checkpoints"
    assert (ckpts / "latest.pt").is_file()
    # checkpoint.every=1, keep_last=2: the two newest numbered checkpoints remain.
    assert sorted(p.name for p in ckpts.glob("ckpt_*.pt")) == ["ckpt_000002.pt", "ckpt_000003.pt"]
    latest = load_checkpoint(ckpts / "latest.pt", weights_only=False)
    assert latest["counters"]["iteration"] == SMOKE_ITERATIONS
    assert latest["counters"]["resumes"] == 0
    assert_tensors_equal(latest["actor"], trainer.actor.state_dict())

    header, rows = read_csv(tmp_path)
    assert steps_of(rows) == [1, 2, 3]
    assert [int(r["frames"]) for r in rows] == [64, 128, 192]
    walls = [float(r["wall_clock_s"]) for r in rows]
    assert walls == sorted(walls) and walls[0] > 0
    for key in ("frames", "wall_clock_s", "lr", "train/reward", "train/tracking_xy"):
        assert key in header
    for key in LOSS_KEYS + ("kl", "grad_norm", "entropy", "clip_fraction"):
        assert f"loss/{key}" in header
    for key in ("perf/collect_fps", "perf/learn_fps", "perf/fps"):
        assert key in header
    assert "reward_terms/tracking_xy" in header
    assert sum(k.startswith("reward_terms/") for k in header) > 5
    eval_keys = [k for k in header if k.startswith("eval/")]
    assert "eval/return" in eval_keys
    for row in rows:  # eval.every=2: only iteration 2 is evaluated
        has_eval = any(row[k] != "" for k in eval_keys)
        assert has_eval == (int(row["step"]) % 2 == 0)
        for key in ("loss/loss_objective", "loss/loss_critic", "train/reward", "perf/fps"):
            assert torch.isfinite(torch.tensor(float(row[key])))
    assert "loss/loss_critic" in metrics and "perf/fps" in metrics

    assert (tmp_path / "wandb_id.txt").is_file()
    wandb_id = (tmp_path / "wandb_id.txt").read_text().strip()
    runs = list((tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 1 and runs[0].name.endswith(wandb_id)
    assert list(runs[0].glob("*.wandb"))  # the run's data file, for `wandb sync`


def test_recipe_script_smoke(tmp_path):
    """The one-line smoke test: ``python recipes/ppo_urma.py preset=smoke``."""
    run_dir = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
    proc = subprocess.run(
        [
            sys.executable,
            "recipes/ppo_urma.py",
            "preset=smoke",
            "logging.wandb_mode=disabled",
            "threads=1",
            f"hydra.run.dir={run_dir}",
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    assert f"run dir: {run_dir}" in proc.stdout
    assert "train/reward" in proc.stdout
    assert (run_dir / "checkpoints" / "latest.pt").is_file()
    assert list((run_dir / "checkpoints").glob("ckpt_*.pt"))
    assert steps_of(read_csv(run_dir)[1]) == [1, 2, 3]
    assert (run_dir / "config.yaml").is_file()
    assert not (run_dir / "wandb").exists()


# --------------------------------------------------------------------------- resume


def test_resume_restores_state_and_continues(tmp_path):
    first = PPOTrainer(make_cfg(*QUICK, *CURRICULUM, "eval.every=0"), tmp_path)
    first.train()
    latest = tmp_path / "checkpoints" / "latest.pt"
    saved = load_checkpoint(latest, weights_only=False)
    assert saved["counters"]["iteration"] == SMOKE_ITERATIONS
    _, old_rows = read_csv(tmp_path)
    assert steps_of(old_rows) == [1, 2, 3]

    cfg = make_cfg(*QUICK, *CURRICULUM, "eval.every=0", f"resume={latest}", "total_frames=320")
    trainer = PPOTrainer(cfg, tmp_path)
    # Restored before training: counters, weights, optimiser, lr, transform and env RNG.
    assert trainer.counters["iteration"] == SMOKE_ITERATIONS
    assert trainer.counters["frames"] == SMOKE_ITERATIONS * FRAMES_PER_ITERATION
    assert trainer.counters["resumes"] == 1
    assert_tensors_equal(trainer.actor.state_dict(), saved["actor"])
    assert_tensors_equal(trainer.critic.state_dict(), saved["critic"])
    assert_tensors_equal(trainer.optimizer.state_dict(), saved["optimizer"])
    assert trainer.optimizer.state_dict()["state"]  # Adam moments exist, not a fresh optimiser
    assert saved["schedule"]["lr"] != cfg.ppo.lr  # the adaptive rule moved the lr
    assert trainer.schedule.lr == saved["schedule"]["lr"]
    assert all(g["lr"] == saved["schedule"]["lr"] for g in trainer.optimizer.param_groups)
    transforms = trainer.env.transform.state_dict()
    assert_tensors_equal(transforms, saved["transforms"])
    level = transforms["transforms.0.curriculum_level"]
    assert level.shape == (8, 1) and not torch.all(level == 0.5)  # levels moved from 0.5
    torch.testing.assert_close(trainer.env.base_env._rng.get_state(), saved["env_rng"])
    fresh = PPOTrainer(make_cfg(*QUICK, *CURRICULUM), tmp_path / "fresh")
    assert fresh.env.transform.state_dict()["transforms.0.curriculum_level"].numel() == 0
    fresh.logger.close()

    trainer.train()
    assert trainer.counters["iteration"] == 5
    assert trainer.counters["frames"] == 320
    header, rows = read_csv(tmp_path)
    assert steps_of(rows) == [1, 2, 3, 4, 5]  # continues at last step + 1, no duplicates
    assert [r["loss/kl"] for r in rows[:3]] == [r["loss/kl"] for r in old_rows]
    assert [int(r["frames"]) for r in rows] == [64, 128, 192, 256, 320]
    walls = [float(r["wall_clock_s"]) for r in rows]
    assert walls[3] > walls[2] and walls == sorted(walls)
    assert "embodiment/curriculum_level_mean" in header
    final = load_checkpoint(latest, weights_only=False)
    assert final["counters"]["iteration"] == 5 and final["counters"]["resumes"] == 1
    assert final["counters"]["wall_clock_s"] > saved["counters"]["wall_clock_s"]


def test_interrupted_run_checkpoints_and_resumes(tmp_path, monkeypatch):
    learn = PPOTrainer._learn
    calls = []

    def learn_then_interrupt(self, data):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return learn(self, data)

    monkeypatch.setattr(PPOTrainer, "_learn", learn_then_interrupt)
    # checkpoint.every=100: the only checkpoint is the one written on the way out.
    cfg = make_cfg(*QUICK, "eval.every=0", "checkpoint.every=100")
    trainer = PPOTrainer(cfg, tmp_path)
    trainer.train()  # Ctrl-C is caught: it returns instead of raising
    monkeypatch.undo()
    assert len(calls) == 2
    latest = tmp_path / "checkpoints" / "latest.pt"
    assert sorted(p.name for p in latest.parent.glob("ckpt_*.pt")) == ["ckpt_000001.pt"]
    state = load_checkpoint(latest, weights_only=False)
    assert state["counters"]["iteration"] == 1 and state["counters"]["frames"] == 64
    assert_tensors_equal(state["actor"], trainer.actor.state_dict())
    assert steps_of(read_csv(tmp_path)[1]) == [1]

    resumed = PPOTrainer(make_cfg(*QUICK, "eval.every=0", f"resume={latest}"), tmp_path)
    assert resumed.counters["iteration"] == 1 and resumed.counters["resumes"] == 1
    resumed.train()
    assert resumed.counters["iteration"] == SMOKE_ITERATIONS
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2, 3]


def test_resume_drops_rows_logged_after_the_checkpoint(tmp_path):
    """A run killed after logging past its last checkpoint: those rows are logged again."""
    PPOTrainer(make_cfg(*QUICK, "eval.every=0", "checkpoint.every=2"), tmp_path).train()
    ckpt = tmp_path / "checkpoints" / "ckpt_000002.pt"
    assert load_checkpoint(ckpt, weights_only=False)["counters"]["iteration"] == 2
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2, 3]
    trainer = PPOTrainer(make_cfg(*QUICK, "eval.every=0", f"resume={ckpt}"), tmp_path)
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2]  # step 3 dropped on resume
    trainer.train()
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2, 3]


def test_max_minutes_counts_wall_clock_once(tmp_path, monkeypatch):
    """The run stops at the first iteration whose total wall clock reaches the budget."""
    clock = [0.0]

    def perf_counter():  # every reading advances the clock by one second
        clock[0] += 1.0
        return clock[0]

    monkeypatch.setattr(ppo_mod, "time", types.SimpleNamespace(perf_counter=perf_counter))
    cfg = make_cfg(
        *QUICK, "total_frames=100000", "max_minutes=0.25", "eval.every=0", "checkpoint.every=100"
    )
    trainer = PPOTrainer(cfg, tmp_path)
    trainer.train()
    walls = [float(r["wall_clock_s"]) for r in read_csv(tmp_path)[1]]
    assert len(walls) >= 2
    assert walls[-1] >= 15.0 and all(w < 15.0 for w in walls[:-1])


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


# --------------------------------------------------------------------------- learning


def test_learn_lowers_the_loss_on_a_fixed_batch(tmp_path):
    """``PPOTrainer._learn`` (GAE, minibatches, clipping, lr schedule) improves a fixed batch."""
    trainer = PPOTrainer(make_cfg(*QUICK, "ppo.epochs=2", "ppo.minibatches=2"), tmp_path)
    collector = trainer._collector()
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()
    data = data.detach().clone()
    with torch.no_grad():
        reference = trainer.gae(data.clone()).reshape(-1)  # fixed advantages and targets

    def fixed_loss() -> dict[str, float]:
        torch.manual_seed(0)
        with torch.no_grad():
            out = trainer.loss(reference.clone())
        return {k: float(out[k]) for k in LOSS_KEYS}

    before = fixed_loss()
    weights = [p.detach().clone() for p in trainer.loss.parameters()]
    history = [trainer._learn(data.clone()) for _ in range(5)]
    after = fixed_loss()
    params = list(trainer.loss.parameters())
    assert any(not torch.equal(w, p) for w, p in zip(weights, params, strict=True))
    for stats in history:
        assert {f"loss/{k}" for k in (*LOSS_KEYS, "kl", "grad_norm")} <= set(stats)
        assert all(torch.isfinite(torch.tensor(v)) for v in stats.values())
    assert after["loss_critic"] < before["loss_critic"]
    assert after["loss_objective"] < before["loss_objective"]
    assert sum(after.values()) < sum(before.values())
    assert history[-1]["loss/loss_critic"] < history[0]["loss/loss_critic"]
    trainer.logger.close()


# --------------------------------------------------------------------------- bad configs


def test_minibatches_must_divide_the_batch(tmp_path):
    with pytest.raises(ValueError, match=r"64.*3|3.*64"):
        PPOTrainer(make_cfg(*QUICK, "ppo.minibatches=3"), tmp_path)


def test_unknown_env_key_is_named(tmp_path):
    with pytest.raises(ValueError, match="bogus"):
        PPOTrainer(make_cfg(*QUICK, "+env.bogus=1"), tmp_path)


def test_unknown_model_key_is_named(tmp_path):
    with pytest.raises(ValueError, match="bogus_width"):
        PPOTrainer(make_cfg(*QUICK, "+model.bogus_width=3"), tmp_path)


def test_resume_from_missing_checkpoint(tmp_path):
    missing = tmp_path / "nowhere" / "latest.pt"
    with pytest.raises(FileNotFoundError, match="nowhere"):
        PPOTrainer(make_cfg(*QUICK, f"resume={missing}"), tmp_path / "run")


# --------------------------------------------------------------------------- eval and presets


def test_periodic_eval_covers_the_configured_conditions(tmp_path):
    cfg = make_cfg(*QUICK, "eval.conditions=[fr_leg_0.3,payload_5kg]")
    trainer = PPOTrainer(cfg, tmp_path)
    metrics = trainer.evaluate()
    for prefix in ("eval/", "eval/fr_leg_0.3/", "eval/payload_5kg/"):
        assert {prefix + "survival", prefix + "forward_speed"} <= set(metrics)
    locked = trainer.eval_env("fr_leg_0.3").transform[0]
    expected = torch.tensor([[0.3 if leg == "FR" else 1.0 for leg in LEG_NAMES]])
    assert torch.allclose(locked.joint_limit_scale, expected)
    assert torch.allclose(
        trainer.eval_env("payload_5kg").transform[0].trunk_mass_offset, 5.0 * torch.ones(2, 1)
    )
    assert trainer.eval_env() is trainer.eval_env(None)  # envs are built once and reused
    trainer.logger.close()
    with pytest.raises(ValueError, match="fr_leg_9"):
        PPOTrainer(make_cfg(*QUICK, "eval.conditions=[fr_leg_9]"), tmp_path / "bad").evaluate()


def test_embodiment_preset_spans_the_identified_ranges_from_the_start(tmp_path):
    """Joint-limit scale and trunk mass are drawn from their full ranges at curriculum level
    0.5 (the nuisance terms stay curriculum-scaled)."""
    cfg = make_cfg("preset=embodiment", "logging.wandb_mode=disabled", "threads=1", "num_envs=64")
    trainer = PPOTrainer(cfg, tmp_path)
    trainer.env.reset()
    rand = trainer.env.transform[0]
    assert torch.allclose(rand.curriculum_level, torch.full_like(rand.curriculum_level, 0.5))
    scales, mass = rand.joint_limit_scale, rand.trunk_mass_offset
    constrained = scales[scales < 1.0]
    assert constrained.min() < 0.25 and constrained.max() <= 0.5  # level 0.5 alone: [0.5, 0.75]
    assert mass.max() > 4.0 and mass.min() < -1.5  # level 0.5 alone: [-1.5, 3.5]
    assert rand.friction.min() >= 1.0 + 0.5 * (0.05 - 1.0) - 1e-6  # still curriculum-scaled
    trainer.logger.close()


def test_interrupt_during_evaluation_still_logs_the_iteration(tmp_path, monkeypatch):
    """Ctrl-C while an iteration is being evaluated: the checkpoint counts that iteration, so
    its training metrics must be in the CSV too (a resume keeps rows up to the checkpoint)."""

    def interrupted_eval(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(PPOTrainer, "evaluate", interrupted_eval)
    trainer = PPOTrainer(make_cfg(*QUICK, "eval.every=2", "checkpoint.every=100"), tmp_path)
    trainer.train()
    state = load_checkpoint(tmp_path / "checkpoints" / "latest.pt", weights_only=False)
    assert state["counters"]["iteration"] == 2
    header, rows = read_csv(tmp_path)
    assert steps_of(rows) == [1, 2]
    assert rows[-1]["loss/loss_critic"] != "" and rows[-1].get("eval/return", "") == ""
