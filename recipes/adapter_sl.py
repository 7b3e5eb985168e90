"""Train an embodiment adapter by supervised learning on a collected dataset.

python recipes/adapter_sl.py dataset=runs/datasets/embodiment                     # explicit LSTM
python recipes/adapter_sl.py dataset=... adapter.representation=latent
python recipes/adapter_sl.py adapter_sl=smoke dataset=...                     # a tiny run
python recipes/adapter_sl.py resume=runs/adapter_sl/<run>                     # continue

MSE on normalised targets (embodyrl.data.targets), validation RMSE per target group logged
through embodyrl.logging.RunLogger (CSV + W&B offline), ``best.pt`` kept at the best
validation error, ``latest.pt`` at every validation (for resume), early stopping after
``train.patience`` validations without improvement, a tqdm bar. Checkpoints hold tensors and
plain values only (``torch.load(weights_only=True)``); ``embodyrl.modules.adapters.load_adapter``
reads them.
"""

from __future__ import annotations

import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from torchrl.checkpoint import GlobalRNGState
from tqdm import tqdm

from embodyrl.checkpoint import load_checkpoint, save_checkpoint
from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.data import EmbodimentDataset
from embodyrl.data.targets import GroupErrors, joint_target_key, normalised_loss
from embodyrl.io import file_sha256
from embodyrl.logging import RunLogger
from embodyrl.modules.adapters import AdapterConfig, adapter_state, make_adapter
from embodyrl.provenance import git_commit

LATEST, BEST = "latest.pt", "best.pt"


def check_dataset(cfg: dict, train: EmbodimentDataset, adapter_cfg: AdapterConfig) -> None:
    """Errors that name the mismatch between the run's settings and the dataset."""
    base = train.card["base_policy"]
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


def set_normalisers(adapter, train: EmbodimentDataset, windows: int, gen: torch.Generator):
    batch = train.sample(windows, 1, gen)
    key = joint_target_key(adapter.cfg.representation)
    adapter.set_target_stats(batch.get(key), batch.get("body_description"))


def validate(adapter, val: EmbodimentDataset, window: int, limit: int | None) -> dict:
    adapter.eval()
    errors = GroupErrors(adapter)
    for batch in val.iterate(1024, window, limit):
        errors.add(batch)
    adapter.train()
    return errors.rmse()


def train_adapter(cfg: dict, run_dir: Path) -> dict:
    """Train (or continue, when ``run_dir/latest.pt`` exists) and return the best metrics."""
    run_dir.mkdir(parents=True, exist_ok=True)
    resume = load_checkpoint(run_dir / LATEST) if (run_dir / LATEST).is_file() else None
    if resume is not None:  # the run's own settings, except how much longer to go
        cfg = {**resume["config"], "train": {**resume["config"]["train"], **_budget(cfg)}}
    t = cfg["train"]
    train = EmbodimentDataset(cfg["dataset"], "train")
    val = EmbodimentDataset(cfg["dataset"], "val")
    adapter_cfg = dataclass_from_dict(
        AdapterConfig, {"latent_dim": train.latent_dim, **cfg["adapter"]}, "adapter"
    )
    check_dataset(cfg, train, adapter_cfg)
    net = make_adapter(adapter_cfg).module
    optimizer = torch.optim.AdamW(net.parameters(), lr=t["lr"], weight_decay=t["weight_decay"])
    gen = torch.Generator().manual_seed(int(cfg["seed"]))
    torch.manual_seed(int(cfg["seed"]))
    step, best, bad = 0, float("inf"), 0
    if resume is None:
        set_normalisers(net, train, int(t["stats_windows"]), gen)
    else:
        net.load_state_dict(resume["adapter"])
        optimizer.load_state_dict(resume["optimizer"])
        gen.set_state(resume["generator"])
        GlobalRNGState().load_state_dict(resume["rng"])
        step, best, bad = resume["step"], resume["best"], resume["bad_evals"]
    cfg["adapter"] = to_plain(adapter_cfg.__dict__)
    logger = RunLogger(
        run_dir,
        cfg,
        project=cfg["logging"]["project"],
        wandb_mode=cfg["logging"]["wandb_mode"],
        resume=resume is not None,
    )
    window, started = adapter_cfg.window, time.time()
    deadline = started + 60 * t["max_minutes"] if t.get("max_minutes") else None
    best_metrics: dict = resume.get("best_metrics", {}) if resume else {}

    def save(path: Path, metrics: dict) -> None:
        state = {
            **adapter_state(net),
            "optimizer": optimizer.state_dict(),
            "generator": gen.get_state(),
            "rng": GlobalRNGState().state_dict(),
            "step": step,
            "best": best,
            "bad_evals": bad,
            "best_metrics": best_metrics,
            "metrics": metrics,
            "config": cfg,
            "dataset": {"path": str(cfg["dataset"]), "counts": train.card["counts"]},
            "features": train.card.get("features", {}),
            "base_policy": train.card["base_policy"],
            "commits": sorted(set((resume or {}).get("commits", [])) | {git_commit()}),
        }
        save_checkpoint(path, state)

    stopped = "max_steps"
    try:
        with tqdm(total=t["max_steps"], initial=step, unit="step") as bar:
            while step < t["max_steps"]:
                loss = normalised_loss(net, train.sample(t["batch_size"], window, gen))
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(net.parameters(), t["max_grad_norm"])
                optimizer.step()
                step += 1
                bar.update(1)
                bar.set_postfix(loss=f"{loss.item():.4f}", best=f"{best:.4f}", refresh=False)
                out_of_time = deadline is not None and time.time() > deadline
                if step % t["eval_every"] and step < t["max_steps"] and not out_of_time:
                    continue
                rmse = validate(net, val, window, t.get("val_windows"))
                metrics = {
                    "train/loss": loss.item(),
                    **{f"val/rmse_{k}": v for k, v in rmse.items()},
                }
                if rmse["all_norm"] < best:
                    best, bad, best_metrics = rmse["all_norm"], 0, dict(metrics, step=step)
                    save(run_dir / BEST, metrics)
                else:
                    bad += 1
                logger.log({**metrics, "val/best_rmse_all_norm": best}, step)
                save(run_dir / LATEST, metrics)
                if bad >= t["patience"]:
                    stopped = "early_stopping"
                    break
                if out_of_time:
                    stopped = "max_minutes"
                    break
    finally:
        logger.close()
    return {**best_metrics, "stopped": stopped, "run_dir": str(run_dir)}


def _budget(cfg: dict) -> dict:
    return {k: cfg["train"][k] for k in ("max_steps", "max_minutes") if k in cfg["train"]}


@hydra.main(config_path="../configs", config_name="adapter_sl", version_base="1.3")
def main(cfg: DictConfig) -> None:
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("hydra", None)
    if plain.get("threads"):
        torch.set_num_threads(int(plain["threads"]))
    run_dir = (
        Path(plain["resume"]) if plain.get("resume") else Path(HydraConfig.get().runtime.output_dir)
    )
    result = train_adapter(plain, run_dir)
    for key, value in sorted(result.items()):
        print(f"{key}: {value}")


if __name__ == "__main__":
    main()
