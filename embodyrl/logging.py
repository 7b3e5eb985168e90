"""Run logging: a CSV file that is always written, plus an optional Weights & Biases run.

``RunLogger`` owns one run directory::

    run_dir/
        metrics.csv      # "step" + one column per metric key, flushed after every row
        config.yaml      # the run config (config.json when PyYAML is missing)
        wandb_id.txt     # the W&B run id, reused by ``resume=True``
        wandb/           # W&B files (offline runs: ``wandb sync run_dir/wandb/offline-run-*``)
        videos/          # GIFs written by ``log_video``

W&B defaults to offline mode, which never logs in and never touches the network; the data is
uploaded later with ``wandb sync``. ``wandb_mode="disabled"`` skips W&B entirely (it is not even
imported).
"""

from __future__ import annotations

import csv
import json
import math
import numbers
import os
import re
import secrets
import tempfile
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["RunLogger", "WANDB_MODES", "write_gif"]

WANDB_MODES = ("offline", "online", "disabled")

_METRICS_FILE = "metrics.csv"
_WANDB_ID_FILE = "wandb_id.txt"
_STEP = "step"


def _atomic_write_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _plain(obj: Any) -> Any:
    """Turn a config into YAML/JSON-safe builtins (dicts, lists, str, numbers, None)."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (bool, str)) or obj is None:
        return obj
    if isinstance(obj, torch.Tensor):
        return obj.item() if obj.numel() == 1 else obj.tolist()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, numbers.Integral):
        return int(obj)
    if isinstance(obj, numbers.Real):
        return float(obj)
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return str(obj)


def _to_container(config: Any) -> Any:
    """Resolve an OmegaConf/Hydra config into plain containers; leave anything else as is."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf
    except ImportError:  # pragma: no cover - omegaconf ships with hydra-core
        return config
    if isinstance(config, (DictConfig, ListConfig)):
        return OmegaConf.to_container(config, resolve=True)
    return config


def _metric_key(key: Any) -> str:
    """Metric names are strings; tuple keys (TensorDict style) are joined with "/"."""
    if isinstance(key, tuple):
        return "/".join(str(k) for k in key)
    return str(key)


def _scalar(key: str, value: Any) -> float | int | None:
    if value is None:
        return None
    if isinstance(value, torch.Tensor):
        if value.numel() != 1:
            raise ValueError(
                f"metric {key!r} must be a scalar, got a tensor of shape {tuple(value.shape)}"
            )
        return float(value.detach().cpu().item())
    if isinstance(value, np.ndarray):
        if value.size != 1:
            raise ValueError(
                f"metric {key!r} must be a scalar, got an array of shape {value.shape}"
            )
        return float(value.item())
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    raise TypeError(f"metric {key!r} must be a number or a scalar tensor, got {type(value)!r}")


def _format(value: float | int | None) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # shortest round-trip representation; "nan"/"inf" parse back
    return str(value)


def _row_step(row: Mapping[str, str]) -> float:
    try:
        return float(row.get(_STEP, "") or "nan")
    except ValueError:
        return math.nan


class RunLogger:
    """Log scalar metrics to ``run_dir/metrics.csv`` and to a W&B run.

    Args:
        run_dir: directory of this run; created if needed.
        config: the run config (dict, or an OmegaConf/Hydra config), written to
            ``run_dir/config.yaml`` and passed to W&B.
        project: W&B project.
        run_name: W&B display name (defaults to the run directory's name).
        wandb_mode: ``"offline"`` (default; no login, no network), ``"online"`` or
            ``"disabled"`` (no W&B at all; the CSV is still written).
        resume: continue an earlier run in the same ``run_dir``: append to its CSV (keeping its
            columns) and resume the W&B run whose id is stored in ``run_dir/wandb_id.txt``.
            Call :meth:`truncate_after` with the step of the checkpoint you restart from to drop
            the rows logged after it.
        wandb_settings: extra ``wandb.Settings`` fields (defaults: ``silent=True``,
            ``console="off"``).
        wandb_kwargs: extra keyword arguments for ``wandb.init`` (``tags``, ``group``,
            ``entity``, ...).

    Each :meth:`log` call writes one CSV row and flushes it, so a killed run loses nothing that
    was logged. A metric key seen for the first time widens the CSV header (the file is
    rewritten with the new header; cells of other rows are left empty). W&B receives the step as
    the ``"step"`` metric, used as x axis for every other metric, instead of W&B's own
    monotonic ``_step``; so a resumed run that re-logs earlier steps is not dropped by W&B.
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
        wandb_kwargs: Mapping[str, Any] | None = None,
    ) -> None:
        if wandb_mode not in WANDB_MODES:
            raise ValueError(
                f"wandb_mode={wandb_mode!r} is not supported; use one of {', '.join(WANDB_MODES)}"
            )
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.wandb_mode = wandb_mode
        self.resume = resume
        self.config = _plain(_to_container(config)) if config is not None else {}
        self._closed = False
        self._file = None
        self.wandb_run = None
        self.wandb_id: str | None = None

        self.config_path = self._write_config(self.config)
        self._open_csv()
        if wandb_mode != "disabled":
            try:
                self._init_wandb(project, run_name, wandb_settings, wandb_kwargs)
            except BaseException:
                self._file.close()
                raise

    # ------------------------------------------------------------------ files

    @property
    def csv_path(self) -> Path:
        return self.run_dir / _METRICS_FILE

    @property
    def fieldnames(self) -> list[str]:
        """CSV columns: ``"step"`` then the metric keys in the order they first appeared."""
        return list(self._fieldnames)

    def _write_config(self, config: dict) -> Path:
        try:
            import yaml
        except ImportError:  # pragma: no cover - PyYAML ships with hydra-core
            path = self.run_dir / "config.json"
            _atomic_write_text(path, json.dumps(config, indent=2) + "\n")
            return path
        path = self.run_dir / "config.yaml"
        _atomic_write_text(path, yaml.safe_dump(config, sort_keys=False))
        return path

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
        else:
            if path.exists() and path.stat().st_size > 0:
                warnings.warn(
                    f"{path} exists and resume=False: starting a new metrics file", stacklevel=3
                )
            self._file = path.open("w", newline="", encoding="utf-8")
            self._writer().writeheader()
            self._file.flush()

    def _writer(self) -> csv.DictWriter:
        return csv.DictWriter(self._file, fieldnames=self._fieldnames, restval="")

    def _read_rows(self) -> list[dict[str, str]]:
        with self.csv_path.open(newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))

    def _rewrite_csv(self, rows: list[Mapping[str, str]]) -> None:
        """Atomically replace the CSV with ``rows`` under the current header."""
        self._file.close()
        fd, tmp = tempfile.mkstemp(dir=self.run_dir, prefix=f".{_METRICS_FILE}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", newline="", encoding="utf-8") as f:
                w = csv.DictWriter(
                    f, fieldnames=self._fieldnames, restval="", extrasaction="ignore"
                )
                w.writeheader()
                w.writerows(rows)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.csv_path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        finally:
            self._file = self.csv_path.open("a", newline="", encoding="utf-8")

    def truncate_after(self, step: int) -> int:
        """Drop the CSV rows with ``step >= step``; returns how many were dropped.

        Use it when resuming from a checkpoint taken at ``step``: the rows the killed run logged
        after that checkpoint are logged again by the resumed run.
        """
        self._check_open()
        self._file.flush()
        rows = self._read_rows()
        kept = [r for r in rows if not _row_step(r) >= step]
        if len(kept) != len(rows):
            self._rewrite_csv(kept)
        return len(rows) - len(kept)

    # ------------------------------------------------------------------ wandb

    def _init_wandb(self, project, run_name, wandb_settings, wandb_kwargs) -> None:
        os.environ.setdefault("WANDB_SILENT", "true")
        import wandb

        id_file = self.run_dir / _WANDB_ID_FILE
        run_id = None
        if self.resume:
            if id_file.exists():
                run_id = id_file.read_text(encoding="utf-8").strip() or None
            if run_id is None:
                warnings.warn(
                    f"resume=True but no W&B run id in {id_file}; starting a new W&B run",
                    stacklevel=3,
                )
        if run_id is None:
            run_id = secrets.token_hex(4)
            _atomic_write_text(id_file, run_id + "\n")
        self.wandb_id = run_id

        settings = {"silent": True, "console": "off"}
        settings.update(wandb_settings or {})
        kwargs = dict(
            project=project,
            name=run_name or self.run_dir.resolve().name,
            dir=str(self.run_dir),
            mode=self.wandb_mode,
            id=run_id,
            resume="allow" if self.resume else None,
            config=self.config,
            settings=wandb.Settings(**settings),
        )
        kwargs.update(wandb_kwargs or {})
        run = wandb.init(**kwargs)
        run.define_metric(_STEP)
        run.define_metric("*", step_metric=_STEP)
        self.wandb_run = run

    @property
    def wandb_dir(self) -> Path | None:
        """The directory of this W&B run (``run_dir/wandb/offline-run-...`` when offline)."""
        if self.wandb_run is None:
            return None
        return Path(self.wandb_run.dir).parent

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
        self._writer().writerow({_STEP: step, **{k: _format(v) for k, v in values.items()}})
        self._file.flush()
        if self.wandb_run is not None:
            self.wandb_run.log({**values, _STEP: step})

    def log_video(
        self, frames: np.ndarray, step: int, fps: int = 25, key: str = "eval/video"
    ) -> Path | None:
        """Save ``frames`` ([T, H, W, 3] uint8) as ``run_dir/videos/<key>_<step>.gif``, log it.

        The GIF is written with Pillow (no moviepy/imageio needed) and then logged to W&B from
        that file. Any failure becomes a warning and returns ``None``: a video never stops a
        training run.
        """
        self._check_open()
        try:
            path = self._write_gif(frames, int(step), fps, key)
        except Exception as e:  # never crash a run over a video
            warnings.warn(f"could not write video {key!r} at step {step}: {e!r}", stacklevel=2)
            return None
        if self.wandb_run is not None:
            try:
                import wandb

                self.wandb_run.log({key: wandb.Video(str(path)), _STEP: int(step)})
            except Exception as e:
                warnings.warn(f"could not log video {path} to W&B: {e!r}", stacklevel=2)
        return path

    def _write_gif(self, frames: Any, step: int, fps: int, key: str) -> Path:
        video_dir = self.run_dir / "videos"
        video_dir.mkdir(exist_ok=True)
        path = video_dir / f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', key)}_{step:09d}.gif"
        return write_gif(frames, path, fps)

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
            run, self.wandb_run = self.wandb_run, None
            if run is not None:
                run.finish(exit_code=exit_code)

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
    [0, 255]) as a looping GIF with Pillow. Returns the path."""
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
    path = Path(path)
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=max(1, round(1000 / max(fps, 1))),
        loop=0,
    )
    return path
