"""PPOTrainer in process on the smoke preset: logs, checkpoints, resume, interrupts, eval."""

from __future__ import annotations

import csv
import signal
import types
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from embodyrl.checkpoint import load_checkpoint
from embodyrl.eval.periodic import PeriodicEvaluator
from embodyrl.modules.loading import load_policy
from embodyrl.training import ppo as ppo_mod
from embodyrl.training.ppo import LOSS_KEYS, PPOTrainer
from tests.training.trainer_evaluators import RecordingEvaluator

REPO = Path(__file__).resolve().parents[2]
SMOKE_ITERATIONS = 3  # smoke preset: total_frames 192 = 3 x (8 envs x 8 steps)
FRAMES_PER_ITERATION = 64
QUICK = ["preset=smoke", "logging.wandb_mode=disabled", "threads=1"]
# Curriculum on, levels away from 0 and moving fast, so the transform state is not trivial.
CURRICULUM = ["+randomization.curriculum={initial_level:0.5,step:0.1}"]


def make_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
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
    elif isinstance(expected, list | tuple):
        assert len(actual) == len(expected)
        for a, e in zip(actual, expected, strict=True):
            assert_tensors_equal(a, e)
    else:
        assert actual == expected


def test_smoke_run_writes_checkpoints_csv_and_offline_wandb(tmp_path):
    cfg = make_cfg("preset=smoke", "logging.wandb_mode=offline", "threads=1")
    assert cfg.eval.every == 2 and cfg.checkpoint.keep_last == 2
    previous_sigterm = signal.getsignal(signal.SIGTERM)
    trainer = PPOTrainer(cfg, tmp_path, PeriodicEvaluator(cfg.eval, cfg.env, cfg.seed))
    metrics = trainer.train()
    assert signal.getsignal(signal.SIGTERM) is previous_sigterm

    assert trainer.counters["iteration"] == SMOKE_ITERATIONS
    assert trainer.counters["frames"] == cfg.total_frames
    ckpts = tmp_path / "checkpoints"
    # checkpoint.every=1, keep_last=2: the two newest numbered checkpoints remain.
    assert sorted(p.name for p in ckpts.glob("ckpt_*.pt")) == ["ckpt_000002.pt", "ckpt_000003.pt"]
    latest = load_checkpoint(ckpts / "latest.pt")  # weights_only: the safe loader
    assert latest["counters"]["iteration"] == SMOKE_ITERATIONS
    assert latest["counters"]["resumes"] == 0
    # latest.pt rebuilds a fresh actor from its own config (load_policy), which holds the
    # weights of the iteration-3 checkpoint file and not those of iteration 2 (training moved them).
    fresh, _ = load_policy(ckpts / "latest.pt")
    assert fresh is not trainer.actor
    assert_tensors_equal(fresh.state_dict(), load_checkpoint(ckpts / "ckpt_000003.pt")["actor"])
    older = load_checkpoint(ckpts / "ckpt_000002.pt")["actor"]
    assert any(not torch.equal(older[k], v) for k, v in fresh.state_dict().items())
    assert_tensors_equal(fresh.state_dict(), trainer.actor.state_dict())

    header, rows = read_csv(tmp_path)
    assert steps_of(rows) == [1, 2, 3]
    assert [int(r["frames"]) for r in rows] == [64, 128, 192]
    walls = [float(r["wall_clock_s"]) for r in rows]
    assert walls == sorted(walls) and walls[0] > 0
    for key in ("frames", "wall_clock_s", "lr", "train/reward", "train/tracking_xy"):
        assert key in header
    for key in (*LOSS_KEYS, "kl", "grad_norm", "entropy", "clip_fraction"):
        assert f"loss/{key}" in header
    for key in ("perf/collect_fps", "perf/learn_fps", "perf/fps", "train/blowup_rate"):
        assert key in header
    assert sum(k.startswith("reward_terms/") for k in header) > 5
    eval_keys = [k for k in header if k.startswith("eval/")]
    assert eval_keys
    for row in rows:  # eval.every=2: only iteration 2 is evaluated
        has_eval = any(row[k] != "" for k in eval_keys)
        assert has_eval == (int(row["step"]) % 2 == 0)
        for key in ("loss/loss_objective", "loss/loss_critic", "train/reward", "perf/fps"):
            assert torch.isfinite(torch.tensor(float(row[key])))
    assert "loss/loss_critic" in metrics and "perf/fps" in metrics

    wandb_id = (tmp_path / "wandb_id.txt").read_text().strip()
    runs = list((tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 1 and runs[0].name.endswith(wandb_id)
    assert list(runs[0].glob("*.wandb"))  # the run's data file, for `wandb sync`


def test_evaluator_is_called_after_learning_and_logged(tmp_path):
    evaluator = RecordingEvaluator(video_at=2)
    trainer = PPOTrainer(make_cfg(*QUICK), tmp_path, evaluator)
    trainer.train()
    assert [it for _, it in evaluator.calls] == [1, 2, 3]  # once per iteration, after counting
    assert all(policy is trainer.actor for policy, _ in evaluator.calls)
    _, rows = read_csv(tmp_path)
    assert [float(r["eval/iteration"]) for r in rows] == [1.0, 2.0, 3.0]
    assert [p.name for p in (tmp_path / "videos").iterdir()] == ["eval_video_000000002.gif"]


def test_resume_restores_state_and_continues(tmp_path):
    first = PPOTrainer(make_cfg(*QUICK, *CURRICULUM), tmp_path)
    first.train()
    latest = tmp_path / "checkpoints" / "latest.pt"
    saved = load_checkpoint(latest)
    assert saved["counters"]["iteration"] == SMOKE_ITERATIONS
    _, old_rows = read_csv(tmp_path)
    config_before = (tmp_path / "config.yaml").read_text()

    cfg = make_cfg(*QUICK, *CURRICULUM, f"resume={latest}", "total_frames=320")
    trainer = PPOTrainer(cfg, tmp_path)
    # Restored before training: counters, weights, optimiser, lr, transforms, env.
    assert trainer.counters["iteration"] == SMOKE_ITERATIONS
    assert trainer.counters["frames"] == SMOKE_ITERATIONS * FRAMES_PER_ITERATION
    assert trainer.counters["resumes"] == 1
    assert_tensors_equal(trainer.actor.state_dict(), saved["actor"])
    assert_tensors_equal(trainer.critic.state_dict(), saved["critic"])
    assert_tensors_equal(trainer.optimizer.state_dict(), saved["optimizer"])
    assert trainer.optimizer.state_dict()["state"]  # Adam moments exist, not a fresh optimiser
    assert saved["schedule"]["lr"] != cfg.ppo.lr  # the adaptive rule moved the lr
    assert all(g["lr"] == saved["schedule"]["lr"] for g in trainer.optimizer.param_groups)
    transforms = trainer.env.transform.state_dict()
    assert_tensors_equal(transforms, saved["transforms"])
    level = transforms["transforms.0.curriculum_level"]
    assert level.shape == (8, 1) and not torch.all(level == 0.5)  # levels moved from 0.5
    assert_tensors_equal(trainer.env.base_env.state_dict(), saved["env"])

    trainer.train()
    assert trainer.counters["iteration"] == 5 and trainer.counters["frames"] == 320
    header, rows = read_csv(tmp_path)
    assert steps_of(rows) == [1, 2, 3, 4, 5]  # continues at last step + 1, no duplicates
    assert [r["loss/kl"] for r in rows[:3]] == [r["loss/kl"] for r in old_rows]
    walls = [float(r["wall_clock_s"]) for r in rows]
    assert walls[3] > walls[2] and walls == sorted(walls)
    assert "embodiment/curriculum_level_mean" in header
    assert (tmp_path / "config.yaml").read_text() == config_before  # never rewritten
    final = load_checkpoint(latest)
    assert final["counters"]["iteration"] == 5 and final["counters"]["resumes"] == 1
    assert final["counters"]["wall_clock_s"] > saved["counters"]["wall_clock_s"]


def test_resume_refuses_a_changed_setting(tmp_path):
    PPOTrainer(make_cfg(*QUICK), tmp_path).train()
    latest = tmp_path / "checkpoints" / "latest.pt"
    with pytest.raises(ValueError, match=r"num_envs=16 differs from the run's num_envs=8"):
        PPOTrainer(make_cfg(*QUICK, f"resume={latest}", "num_envs=16"), tmp_path)
    with pytest.raises(ValueError, match=r"randomization"):
        PPOTrainer(make_cfg(*QUICK, *CURRICULUM, f"resume={latest}"), tmp_path)


def test_resuming_a_finished_run_trains_nothing(tmp_path, capsys):
    PPOTrainer(make_cfg(*QUICK), tmp_path).train()
    latest = tmp_path / "checkpoints" / "latest.pt"
    resumed = PPOTrainer(make_cfg(*QUICK, f"resume={latest}"), tmp_path)
    assert resumed.train() == {}
    assert resumed.counters["iteration"] == SMOKE_ITERATIONS
    out = capsys.readouterr()
    said = out.out + out.err
    assert "already finished at iteration 3: it reached total_frames; nothing to train" in said
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2, 3]


def test_interrupted_run_checkpoints_and_resumes(tmp_path, monkeypatch):
    learn = PPOTrainer._learn
    calls = []

    def learn_then_interrupt(self, data):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return learn(self, data)

    monkeypatch.setattr(PPOTrainer, "_learn", learn_then_interrupt)
    # checkpoint.every=100: besides iteration 0's, the only checkpoint is the one on the way out.
    trainer = PPOTrainer(make_cfg(*QUICK, "checkpoint.every=100"), tmp_path)
    trainer.train()  # Ctrl-C is caught: it returns instead of raising
    monkeypatch.undo()
    assert len(calls) == 2
    latest = tmp_path / "checkpoints" / "latest.pt"
    names = sorted(p.name for p in latest.parent.glob("ckpt_*.pt"))
    assert names == ["ckpt_000000.pt", "ckpt_000001.pt"]
    state = load_checkpoint(latest)
    assert state["counters"]["iteration"] == 1 and state["counters"]["frames"] == 64
    assert_tensors_equal(state["actor"], trainer.actor.state_dict())
    assert steps_of(read_csv(tmp_path)[1]) == [1]

    resumed = PPOTrainer(make_cfg(*QUICK, f"resume={latest}"), tmp_path)
    assert resumed.counters["iteration"] == 1 and resumed.counters["resumes"] == 1
    resumed.train()
    assert resumed.counters["iteration"] == SMOKE_ITERATIONS
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2, 3]


def test_resume_drops_rows_logged_after_the_checkpoint(tmp_path):
    """A run killed after logging past its last checkpoint: those rows are logged again."""
    PPOTrainer(make_cfg(*QUICK, "checkpoint.every=2"), tmp_path).train()
    ckpt = tmp_path / "checkpoints" / "ckpt_000002.pt"
    assert load_checkpoint(ckpt)["counters"]["iteration"] == 2
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2, 3]
    trainer = PPOTrainer(make_cfg(*QUICK, f"resume={ckpt}"), tmp_path)
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2]  # step 3 dropped on resume
    trainer.train()
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2, 3]


def test_interrupt_during_evaluation_still_logs_the_iteration(tmp_path):
    """Ctrl-C while an iteration is being evaluated: the checkpoint counts that iteration, so
    its training metrics must be in the CSV too (a resume keeps rows up to the checkpoint)."""
    evaluator = RecordingEvaluator(interrupt_at=2)
    PPOTrainer(make_cfg(*QUICK, "checkpoint.every=100"), tmp_path, evaluator).train()
    state = load_checkpoint(tmp_path / "checkpoints" / "latest.pt")
    assert state["counters"]["iteration"] == 2
    _, rows = read_csv(tmp_path)
    assert steps_of(rows) == [1, 2]
    assert rows[-1]["loss/loss_critic"] != "" and rows[-1]["eval/iteration"] == ""


def test_max_minutes_counts_wall_clock_once(tmp_path, monkeypatch):
    """The run stops at the first iteration whose total wall clock reaches the budget."""
    clock = [0.0]

    def perf_counter():  # every reading advances the clock by one second
        clock[0] += 1.0
        return clock[0]

    monkeypatch.setattr(ppo_mod, "time", types.SimpleNamespace(perf_counter=perf_counter))
    cfg = make_cfg(*QUICK, "total_frames=100000", "max_minutes=0.25", "checkpoint.every=100")
    PPOTrainer(cfg, tmp_path).train()
    walls = [float(r["wall_clock_s"]) for r in read_csv(tmp_path)[1]]
    assert len(walls) >= 2
    assert walls[-1] >= 15.0 and all(w < 15.0 for w in walls[:-1])


def test_learn_lowers_the_loss_on_a_fixed_batch(tmp_path):
    """``PPOTrainer._learn`` (GAE, minibatches, clipping, lr schedule) improves a fixed batch."""
    trainer = PPOTrainer(make_cfg(*QUICK, "ppo.epochs=2", "ppo.minibatches=2"), tmp_path)
    data = next(iter(trainer.collector)).detach().clone()
    trainer.collector.shutdown()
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
    assert history[-1]["loss/loss_critic"] < history[0]["loss/loss_critic"]
    trainer.logger.close()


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
    trainer.collector.shutdown()
    trainer.logger.close()


def test_a_checkpoint_from_before_exact_resume_still_resumes(tmp_path):
    """The committed stage-1 checkpoint's format (no env state, the old RNG layout)."""
    PPOTrainer(make_cfg(*QUICK, "total_frames=128"), tmp_path).train()
    latest = tmp_path / "checkpoints" / "latest.pt"
    state = load_checkpoint(latest)
    rng = state["rng"]
    fields = ("bit_generator", "key", "pos", "has_gauss", "cached_gaussian")
    numpy = dict(zip(fields, rng["numpy"], strict=True))
    state["rng"] = {"torch": rng["torch_cpu"], "numpy": numpy, "python": rng["python"]}
    for key in ("env", "carrier"):
        del state[key]
    del state["counters"]["blowup_streak"]
    torch.save(state, latest)
    with pytest.warns(UserWarning, match="predates exact resume"):
        trainer = PPOTrainer(make_cfg(*QUICK, f"resume={latest}"), tmp_path)
    trainer.train()
    assert steps_of(read_csv(tmp_path)[1]) == [1, 2, 3]
