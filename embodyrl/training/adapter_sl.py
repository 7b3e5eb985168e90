"""Supervised training of an embodiment adapter on a collected dataset (``recipes/adapter_sl.py``).

MSE on normalised targets (:mod:`embodyrl.data.targets`), validation RMSE per target group
logged through :class:`embodyrl.logging.RunLogger` (CSV + W&B offline), ``best.pt`` kept at
the best validation error, ``latest.pt`` at every validation (for resume), early stopping
after ``train.patience`` validations without improvement, a tqdm bar. Checkpoints hold
tensors and plain values only (``torch.load(weights_only=True)``);
:func:`embodyrl.modules.adapters.load_adapter` reads them.

Exact and reproducible: the seed is set before anything random is built, so two fresh runs
are bit-identical; a resumed run (``run_dir/latest.pt``) drops the CSV rows logged after its
checkpoint, so killed-and-resumed equals uninterrupted. The run folder is locked for the
whole training (:class:`~embodyrl.locks.FolderLock`). SIGINT, SIGTERM and SIGHUP finish the
step in flight, save ``latest.pt`` and return with ``stopped="interrupted"`` and ``signal``.

The run config is the plain dict of ``configs/adapter_sl.yaml`` (``seed``, ``dataset``,
``base_policy``, ``adapter``: an :class:`~embodyrl.modules.adapters.AdapterConfig`,
``train``: an :class:`AdapterTrainConfig`, ``logging``); a checkpoint records it whole.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import torch
from torchrl.checkpoint import GlobalRNGState
from tqdm import tqdm

from embodyrl.checkpoint import BEST, LATEST, CheckpointError, load_checkpoint, save_checkpoint
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.data import dataset_paths, open_dataset
from embodyrl.data.dataset import BODY_TARGET
from embodyrl.data.targets import AdaptableLatent, GroupErrors, joint_target_key, normalised_loss
from embodyrl.data.union import Dataset
from embodyrl.io import file_sha256
from embodyrl.locks import FolderLock
from embodyrl.logging import RunLogger
from embodyrl.modules.adapters import (
    Adapter,
    AdapterConfig,
    adapter_state,
    config_dict,
    load_adapter,
    make_adapter,
    saved_config,
)
from embodyrl.modules.loading import load_policy
from embodyrl.modules.urma import split_actor
from embodyrl.pipeline_span import pipeline_desc
from embodyrl.provenance import git_commit, machine_label
from embodyrl.signals import exit_code, flush_streams, safe_stderr, say
from embodyrl.training.adapter_config import AdapterTrainConfig, check_config, resume_config
from embodyrl.training.interrupts import Interrupts

__all__ = [
    "BEST",
    "LATEST",
    "AdapterTrainConfig",
    "check_dataset",
    "run_recipe",
    "train_adapter",
]

VAL_BATCH = 1024  # windows per validation batch (memory only)
#: ``train`` fields a resumed run takes from the new command (its new budget: total steps and total
#: minutes, counted over every session).
BUDGET = ("max_steps", "max_minutes")


def check_dataset(cfg: dict, train: Dataset, adapter_cfg: AdapterConfig) -> None:
    """Errors that name the mismatch between the run's settings and the dataset."""
    base = train.card["base_policy"]
    if adapter_cfg.window > train.steps:
        raise ValueError(
            f"bad config value adapter.window={adapter_cfg.window}: allowed 1..{train.steps}, "
            f"the length of dataset {train.root}'s trajectories"
        )
    if adapter_cfg.representation == "latent" and adapter_cfg.latent_dim != train.latent_dim:
        raise ValueError(
            f"adapter.latent_dim={adapter_cfg.latent_dim} but dataset {train.root} holds "
            f"{train.latent_dim}-dim latents (base policy sha256 {base['sha256'][:12]})"
        )
    if cfg.get("base_policy"):
        given = file_sha256(cfg["base_policy"])
        if given != base["sha256"]:
            raise ValueError(
                f"base policy {cfg['base_policy']} (sha256 {given[:12]}) is not the policy "
                f"dataset {train.root} was collected with ({base['path']}, sha256 "
                f"{base['sha256'][:12]})"
            )


def adaptable_latent(cfg: dict, train: Dataset, adapter_cfg: AdapterConfig) -> AdaptableLatent:
    """The latent labeller of the dataset's own base policy (``base_policy``, else the path
    in the dataset card, whose sha256 must match the card's)."""
    recorded = train.card["base_policy"]
    path = cfg.get("base_policy") or recorded["path"]
    if not Path(path).is_file() or file_sha256(path) != recorded["sha256"]:
        raise ValueError(
            f"a latent adapter with latent_target='adaptable' needs the dataset's base policy "
            f"(sha256 {recorded['sha256'][:12]}) to compute its targets; {path} is not it: "
            "pass base_policy=<that checkpoint>"
        )
    encoder, _ = split_actor(load_policy(path)[0])
    return AdaptableLatent(encoder.module.net.eval().requires_grad_(False), adapter_cfg.columns)


def set_normalisers(net: Adapter, train: Dataset, windows: int, gen: torch.Generator):
    """The adapter's target normalisers from ``windows`` random training rows."""
    batch = train.sample(windows, 1, gen)
    net.set_target_stats(batch.get(joint_target_key(net.cfg.representation)), batch[BODY_TARGET])


def validate(net: Adapter, val: Dataset, window: int, limit: int | None) -> dict:
    """RMSE per target group over (``limit`` evenly spaced) validation windows."""
    net.eval()
    errors = GroupErrors(net)
    device = net.joint_mean.device
    for batch in val.iterate(VAL_BATCH, window, limit):
        errors.add(batch.to(device))
    net.train()
    return errors.rmse()


def _initial_weights(cfg: dict, train: Dataset) -> dict | None:
    """The ``init_from`` adapter checkpoint (weights, target normalisers and architecture for
    a new run, e.g. RMA's second round on the adaptive policy's own states), checked against
    the dataset's base policy; None without ``init_from``."""
    path = cfg.get("init_from")
    if not path:
        return None
    if not Path(path).is_file():
        raise FileNotFoundError(f"init_from={path}: no such adapter checkpoint")
    _, state = load_adapter(path)  # refuses a file that is not an adapter checkpoint
    own, data = state.get("base_policy", {}).get("sha256"), train.card["base_policy"]["sha256"]
    if own != data:
        raise ValueError(
            f"init_from={path} was trained for base policy sha256 {str(own)[:12]}, but dataset "
            f"{train.root} was collected with {data[:12]}"
        )
    return state


def _recorded_path(dataset) -> str | list[str]:
    """The dataset path(s) a checkpoint records: one string, or a list for a union."""
    paths = dataset_paths(dataset)
    return paths[0] if len(paths) == 1 else paths


def _resumed_config(saved: dict, given: dict) -> dict:
    """The run's own settings, except how much longer to go (``BUDGET``), ``threads``,
    ``verify`` and ``logging.wandb_mode`` from ``given``."""
    budget = {k: given["train"][k] for k in BUDGET if k in given.get("train", {})}
    out = {**saved, "train": {**saved["train"], **budget}}
    out.update({k: given[k] for k in ("threads", "verify") if k in given})
    if "wandb_mode" in given.get("logging", {}):
        out["logging"] = {**saved["logging"], "wandb_mode": given["logging"]["wandb_mode"]}
    return out


def run_recipe(cfg: dict, output_dir: str | Path, overrides: list[str]) -> int:
    """``recipes/adapter_sl.py``: check the config (unknown keys too), take a resumed run's
    own config, train in ``output_dir`` (or the resumed folder), print the result and the
    resume command; returns the exit status (128 + the signal that stopped it, else 0)."""
    check_config(cfg)
    if cfg.get("resume"):
        cfg = resume_config(cfg, overrides)
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg["threads"]))
    run_dir = Path(cfg["resume"] or output_dir)
    say(f"if it stops (even killed): python recipes/adapter_sl.py resume={run_dir}")
    try:
        result = train_adapter(cfg, run_dir)
    finally:
        if (run_dir / LATEST).is_file():
            say(f"resume with: python recipes/adapter_sl.py resume={run_dir}")
    for key, value in sorted(result.items()):
        say(f"{key}: {value}")
    context = rmse_context(result.get("val/rmse_all_norm"))
    if context:
        say(context)
    flush_streams()
    return 0 if result.get("signal") is None else exit_code(result["signal"])


def shipped_rmse(name: str = "adapter_explicit") -> float | None:
    """The shipped adapter's best ``val/rmse_all_norm`` (on its own dataset), if it is here."""
    from embodyrl import zoo

    try:
        state = load_checkpoint(zoo.model_path(name))
    except (FileNotFoundError, KeyError, ValueError, CheckpointError):
        return None
    value = (state.get("best_metrics") or {}).get("val/rmse_all_norm")
    return None if value is None else float(value)


def rmse_context(rmse: float | None) -> str | None:
    """What a normalised validation RMSE means: 1.0 is the mean predictor, beside the shipped
    adapter's figure."""
    if rmse is None:
        return None
    verdict = "better than" if rmse < 1.0 else "no better than"
    line = (
        f"val/rmse_all_norm {rmse:.3f}: 1.0 is the mean predictor (always the dataset's mean), "
        f"so this is {verdict} it"
    )
    shipped = shipped_rmse()
    if shipped is not None:
        line += f"; the shipped adapter_explicit reached {shipped:.3f} on its own validation split"
    return line


def train_adapter(cfg: dict, run_dir: str | Path) -> dict:
    """Train (or continue, when ``run_dir/latest.pt`` exists) and return the best metrics,
    with ``stopped`` (``max_steps``, ``early_stopping``, ``max_minutes`` or ``interrupted``,
    then with ``signal``) and ``run_dir``."""
    check_config(cfg, unknown_keys=False)
    run_dir = Path(run_dir)
    with FolderLock(run_dir, "run folder"):
        return _train(cfg, run_dir)


def finished_reason(state: dict, t: AdapterTrainConfig) -> tuple[str, str] | None:
    """``(stopped, why)`` when the run that saved ``state`` has nothing left to train under
    ``t`` (early stopping, its step budget, or its time budget over all sessions), else None."""
    if state.get("stopped") == "early_stopping" or state["bad_evals"] >= t.patience:
        return "early_stopping", f"early stopping at step {state['step']}"
    if state["step"] >= t.max_steps:
        return "max_steps", f"train.max_steps={t.max_steps} reached"
    if t.max_minutes and float(state.get("wall_clock_s", 0.0)) >= 60 * t.max_minutes:
        return "max_minutes", f"train.max_minutes={t.max_minutes} spent (raise it to go on)"
    return None


def _train(cfg: dict, run_dir: Path) -> dict:
    resume = load_checkpoint(run_dir / LATEST) if (run_dir / LATEST).is_file() else None
    cfg = _resumed_config(resume["config"], cfg) if resume is not None else dict(cfg)
    torch.manual_seed(int(cfg["seed"]))  # before anything random is built
    gen = torch.Generator().manual_seed(int(cfg["seed"]))
    t = dataclass_from_dict(AdapterTrainConfig, cfg.get("train"), "train")
    done = None if resume is None else finished_reason(resume, t)
    if done is not None:  # a rerun of a finished run: its result, nothing trained or written
        say(f"{run_dir}: already finished ({done[1]}); nothing to train")
        return {**resume.get("best_metrics", {}), "stopped": done[0], "run_dir": str(run_dir)}
    verify = bool(cfg.get("verify", True))
    train = open_dataset(cfg["dataset"], "train", verify=verify)
    val = open_dataset(cfg["dataset"], "val", verify=verify)
    initial = _initial_weights(cfg, train) if resume is None else None
    if initial is not None:  # the architecture (and targets) are the checkpoint's
        cfg["adapter"] = config_dict(saved_config(initial))
    adapter_cfg = dataclass_from_dict(
        AdapterConfig, {"latent_dim": train.latent_dim, **cfg["adapter"]}, "adapter"
    )
    check_dataset(cfg, train, adapter_cfg)
    for split in (train, val):
        if adapter_cfg.representation == "explicit":
            split.select_columns(adapter_cfg.columns)
        elif adapter_cfg.latent_target == "adaptable":
            split.relabel_latents(adaptable_latent(cfg, train, adapter_cfg))
    net = make_adapter(adapter_cfg).module.to(t.device)  # the batches go there too
    optimizer = torch.optim.AdamW(net.parameters(), lr=t.lr, weight_decay=t.weight_decay)
    progress = {
        "step": 0,
        "best": float("inf"),
        "bad_evals": 0,
        "best_metrics": {},
        "wall_clock_s": 0.0,  # training time over every session of this run (resumes add)
        "stopped": None,  # why the last session ended: max_steps, early_stopping, max_minutes
    }
    if initial is not None:
        net.load_state_dict(initial["adapter"])  # its normalisers too: the same target scale
    elif resume is None:
        set_normalisers(net, train, t.stats_windows, gen)
    else:
        net.load_state_dict(resume["adapter"])
        optimizer.load_state_dict(resume["optimizer"])
        gen.set_state(resume["generator"])
        GlobalRNGState().load_state_dict(resume["rng"])
        progress.update({k: resume[k] for k in ("step", "best", "bad_evals")})
        progress["wall_clock_s"] = float(resume.get("wall_clock_s", 0.0))
        progress["best_metrics"] = resume.get("best_metrics", {})
    cfg["adapter"] = config_dict(adapter_cfg)
    cfg["train"] = dataclasses.asdict(t)
    commits = sorted(set((resume or {}).get("commits", [])) | {git_commit()})
    machines = [*(resume or {}).get("machines", []), machine_label()]  # one per segment
    dataset = {"path": _recorded_path(cfg["dataset"]), "counts": train.card["counts"]}
    provenance = {
        "config": cfg,
        "dataset": {**dataset, "sha256": _data_sha256(train)},
        "features": train.card.get("features", {}),
        "base_policy": train.card["base_policy"],
        "commits": commits,
        "machines": machines,  # what its wall-clock was measured on
    }

    session_start, clock_before = time.time(), progress["wall_clock_s"]

    def save(path: Path, metrics: dict) -> None:
        progress["wall_clock_s"] = round(clock_before + time.time() - session_start, 1)
        rng = {"generator": gen.get_state(), "rng": GlobalRNGState().state_dict()}
        state = {**adapter_state(net), "optimizer": optimizer.state_dict(), **rng}
        save_checkpoint(path, {**state, **progress, "metrics": metrics, **provenance})

    log = cfg["logging"]
    logger = RunLogger(
        run_dir,
        cfg,
        project=log["project"],
        wandb_mode=log["wandb_mode"],
        resume=resume is not None,
    )
    if resume is not None:  # rows a killed session logged after its checkpoint
        logger.truncate_after(progress["step"] + 1)
    # the time budget counts every session, as PPO's does (a killed run trains no longer)
    deadline = session_start + 60 * t.max_minutes - clock_before if t.max_minutes else None
    stopped = "max_steps"
    metrics = dict((resume or {}).get("metrics", {}))
    interrupts = Interrupts().install()
    bar = tqdm(
        total=t.max_steps,
        initial=progress["step"],
        unit="step",
        desc=pipeline_desc(),
        file=safe_stderr(),
    )
    try:
        try:
            while progress["step"] < t.max_steps:
                with interrupts.protected():  # a signal waits for the step (and its validation)
                    for group in optimizer.param_groups:
                        group["lr"] = t.lr_at(progress["step"])
                    batch = train.sample(t.batch_size, adapter_cfg.window, gen).to(t.device)
                    loss = normalised_loss(net, batch, t.loss)
                    loss_value = loss.item()  # the one host read of a step (a sync on a GPU)
                    if not math.isfinite(loss_value):
                        raise FloatingPointError(
                            f"step {progress['step'] + 1}: the training loss is {loss_value} "
                            f"(dataset {train.root}); latest.pt keeps step {progress['step']} or "
                            "earlier"
                        )
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(net.parameters(), t.max_grad_norm)
                    optimizer.step()
                    progress["step"] += 1
                    step, best = progress["step"], progress["best"]
                    bar.update(1)
                    bar.set_postfix(
                        loss=f"{loss_value:.4f}", best_rmse=f"{best:.3f} (mean=1.0)", refresh=False
                    )
                    out_of_time = deadline is not None and time.time() > deadline
                    if not (step % t.eval_every and step < t.max_steps and not out_of_time):
                        rmse = validate(net, val, adapter_cfg.window, t.val_windows)
                        metrics = {
                            "train/loss": loss_value,
                            **{f"val/rmse_{k}": v for k, v in rmse.items()},
                        }
                        if rmse["all_norm"] < best:
                            progress.update(best=rmse["all_norm"], bad_evals=0)
                            progress["best_metrics"] = dict(metrics, step=step)
                            save(run_dir / BEST, metrics)
                        else:
                            progress["bad_evals"] += 1
                        logger.log({**metrics, "val/best_rmse_all_norm": progress["best"]}, step)
                        save(run_dir / LATEST, metrics)
                        if progress["bad_evals"] >= t.patience:
                            stopped = "early_stopping"
                            break
                        if out_of_time:
                            stopped = "max_minutes"
                            break
                interrupts.check()
            progress["stopped"] = stopped  # an interrupted session records none
        except KeyboardInterrupt:
            stopped = "interrupted"
        finally:
            interrupts.restore()
            bar.close()
        if not interrupts.forced:  # forced: a half-done step, keep the last whole save
            save(run_dir / LATEST, metrics)
    finally:
        logger.close()
    out = {**progress["best_metrics"], "stopped": stopped, "run_dir": str(run_dir)}
    if interrupts.signum is not None:
        out["signal"] = int(interrupts.signum)
    return out


def _data_sha256(dataset: Dataset) -> str | list | None:
    """The dataset's data sha256 (a list for a union), as its ``progress.json`` records it."""
    parts = getattr(dataset, "parts", None)
    return dataset.sha256 if parts is None else [p.sha256 for p in parts]
