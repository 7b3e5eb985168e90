"""Train URMA on the Go2 with PPO (TorchRL collector, GAE, ClipPPOLoss).

python recipes/ppo_urma.py                       # defaults (configs/ppo_urma.yaml)
python recipes/ppo_urma.py preset=smoke          # a tiny run (tests)
python recipes/ppo_urma.py preset=nominal        # the nominal Go2
python recipes/ppo_urma.py preset=embodiment     # full randomisation + curriculum
python recipes/ppo_urma.py pipeline=base_policy  # the shipped base policy from scratch (8 stages)
python recipes/ppo_urma.py resume=<run>/checkpoints/latest.pt   # the run's own config
python recipes/ppo_urma.py resume=<ckpt> total_frames=60_000_000  # ... trained for longer

A resumed run keeps the checkpoint's config; only the keys in
``embodyrl.training.resume.RESUMABLE_KEYS`` may be overridden. It writes into its own run
folder (no new Hydra folder, no new ``.hydra/`` snapshot), never into ``artifacts/``.
SIGINT, SIGTERM and SIGHUP save a checkpoint and exit with 130, 143 and 129; every exit
prints the command that resumes the run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from embodyrl.checkpoint import LATEST, exit_on_bad_input, load_checkpoint
from embodyrl.config_utils import to_plain
from embodyrl.eval.checks import check_condition_envs
from embodyrl.eval.conditions import DEFAULT_BAND
from embodyrl.eval.periodic import PeriodicEvaluator
from embodyrl.locks import FolderLock
from embodyrl.signals import exit_code, flush_streams, say
from embodyrl.training.config import check_int
from embodyrl.training.next_steps import finish_message
from embodyrl.training.pipeline import default_runners, run_pipeline
from embodyrl.training.ppo import PPOTrainer
from embodyrl.training.resume import (
    check_resumable,
    config_for_resume,
    in_artifacts,
    run_dir_for_resume,
)


def _resumed_dir(resume: str | None, default: str) -> str:
    """Hydra's run dir: the resumed run's folder, else ``default`` (also for a resume that
    main() refuses, so Hydra writes nothing next to it)."""
    if resume and Path(resume).is_file() and not in_artifacts(resume):
        return str(run_dir_for_resume(resume))
    return default


#: Added to the training seed for the evaluator's envs: evaluation draws its trials, sensor
#: noise and commands from a stream of its own, never the one training draws from (the old
#: in-trainer evaluator's offset).
EVAL_SEED_OFFSET = 10_000


def _evaluator(cfg: dict) -> PeriodicEvaluator:
    """The periodic evaluator of a run (built before its trainer: a bad eval config fails
    before the first env step)."""
    check_int("seed", cfg["seed"], 0)  # read here before the trainer checks the rest
    evaluator = PeriodicEvaluator(cfg["eval"], cfg["env"], cfg["seed"] + EVAL_SEED_OFFSET)
    conditions = [*evaluator.conditions, evaluator.video_condition]
    check_condition_envs("eval.conditions", conditions, cfg["env"], DEFAULT_BAND)
    return evaluator


OmegaConf.register_new_resolver("resumed_dir", _resumed_dir, replace=True)
OmegaConf.register_new_resolver(
    "unless_resume", lambda resume, value: None if resume else value, replace=True
)


@hydra.main(config_path="../configs", config_name="ppo_urma", version_base="1.3")
@exit_on_bad_input
def main(cfg: DictConfig) -> None:
    cfg = to_plain(cfg)
    if cfg.get("pipeline"):  # pipeline=base_policy: every stage, resumable across stages
        run_pipeline(cfg["pipeline"], default_runners(_evaluator))
        return
    cfg.pop("pipeline", None)
    if cfg["resume"]:
        check_resumable(cfg["resume"])
        state = load_checkpoint(cfg["resume"])
        check_resumable(cfg["resume"], state, needs=("optimizer", "env", "counters"))
        cfg = config_for_resume(cfg, state["config"], list(HydraConfig.get().overrides.task))
        run_dir = run_dir_for_resume(cfg["resume"])
    else:
        run_dir = Path(HydraConfig.get().runtime.output_dir)
    evaluator = _evaluator(cfg)
    with FolderLock(run_dir, "run folder"):
        trainer = PPOTrainer(cfg, run_dir, evaluator)
        latest = trainer.checkpoints.dir / LATEST
        say(f"if it stops (even killed): python recipes/ppo_urma.py resume={latest}")
        try:
            metrics = trainer.train()
        finally:
            latest = trainer.checkpoints.dir / LATEST
            if latest.is_file():
                say(f"resume with: python recipes/ppo_urma.py resume={latest}")
    say(f"run dir: {run_dir}")
    if trainer.stop_reason() is not None:  # a limit ended it: what to run next
        criteria = (cfg["eval"] or {}).get("criteria")
        latest = trainer.checkpoints.dir / LATEST
        reason, stop_at = trainer.stop_reason(), cfg["stop_at_criteria"]
        say(finish_message(latest, reason, trainer.counters, criteria, stop_at))
    for key in sorted(k for k in metrics if k.startswith(("eval/", "train/"))):
        say(f"{key}: {metrics[key]:.4f}")
    flush_streams()
    if trainer.interrupted is not None:
        sys.exit(exit_code(trainer.interrupted))


if __name__ == "__main__":
    main()
