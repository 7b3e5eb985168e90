"""PPO for URMA on ``Go2Env``, built from TorchRL parts: collector, GAE, ClipPPOLoss, buffer.

``PPOTrainer(cfg, run_dir, evaluator).train()`` runs the loop of ``recipes/ppo_urma.py``:
collect ``num_envs x steps_per_env`` frames, learn (GAE, ``epochs x minibatches`` clipped-PPO
updates), log, evaluate (the evaluator object the recipe built), save. The run's state
(:mod:`embodyrl.training.run_state`) holds everything its future depends on, so
``resume=<checkpoint>`` continues exactly as if it had never stopped.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers import SamplerWithoutReplacement
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from tqdm import tqdm

from embodyrl.checkpoint import CHECKPOINTS, CheckpointError, CheckpointManager, load_checkpoint
from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.keys import HISTORY, HISTORY_MASK, NEXT
from embodyrl.logging import RunLogger
from embodyrl.modules import URMAConfig, make_urma_critic
from embodyrl.modules.implicit import implicit_config, make_actor
from embodyrl.signals import safe_stderr
from embodyrl.tasks.factory import make_env
from embodyrl.training.autocast import Autocast, resolve_bf16
from embodyrl.training.config import TrainConfig
from embodyrl.training.interrupts import Interrupts
from embodyrl.training.lr_schedule import LearningRateSchedule
from embodyrl.training.metrics import BlowupMonitor, batch_metrics
from embodyrl.training.progress import RunProgress
from embodyrl.training.resume import check_resume_config
from embodyrl.training.run_state import RunState

__all__ = ["CRITERIA_MET", "LOSS_KEYS", "STOP_REASONS", "Evaluator", "PPOTrainer"]

LOSS_KEYS = ("loss_objective", "loss_critic", "loss_entropy")
Videos = dict[str, tuple[np.ndarray, int]]
Evaluator = Callable[[Any, int], tuple[dict[str, float], Videos]]
"""``evaluator(policy, iteration) -> (metrics, {name: (frames [T,H,W,3] uint8, fps)})``."""
CRITERIA_MET = "eval/criteria_met"
"""The evaluator's metric that is 1.0 when its criteria pass (``stop_at_criteria``)."""
STOP_REASONS = {
    "criteria": "met its stop criteria (eval.criteria)",
    "time": "reached its time cap (max_minutes)",
    "frames": "reached total_frames",
}


class PPOTrainer:
    """Owns envs, networks, optimiser, logger and checkpoints of one PPO run.

    ``cfg`` is the recipe config (validated by :class:`TrainConfig` before anything is
    built); ``evaluator`` is called once per iteration after learning (``None``: no eval).
    """

    def __init__(self, cfg: Any, run_dir: str | Path, evaluator: Evaluator | None = None) -> None:
        self.raw_cfg = to_plain(cfg)
        self.cfg = c = TrainConfig.from_cfg(self.raw_cfg)
        model_cfg = dataclass_from_dict(URMAConfig, c.model, "model")
        implicit = implicit_config(self.raw_cfg)  # None: URMA told its description
        resume_state = load_checkpoint(c.resume) if c.resume else None
        if resume_state is not None:
            check_resume_config(resume_state["config"], self.raw_cfg)
        self.run_dir = Path(run_dir)
        self.checkpoints = _checkpoint_dir(
            self.run_dir, c.checkpoint.keep_last, c.checkpoint.keep_every
        )
        self.evaluator = evaluator
        self.interrupted: int | None = None  # the signal that stopped train(), if any
        torch.manual_seed(c.seed)
        if c.threads:
            torch.set_num_threads(c.threads)
        self.bf16_learn = resolve_bf16(c.ppo.bf16_learn)
        self.bf16_collect = resolve_bf16(c.ppo.bf16_collect)

        self.env = make_env(c.num_envs, c.seed, c.env, c.randomization)
        # One device for the whole loop: the env's (its simulator's), docs/gpu.md.
        self.device, sync_free = self.env.device, self.env.base_env.sync_free
        # Input sizes are the env's (e.g. env.privileged_heading widens the critic's input).
        model_cfg = replace(model_cfg, **URMAConfig.input_sizes(self.env.observation_spec))
        self.actor = make_actor(model_cfg, implicit, spec=self.env.action_spec)
        self.critic = make_urma_critic(model_cfg)
        self.actor.to(self.device)
        self.critic.to(self.device)
        with torch.no_grad():
            probe = self.env.fake_tensordict()
            self.actor(probe)
            self.critic(probe)
        self._build_learner()
        self.collector = Collector(
            self.env,
            Autocast(self.actor, self.bf16_collect, self.device.type, every_row=sync_free),
            frames_per_batch=c.frames_per_batch,
            total_frames=-1,
            device=self.device,
            track_traj_ids=not sync_free,  # (traj ids: a host read per step, used by nothing)
            trust_policy=True,
            auto_register_policy_transforms=False,
        )
        self.state = RunState(self)
        if resume_state is not None:
            self.state.load(resume_state)
        elif c.init_from:
            self.state.load_weights(load_checkpoint(c.init_from))
        self.blowups = BlowupMonitor(c.blowup, self.state.counters)
        self.logger = RunLogger(
            self.run_dir,
            self.raw_cfg,
            project=c.logging.project,
            run_name=self.run_dir.name,
            wandb_mode=c.logging.wandb_mode,
            resume=resume_state is not None,
        )
        if resume_state is not None:
            self.logger.truncate_after(self.counters["iteration"] + 1)
        else:
            self.save()  # iteration 0: a run killed during its first save can still resume

    def _build_learner(self) -> None:
        """Clipped-PPO loss, GAE, Adam with its lr schedule, and the minibatch buffer."""
        c, p = self.cfg, self.cfg.ppo
        self.loss = ClipPPOLoss(
            self.actor,
            self.critic,
            clip_epsilon=p.clip_epsilon,
            entropy_coeff=p.entropy_coeff,
            critic_coeff=p.critic_coeff,
            loss_critic_type="l2",
            normalize_advantage=True,
            clip_value=p.clip_value,
        )
        # deactivate_vmap: value and next value in two plain calls, so the critic's
        # per-distinct-embodiment encoding (torch.unique) applies; vmap would bypass it.
        self.gae = GAE(
            gamma=p.gamma,
            lmbda=p.lmbda,
            value_network=self.critic,
            average_gae=False,
            deactivate_vmap=True,
        )
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=p.lr)
        self.schedule = LearningRateSchedule(
            self.optimizer, p.lr_schedule, p.lr, p.target_kl, p.min_lr, p.max_lr
        )
        self.buffer = ReplayBuffer(
            storage=LazyTensorStorage(c.frames_per_batch, device=self.device),
            sampler=SamplerWithoutReplacement(),
            batch_size=c.frames_per_batch // p.minibatches,
        )

    @property
    def counters(self) -> dict:
        return self.state.counters

    def save(self) -> Path:
        return self.checkpoints.save(self.state.state_dict(), self.counters["iteration"])

    def finished(self) -> bool:
        """``total_frames`` reached, ``max_minutes`` of wall clock (all sessions) spent, or
        (with ``stop_at_criteria``) the criteria met: see :meth:`stop_reason`."""
        return self.stop_reason() is not None

    def stop_reason(self) -> str | None:
        """Why the run is finished, a key of :data:`STOP_REASONS`, or ``None``."""
        budget, c = self.cfg.max_minutes, self.counters
        if self.cfg.stop_at_criteria and c.get("criteria_met") is not None:
            return "criteria"
        if c["frames"] >= self.cfg.total_frames:
            return "frames"
        if budget is not None and c["wall_clock_s"] >= 60.0 * budget:
            return "time"
        return None

    def _note_criteria(self, metrics: dict[str, float]) -> None:
        """Record the first iteration whose evaluation met the criteria (frames, minutes)."""
        c = self.counters
        if metrics.get(CRITERIA_MET) == 1.0 and c.get("criteria_met") is None:
            c["criteria_met"] = {k: c[k] for k in ("iteration", "frames", "wall_clock_s")}

    def train(self) -> dict[str, float]:
        """Collect -> learn -> log -> evaluate -> save until :meth:`finished`; checkpoint on
        exit, on SIGINT, SIGTERM and SIGHUP too (``self.interrupted`` is then the signal). An
        iteration stopped before its evaluation is saved as pending and evaluated on resume.
        A finished run trains nothing and says so. A dead stdout/stderr never stops it."""
        if self.finished() and self.state.pending_eval is None:
            it = self.counters["iteration"]
            tqdm.write(
                f"run already finished at iteration {it}: it {STOP_REASONS[self.stop_reason()]}; "
                "nothing to train (raise total_frames or max_minutes, or set "
                "stop_at_criteria=false, to go on)",
                file=safe_stderr(),
            )
            self.collector.shutdown()
            self.logger.close()
            return {}
        counters = self.counters
        wall0, start = counters["wall_clock_s"], time.perf_counter()
        interrupts = Interrupts().install()
        bar = RunProgress(
            self.cfg.total_frames,
            self.cfg.max_minutes,
            counters["frames"],
            counters["wall_clock_s"],
            file=safe_stderr(),
        )
        episode_return = "-"  # the last batch's mean finished-episode return ("-": none yet)
        metrics: dict[str, float] = {}
        unlogged = None  # an iteration counted but not yet evaluated and logged
        self._blowups_seen = self.env.base_env.blowup_count
        save_on_exit = True
        try:
            if self.state.pending_eval is not None:  # stopped before its evaluation: run it
                metrics = dict(self.state.pending_eval)
                metrics.update(self._evaluate(counters["iteration"]))
                self._note_criteria(metrics)
                self._log(metrics)
                self.state.pending_eval = None
                self.save()
                if self.finished():
                    return metrics
            t0 = time.perf_counter()
            for data in self.collector:  # collect
                collect_s, t1 = time.perf_counter() - t0, time.perf_counter()
                with interrupts.protected():  # a signal here waits for the whole iteration
                    metrics = unlogged = self._learn(data)  # learn
                    learn_s = time.perf_counter() - t1
                    counters["iteration"] += 1
                    counters["frames"] += data.numel()
                    counters["wall_clock_s"] = wall0 + time.perf_counter() - start
                    self.schedule.after_iteration(counters["frames"] / self.cfg.total_frames)
                    it = counters["iteration"]
                    metrics.update(self._batch_stats(data, collect_s, learn_s, it))  # log
                interrupts.check()
                metrics.update(self._evaluate(it))  # evaluate
                counters["wall_clock_s"] = wall0 + time.perf_counter() - start  # with the eval
                self._note_criteria(metrics)
                with interrupts.protected():
                    self._log(metrics)
                    unlogged = None
                interrupts.check()
                self.blowups.check()  # raises (and checkpoints below) when it persisted
                if "train/episode_return" in metrics:
                    episode_return = f"{metrics['train/episode_return']:.2f}"
                bar.update(counters["frames"], counters["wall_clock_s"], it=it, ret=episode_return)
                if it % self.cfg.checkpoint.every == 0:  # save
                    self.save()
                if self.finished():
                    break
                t0 = time.perf_counter()
        except KeyboardInterrupt:
            tqdm.write("interrupted: saving a checkpoint", file=safe_stderr())
        except CheckpointError:
            save_on_exit = False  # the disk refused the last save: do not try it twice
            raise
        finally:
            interrupts.restore()
            self.interrupted = interrupts.signum
            bar.close()
            if unlogged is not None and not interrupts.forced:
                if interrupts.signum is not None:  # evaluated and logged on resume
                    self.state.pending_eval = {k: float(v) for k, v in unlogged.items()}
                else:  # an error in the evaluation: log what the iteration has
                    self._log(unlogged)
            try:
                if save_on_exit and not interrupts.forced:  # forced: keep the last whole save
                    self.save()
            finally:
                self.collector.shutdown()
                self.logger.close()
        return metrics

    def _batch_stats(self, data, collect_s: float, learn_s: float, it: int) -> dict[str, float]:
        """The batch's training statistics, its blow-up rate and the loop's throughput."""
        go2, frames = self.env.base_env, data.numel()
        new_blowups, self._blowups_seen = go2.blowup_count - self._blowups_seen, go2.blowup_count
        return {
            **batch_metrics(data, go2),
            "train/blowup_rate": self.blowups.update(new_blowups, frames, it),
            "perf/collect_fps": frames / collect_s,
            "perf/learn_fps": frames / learn_s,
            "perf/fps": frames / (collect_s + learn_s),
        }

    def _evaluate(self, it: int) -> dict[str, float]:
        """The evaluator's metrics for iteration ``it`` (its videos go to the logger)."""
        if self.evaluator is None:
            return {}
        metrics, videos = self.evaluator(self.actor, it)
        for name, (frames, fps) in videos.items():
            self.logger.log_video(frames, it, fps=fps, key=name)
        return metrics

    def _log(self, metrics: dict[str, float]) -> None:
        c = self.counters
        extra = {"frames": c["frames"], "wall_clock_s": c["wall_clock_s"], "lr": self.schedule.lr}
        self.logger.log({**metrics, **extra}, step=c["iteration"])

    def _learn(self, data: TensorDictBase) -> dict[str, float]:
        """GAE, then ``epochs x minibatches`` clipped-PPO steps; the mean loss statistics."""
        ppo = self.cfg.ppo
        with torch.no_grad():
            data = self.gae(data)
        # The next step's history window is read by no loss term (GAE is done): not stored.
        data = data.exclude((NEXT, HISTORY), (NEXT, HISTORY_MASK))
        self.buffer.empty()
        self.buffer.extend(data.reshape(-1))
        sums: dict[str, float] = {}
        n = 0
        for _ in range(ppo.epochs * ppo.minibatches):
            batch = self.buffer.sample()
            with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.bf16_learn):
                out = self.loss(batch)
            loss = sum(out[k] for k in LOSS_KEYS if k in out)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(self.loss.parameters(), ppo.max_grad_norm)
            self.optimizer.step()
            kl = float(out["kl_approx"])
            self.schedule.after_minibatch(kl)
            stats = {
                k: out[k].detach().item()
                for k in (*LOSS_KEYS, "entropy", "clip_fraction")
                if k in out
            }
            stats.update(kl=kl, grad_norm=float(grad_norm))
            for k, v in stats.items():
                sums[k] = sums.get(k, 0.0) + v
            n += 1
        return {f"loss/{k}": v / n for k, v in sums.items()}


def _checkpoint_dir(run_dir: Path, keep_last: int, keep_every: int | None) -> CheckpointManager:
    """The run's checkpoints, after checking that the run folder can be written to."""
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        manager = CheckpointManager(run_dir / CHECKPOINTS, keep_last, keep_every)
        for folder in (run_dir, manager.dir):
            tempfile.TemporaryFile(dir=folder).close()  # a read-only folder fails here
        return manager
    except OSError as e:
        raise CheckpointError(f"run folder {run_dir} is not writable: {e.strerror or e}") from None
