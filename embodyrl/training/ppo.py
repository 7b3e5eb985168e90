"""PPO for URMA on ``Go2Env``, built from TorchRL parts: collector, GAE, ClipPPOLoss, buffer.

``PPOTrainer(cfg, run_dir).train()`` runs the loop the recipe ``recipes/ppo_urma.py`` exposes:
collect ``num_envs x steps_per_env`` frames, compute GAE, run ``epochs x minibatches``
clipped-PPO updates, log, evaluate and checkpoint. ``resume=<checkpoint>`` restores
everything that shapes the rest of the run (weights, optimiser, lr, counters, curriculum and
randomisation state, RNGs) and appends to the same logs.
"""

from __future__ import annotations

import signal
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers import SamplerWithoutReplacement
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from tqdm import tqdm

from embodyrl.checkpoint import (
    CheckpointManager,
    load_checkpoint,
    rng_state,
    set_rng_state,
)
from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.eval.conditions import make_condition_env
from embodyrl.eval.locomotion import evaluate_policy
from embodyrl.eval.video import playback_fps, record_episode
from embodyrl.logging import RunLogger
from embodyrl.modules import URMAConfig, make_urma_actor, make_urma_critic
from embodyrl.provenance import git_commit
from embodyrl.tasks.factory import make_env
from embodyrl.training.autocast import Autocast, resolve_bf16
from embodyrl.training.lr_schedule import LearningRateSchedule

LOSS_KEYS = ("loss_objective", "loss_critic", "loss_entropy")


class PPOTrainer:
    """Owns envs, networks, optimiser, logger and checkpoints of one PPO run."""

    def __init__(self, cfg: Any, run_dir: str | Path) -> None:
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        torch.manual_seed(cfg.seed)
        if cfg.get("threads"):
            torch.set_num_threads(int(cfg.threads))
        ppo = cfg.ppo
        self.bf16_learn = resolve_bf16(ppo.bf16_learn)
        self.bf16_collect = resolve_bf16(ppo.bf16_collect)
        self.frames_per_batch = cfg.num_envs * cfg.steps_per_env
        if self.frames_per_batch % ppo.minibatches:
            raise ValueError(
                f"num_envs * steps_per_env = {self.frames_per_batch} must divide into "
                f"ppo.minibatches = {ppo.minibatches} equal minibatches"
            )

        self.env = make_env(cfg.num_envs, cfg.seed, cfg.env, cfg.get("randomization"))
        model_cfg = dataclass_from_dict(URMAConfig, cfg.model, "model")
        self.actor = make_urma_actor(model_cfg, spec=self.env.action_spec)
        self.critic = make_urma_critic(model_cfg)
        with torch.no_grad():
            probe = self.env.fake_tensordict()
            self.actor(probe)
            self.critic(probe)

        self.loss = ClipPPOLoss(
            self.actor,
            self.critic,
            clip_epsilon=ppo.clip_epsilon,
            entropy_coeff=ppo.entropy_coeff,
            critic_coeff=ppo.critic_coeff,
            loss_critic_type="l2",
            normalize_advantage=True,
            clip_value=ppo.get("clip_value"),
        )
        # deactivate_vmap: value and next value in two plain calls, so the critic's
        # per-distinct-embodiment encoding (torch.unique) applies; vmap would bypass it.
        self.gae = GAE(
            gamma=ppo.gamma,
            lmbda=ppo.lmbda,
            value_network=self.critic,
            average_gae=False,
            deactivate_vmap=True,
        )
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=ppo.lr)
        self.schedule = LearningRateSchedule(
            self.optimizer, ppo.lr_schedule, ppo.lr, ppo.target_kl, ppo.min_lr, ppo.max_lr
        )
        self.buffer = ReplayBuffer(
            storage=LazyTensorStorage(self.frames_per_batch),
            sampler=SamplerWithoutReplacement(),
            batch_size=self.frames_per_batch // ppo.minibatches,
        )
        self.counters = {"iteration": 0, "frames": 0, "wall_clock_s": 0.0, "resumes": 0}
        self.checkpoints = CheckpointManager(self.run_dir / "checkpoints", cfg.checkpoint.keep_last)
        resume, init_from = cfg.get("resume"), cfg.get("init_from")
        self.init_from = init_from  # the run's starting weights, kept across resumes
        self.commits = [git_commit()]  # the code of each training segment (one per resume)
        if resume and init_from:
            raise ValueError("give either resume (continue a run) or init_from (new run), not both")
        if resume:
            self._restore(load_checkpoint(resume, weights_only=False))
        elif init_from:
            self._init_weights(load_checkpoint(init_from, weights_only=False))
        self.logger = RunLogger(
            self.run_dir,
            to_plain(cfg),
            project=cfg.logging.project,
            run_name=self.run_dir.name,
            wandb_mode=cfg.logging.wandb_mode,
            resume=bool(resume),
        )
        if resume:
            self.logger.truncate_after(self.counters["iteration"] + 1)
        self._eval_envs: dict[str | None, Any] = {}

    # ---------------------------------------------------------------- state
    def state_dict(self) -> dict:
        base = self.env.base_env
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "schedule": self.schedule.state_dict(),
            "transforms": self.env.transform.state_dict(),
            "env_rng": base._rng.get_state(),
            "rng": rng_state(),
            "counters": dict(self.counters),
            "config": to_plain(self.cfg),
            "run_dir": str(self.run_dir),
            "init_from": self.init_from,
            "commits": list(self.commits),
        }

    def _restore(self, state: Mapping[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.schedule.load_state_dict(state["schedule"])
        self.env.transform.load_state_dict(state["transforms"])
        self.env.base_env._rng.set_state(state["env_rng"])
        set_rng_state(state["rng"])
        self.counters = dict(state["counters"])
        self.counters["resumes"] += 1
        self.init_from = state.get("init_from")
        self.commits = [*state.get("commits", []), *self.commits]

    def _init_weights(self, state: Mapping[str, Any]) -> None:
        """Start a new run from another run's actor and critic (counters start at zero)."""
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])

    def save(self) -> Path:
        return self.checkpoints.save(self.state_dict(), self.counters["iteration"])

    # ----------------------------------------------------------------- loop
    def _collector(self) -> Collector:
        policy = Autocast(self.actor, enabled=self.bf16_collect)
        return Collector(
            self.env,
            policy,
            frames_per_batch=self.frames_per_batch,
            total_frames=-1,
            trust_policy=True,
            auto_register_policy_transforms=False,
        )

    def _done_training(self) -> bool:
        # counters["wall_clock_s"] already holds the run's total time (earlier sessions included)
        budget = self.cfg.get("max_minutes")
        elapsed = self.counters["wall_clock_s"]
        return self.counters["frames"] >= self.cfg.total_frames or (
            budget is not None and elapsed >= 60.0 * budget
        )

    def train(self) -> dict[str, float]:
        """Run until ``total_frames`` (or ``max_minutes``); checkpoint on exit, even on Ctrl-C."""
        cfg = self.cfg
        start = time.perf_counter()
        wall0 = self.counters["wall_clock_s"]
        previous = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
        collector = self._collector()
        bar = tqdm(total=cfg.total_frames, initial=self.counters["frames"], unit="frame")
        metrics: dict[str, float] = {}
        unlogged: dict[str, float] | None = None  # an iteration counted but not yet logged
        try:
            t_collect = time.perf_counter()
            for data in collector:
                collect_s = time.perf_counter() - t_collect
                t_learn = time.perf_counter()
                learn_metrics = self._learn(data)
                learn_s = time.perf_counter() - t_learn
                metrics = {
                    **learn_metrics,
                    **batch_metrics(data, self.env.base_env),
                    "perf/collect_fps": data.numel() / collect_s,
                    "perf/learn_fps": data.numel() / learn_s,
                    "perf/fps": data.numel() / (collect_s + learn_s),
                }
                self.counters["iteration"] += 1
                unlogged = metrics
                self.counters["frames"] += data.numel()
                self.counters["wall_clock_s"] = wall0 + time.perf_counter() - start
                progress = self.counters["frames"] / cfg.total_frames
                self.schedule.after_iteration(progress)
                it = self.counters["iteration"]
                if cfg.eval.every and it % cfg.eval.every == 0:
                    metrics.update(self.evaluate())
                    if cfg.eval.get("video"):
                        self.log_video(it)
                self._log(metrics)
                unlogged = None
                bar.update(data.numel())
                bar.set_postfix(
                    it=it,
                    ret=f"{metrics.get('train/episode_return', float('nan')):.2f}",
                    track=f"{metrics.get('train/tracking_xy', float('nan')):.2f}",
                    fps=f"{metrics['perf/fps']:.0f}",
                )
                if it % cfg.checkpoint.every == 0:
                    self.save()
                if self._done_training():
                    break
                t_collect = time.perf_counter()
        except KeyboardInterrupt:
            tqdm.write("interrupted: saving a checkpoint")
        finally:
            signal.signal(signal.SIGTERM, previous)
            collector.shutdown()
            bar.close()
            if unlogged is not None:  # interrupted mid-iteration (e.g. during evaluation)
                self._log(unlogged)
            self.save()
            self.logger.close()
        return metrics

    def _log(self, metrics: dict[str, float]) -> None:
        c = self.counters
        self.logger.log(
            {
                **metrics,
                "frames": c["frames"],
                "wall_clock_s": c["wall_clock_s"],
                "lr": self.schedule.lr,
            },
            step=c["iteration"],
        )

    def _learn(self, data: TensorDictBase) -> dict[str, float]:
        ppo = self.cfg.ppo
        with torch.no_grad():
            data = self.gae(data)
        self.buffer.empty()
        self.buffer.extend(data.reshape(-1))
        sums: dict[str, float] = {}
        n = 0
        for _ in range(ppo.epochs):
            for _ in range(ppo.minibatches):
                batch = self.buffer.sample()
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16_learn):
                    out = self.loss(batch)
                loss = sum(out[k] for k in LOSS_KEYS if k in out)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(
                    self.loss.parameters(), ppo.max_grad_norm
                )
                self.optimizer.step()
                kl = float(out["kl_approx"])
                self.schedule.after_minibatch(kl)
                logged = (*LOSS_KEYS, "entropy", "clip_fraction")
                stats = {k: out[k].detach().item() for k in logged if k in out}
                stats.update(kl=kl, grad_norm=float(grad_norm))
                for k, v in stats.items():
                    sums[k] = sums.get(k, 0.0) + v
                n += 1
        return {f"loss/{k}": v / n for k, v in sums.items()}

    # ----------------------------------------------------------------- eval
    def eval_env(self, condition: str | None = None):
        """The (cached) eval env: the nominal robot under training commands, or a named
        condition of :data:`embodyrl.eval.conditions.CONDITIONS`."""
        if condition not in self._eval_envs:
            ev, seed = self.cfg.eval, self.cfg.seed + 10_000
            if condition is None:
                env = make_env(ev.num_envs, seed, self.cfg.env, None)
            else:
                env = make_condition_env(condition, ev.num_envs, seed, self.cfg.env)
            self._eval_envs[condition] = env
        return self._eval_envs[condition]

    def log_video(self, step: int) -> Path | None:
        """A GIF of the deterministic policy on env 0 of the ``eval.video_condition`` eval env
        (nominal when null), logged to W&B and ``videos/``. Never stops training: a missing
        OpenGL backend becomes a warning."""
        ev = self.cfg.eval
        env = self.eval_env(ev.get("video_condition"))
        try:
            frames = record_episode(env, self.actor, ev.get("video_steps", 250), every=2)
        except RuntimeError as e:
            warnings.warn(f"no evaluation video at iteration {step}: {e}", stacklevel=2)
            return None
        return self.logger.log_video(frames, step, fps=playback_fps(env, every=2))

    def evaluate(self) -> dict[str, float]:
        """Deterministic policy, one full episode per eval env: the nominal robot
        (``eval/<metric>``) and each of ``eval.conditions`` (``eval/<condition>/<metric>``)."""
        metrics = {}
        for condition in (None, *self.cfg.eval.get("conditions", ())):
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16_collect):
                result = evaluate_policy(self.eval_env(condition), self.actor, self.cfg.eval.steps)
            prefix = "eval/" if condition is None else f"eval/{condition}/"
            metrics.update({prefix + k: v for k, v in result.items()})
        return metrics


def batch_metrics(data: TensorDictBase, env) -> dict[str, float]:
    """Training statistics of one collected batch [N, T]."""
    nxt = data["next"]
    done = nxt["done"].squeeze(-1)
    out: dict[str, float] = {"train/reward": nxt["reward"].mean().item()}
    if bool(done.any()):
        out["train/episode_return"] = nxt["episode_reward"][done].mean().item()
        out["train/episode_length"] = nxt["step_count"][done].float().mean().item()
        out["train/termination_rate"] = nxt["terminated"].squeeze(-1)[done].float().mean().item()
    scales = env.cfg.rewards.scales
    for key, value in nxt["reward_terms"].items():
        out[f"reward_terms/{key}"] = value.mean().item()
    track = nxt["reward_terms", "tracking_xy"].mean().item()
    out["train/tracking_xy"] = track / (scales["tracking_xy"] * env.dt)
    out["train/blowups"] = float(env.blowup_count)
    emb = nxt.get("embodiment")
    for key in ("curriculum_level", "trunk_mass_offset", "joint_limit_scale"):
        if key in emb:
            value = emb[key].float()
            out[f"embodiment/{key}_mean"] = value.mean().item()
            out[f"embodiment/{key}_min"] = value.min().item()
    return out


def _raise_keyboard_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


__all__ = ["PPOTrainer", "batch_metrics", "run_dir_for_resume"]


def run_dir_for_resume(checkpoint: str | Path) -> Path:
    """The run directory a checkpoint belongs to (``<run_dir>/checkpoints/<file>.pt``)."""
    path = Path(checkpoint)
    if not path.is_file():
        raise FileNotFoundError(f"resume checkpoint {str(path)!r} does not exist")
    parent = path.resolve().parent
    return parent.parent if parent.name == "checkpoints" else parent
