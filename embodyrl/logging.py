"""Run logging: one ``metrics.csv`` table that is always written, plus a W&B run through
``torchrl.record.loggers.WandbLogger`` (offline by default).

``RunLogger`` owns one run directory::

    run_dir/
        metrics.csv      # "step" + one column per metric key, flushed after every row
        config.yaml      # the run config (written once; a resume never rewrites it)
        wandb_id.txt     # the W&B run id, reused by ``resume=True``
        wandb/           # W&B files (offline runs: ``wandb sync run_dir/wandb/offline-run-*``)
        videos/          # GIFs written by ``log_video``

Why the table is ours: torchrl's ``CSVLogger`` writes one ``scalars/<name>.csv`` file per
metric, while the learning-curve plots (``embodyrl.eval.plots``) and users read one table with
a row per iteration. Why GIFs are written here: ``WandbLogger.log_video`` needs moviepy and
``CSVLogger``'s mp4 needs torchcodec, neither of which the project installs; the GIF goes to
W&B through ``WandbLogger.log_metrics`` as a ``wandb.Video``.
"""

from __future__ import annotations

import csv
import io
import math
import numbers
import os
import re
import secrets
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from embodyrl.config_utils import to_plain
from embodyrl.io import atomic_write

__all__ = ["RunLogger", "WANDB_MODES", "write_gif"]

WANDB_MODES = ("offline", "online", "disabled")

_METRICS_FILE = "metrics.csv"
_WANDB_ID_FILE = "wandb_id.txt"
_STEP = "step"


def _metric_key(key: Any) -> str:
    """Metric names are strings; tuple keys (TensorDict style) are joined with "/"."""
    if isinstance(key, tuple):
        return "/".join(str(k) for k in key)
    return str(key)


def _scalar(key: str, value: Any) -> float | int | None:
    if value is None:
        return None
    if isinstance(value, torch.Tensor | np.ndarray):
        if value.size != 1 if isinstance(value, np.ndarray) else value.numel() != 1:
            raise ValueError(f"metric {key!r} must be a scalar, got shape {tuple(value.shape)}")
        return float(value.item())
    if isinstance(value, bool | np.bool_):
        return int(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    raise TypeError(f"metric {key!r} must be a number or a scalar tensor, got {type(value)!r}")


def _format(value: float | int) -> str:
    return repr(value) if isinstance(value, float) else str(value)  # round-trips, nan/inf too


def _row_step(row: Mapping[str, str]) -> float:
    try:
        return float(row.get(_STEP, "") or "nan")
    except ValueError:
        return math.nan


class RunLogger:
    """Log scalar metrics to ``run_dir/metrics.csv`` and to a W&B run.

    Args:
        run_dir: directory of this run; created if needed.
        config: the run config (dict or OmegaConf), written to ``run_dir/config.yaml`` (unless
            resuming a run that has one) and passed to W&B.
        project: W&B project.
        run_name: W&B display name (defaults to the run directory's name).
        wandb_mode: ``"offline"`` (default; no login, no network), ``"online"`` or
            ``"disabled"`` (no W&B at all; the CSV is still written).
        resume: continue an earlier run in the same ``run_dir``: append to its CSV (keeping its
            columns) and resume the W&B run whose id is in ``run_dir/wandb_id.txt``. Call
            :meth:`truncate_after` with the step of the checkpoint you restart from.
        wandb_settings: extra ``wandb.Settings`` fields (defaults: silent, no console capture).

    Each :meth:`log` call writes one CSV row and flushes it. A new metric key widens the CSV
    header (the file is rewritten atomically). W&B gets each metric against a step metric of
    its group (torchrl's ``<prefix>/step``), not W&B's own ``_step``, so a resumed run that
    re-logs steps after its checkpoint is not dropped.
    """

    def __init__(
        self,
        run_dir: str | os.PathLike,
        config: Mapping[str, Any] | None = None,
        *,
        project: str = "embodyrl",
        run_name: str | None = None,
        wandb_mode: str = "offline",
        resume: bool = False,
        wandb_settings: Mapping[str, Any] | None = None,
    ) -> None:
        if wandb_mode not in WANDB_MODES:
            raise ValueError(
                f"wandb_mode={wandb_mode!r} is not supported; use one of {', '.join(WANDB_MODES)}"
            )
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.resume = resume
        self.config = to_plain(config) if config is not None else {}
        self._closed = False
        self._file = None
        self._wandb = None
        self.wandb_id: str | None = None
        self.config_path = self.run_dir / "config.yaml"
        if not (resume and self.config_path.exists()):
            import yaml

            atomic_write(self.config_path, yaml.safe_dump(self.config, sort_keys=False))
        self._open_csv()
        if wandb_mode != "disabled":
            try:
                self._init_wandb(project, run_name, wandb_mode, wandb_settings)
            except BaseException:
                self._file.close()
                raise

    # ------------------------------------------------------------------ csv

    @property
    def csv_path(self) -> Path:
        return self.run_dir / _METRICS_FILE

    @property
    def fieldnames(self) -> list[str]:
        """CSV columns: ``"step"`` then the metric keys in the order they first appeared."""
        return list(self._fieldnames)

    def _open_csv(self) -> None:
        path = self.csv_path
        self._fieldnames = [_STEP]
        if self.resume and path.exists() and path.stat().st_size > 0:
            with path.open(newline="", encoding="utf-8") as f:
                header = next(csv.reader(f), None)
            if header:
                if header[0] != _STEP:
                    raise ValueError(f"{path} does not look like a RunLogger CSV (header {header})")
                self._fieldnames = header
            self._file = path.open("a", newline="", encoding="utf-8")
            return
        if path.exists() and path.stat().st_size > 0:
            warnings.warn(
                f"{path} exists and resume=False: starting a new metrics file", stacklevel=3
            )
        self._file = None
        self._rewrite_csv([])

    def _read_rows(self) -> list[dict[str, str]]:
        with self.csv_path.open(newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))

    def _rewrite_csv(self, rows: list[Mapping[str, str]]) -> None:
        """Atomically replace the CSV with ``rows`` under the current header."""
        if self._file is not None:
            self._file.close()
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, self._fieldnames, restval="", extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
        try:
            atomic_write(self.csv_path, text.getvalue())
        finally:
            self._file = self.csv_path.open("a", newline="", encoding="utf-8")

    def truncate_after(self, step: int) -> int:
        """Drop the CSV rows with ``step >= step``; returns how many were dropped (the rows a
        killed run logged after the checkpoint it resumes from)."""
        self._check_open()
        self._file.flush()
        rows = self._read_rows()
        kept = [r for r in rows if not _row_step(r) >= step]
        if len(kept) != len(rows):
            self._rewrite_csv(kept)
        return len(rows) - len(kept)

    # ------------------------------------------------------------------ wandb

    def _init_wandb(self, project, run_name, mode, wandb_settings) -> None:
        os.environ.setdefault("WANDB_SILENT", "true")
        import wandb
        from torchrl.record.loggers import WandbLogger

        id_file = self.run_dir / _WANDB_ID_FILE
        run_id = None
        if self.resume and id_file.exists():
            run_id = id_file.read_text(encoding="utf-8").strip() or None
        if self.resume and run_id is None:
            warnings.warn(f"resume=True but no W&B run id in {id_file}; new W&B run", stacklevel=3)
        if run_id is None:
            run_id = secrets.token_hex(4)
            atomic_write(id_file, run_id + "\n")
        self.wandb_id = run_id
        # offline=False: torchrl would set WANDB_MODE=dryrun for the whole process; the mode
        # goes to wandb.init instead.
        self._wandb = WandbLogger(
            exp_name=run_name or self.run_dir.resolve().name,
            save_dir=str(self.run_dir),
            id=run_id,
            project=project,
            mode=mode,
            config=self.config,
            settings=wandb.Settings(**{"silent": True, "console": "off", **(wandb_settings or {})}),
            log_env_packages=False,
        )

    @property
    def wandb_run(self):
        """The live ``wandb`` run (``None`` when disabled or closed)."""
        return None if self._wandb is None else self._wandb.experiment

    @property
    def wandb_dir(self) -> Path | None:
        """The directory of this W&B run (``run_dir/wandb/offline-run-...`` when offline)."""
        run = self.wandb_run
        return None if run is None else Path(run.dir).parent

    # ------------------------------------------------------------------ logging

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("RunLogger is closed")

    def log(self, metrics: Mapping[Any, float | int | torch.Tensor], step: int) -> None:
        """Log scalar metrics at ``step`` (tensors become floats; ``None`` values are skipped)."""
        self._check_open()
        step = int(step)
        values: dict[str, float | int] = {}
        for key, value in metrics.items():
            name = _metric_key(key)
            if name == _STEP:
                raise ValueError('"step" is reserved; pass it as the step argument')
            v = _scalar(name, value)
            if v is not None:
                values[name] = v
        if not values:
            return
        new = [k for k in values if k not in self._fieldnames]
        if new:
            self._file.flush()
            rows = self._read_rows()
            self._fieldnames.extend(new)
            self._rewrite_csv(rows)
        row = {_STEP: step, **{k: _format(v) for k, v in values.items()}}
        csv.DictWriter(self._file, self._fieldnames, restval="").writerow(row)
        self._file.flush()
        if self._wandb is not None:
            self._wandb.log_metrics(values, step=step)

    def log_video(
        self, frames: np.ndarray, step: int, fps: int = 25, key: str = "eval/video"
    ) -> Path | None:
        """Save ``frames`` ([T, H, W, 3] uint8) as ``run_dir/videos/<key>_<step>.gif`` and log
        it to W&B. Any failure becomes a warning and returns ``None``: a video never stops a
        training run."""
        self._check_open()
        video_dir = self.run_dir / "videos"
        name = f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', key)}_{int(step):09d}.gif"
        try:
            video_dir.mkdir(exist_ok=True)
            path = write_gif(frames, video_dir / name, fps)
        except Exception as e:  # never crash a run over a video
            warnings.warn(f"could not write video {key!r} at step {step}: {e!r}", stacklevel=2)
            return None
        if self._wandb is not None:
            try:
                import wandb

                self._wandb.log_metrics({key: wandb.Video(str(path))}, step=int(step))
            except Exception as e:
                warnings.warn(f"could not log video {path} to W&B: {e!r}", stacklevel=2)
        return path

    # ------------------------------------------------------------------ lifetime

    def close(self, exit_code: int | None = None) -> None:
        """Flush and close the CSV and finish the W&B run. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._file is not None:
                self._file.close()
        finally:
            logger, self._wandb = self._wandb, None
            if logger is not None:
                logger.experiment.finish(exit_code=exit_code)

    def __enter__(self) -> RunLogger:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(exit_code=None if exc_type is None else 1)

    def __del__(self) -> None:
        f = getattr(self, "_file", None)
        if f is not None and not f.closed:
            f.close()


def write_gif(frames: Any, path: str | os.PathLike, fps: int = 25) -> Path:
    """Write ``frames`` ([T, H, W, C] with C in 1, 3, 4; uint8, or floats in [0, 1] or
    [0, 255]) as a looping GIF with Pillow (atomically). Returns the path."""
    from PIL import Image

    if isinstance(frames, torch.Tensor):
        frames = frames.detach().cpu().numpy()
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] not in (1, 3, 4) or frames.shape[0] == 0:
        raise ValueError(f"frames must be [T, H, W, 3], got shape {frames.shape}")
    if frames.dtype != np.uint8:
        if np.issubdtype(frames.dtype, np.floating) and frames.max(initial=0) <= 1.0:
            frames = frames * 255.0
        frames = np.clip(frames, 0, 255).astype(np.uint8)
    if frames.shape[-1] == 1:
        frames = np.repeat(frames, 3, axis=-1)
    images = [Image.fromarray(f) for f in frames[..., :3]]
    duration = max(1, round(1000 / max(fps, 1)))
    return atomic_write(
        path,
        lambda f: images[0].save(
            f, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0
        ),
    )
