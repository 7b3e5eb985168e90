"""Checkpoints that survive a kill mid-save, a rolling checkpoint directory, and RNG capture.

``save_checkpoint`` writes to a temporary file in the target directory, fsyncs it and moves it
into place with ``os.replace``: a reader sees either the old file or the new one, never half a
file. ``CheckpointManager`` keeps ``ckpt_{iteration:06d}.pt`` files plus ``latest.pt``.
``rng_state``/``set_rng_state`` capture torch (CPU and CUDA), NumPy's global and Python's
``random`` generators in a form that ``torch.load(weights_only=True)`` accepts.
"""

from __future__ import annotations

import os
import random
import re
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = [
    "CheckpointManager",
    "load_checkpoint",
    "rng_state",
    "save_checkpoint",
    "set_rng_state",
]

_CKPT_RE = re.compile(r"^ckpt_(\d+)\.pt$")
LATEST = "latest.pt"


def _fsync_dir(path: Path) -> None:
    """Persist a rename on POSIX (best effort; directories cannot be opened on Windows)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _temp_path(path: Path) -> Path:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    return Path(tmp)


def save_checkpoint(path: str | os.PathLike, state: dict) -> Path:
    """Atomically ``torch.save`` ``state`` to ``path`` (parent directories are created).

    The data goes to a temporary file next to ``path``, is fsynced, then replaces ``path``. If
    anything fails (or the process is killed) before the replace, the previous file at ``path``
    is untouched and the temporary file is removed (on an exception) or left as a hidden
    ``.<name>.*.tmp`` file (on a kill).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_path(path)
    try:
        with tmp.open("wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)
    return path


def load_checkpoint(
    path: str | os.PathLike, map_location: Any = "cpu", *, weights_only: bool = True
) -> dict:
    """Load a checkpoint written by :func:`save_checkpoint`.

    ``weights_only=True`` (torch's safe loader) accepts tensors, containers and plain Python
    values, which covers module/optimizer ``state_dict()``s and :func:`rng_state`; pass
    ``weights_only=False`` for checkpoints holding arbitrary (trusted) objects.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    state = torch.load(path, map_location=map_location, weights_only=weights_only)
    if not isinstance(state, dict):
        raise TypeError(f"checkpoint {path} holds a {type(state).__name__}, expected a dict")
    return state


def rng_state() -> dict:
    """The states of torch (CPU, and CUDA when available), NumPy's global and ``random``."""
    np_state = np.random.get_state()
    state = {
        "torch": torch.get_rng_state(),
        "numpy": {
            "bit_generator": np_state[0],
            "key": torch.from_numpy(np_state[1].astype(np.int64)),
            "pos": int(np_state[2]),
            "has_gauss": int(np_state[3]),
            "cached_gaussian": float(np_state[4]),
        },
        "python": random.getstate(),
    }
    if torch.cuda.is_available():
        state["torch_cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict) -> None:
    """Restore the generators captured by :func:`rng_state` (missing entries are skipped)."""
    if "torch" in state:
        torch.set_rng_state(torch.as_tensor(state["torch"], dtype=torch.uint8).cpu())
    if "torch_cuda" in state:
        if torch.cuda.is_available():
            torch.cuda.set_rng_state_all([s.cpu() for s in state["torch_cuda"]])
        else:
            warnings.warn(
                "checkpoint has a CUDA RNG state but CUDA is unavailable; skipped", stacklevel=2
            )
    if "numpy" in state:
        s = state["numpy"]
        key = s["key"]
        key = key.numpy() if isinstance(key, torch.Tensor) else np.asarray(key)
        np.random.set_state(
            (
                s["bit_generator"],
                key.astype(np.uint32),
                int(s["pos"]),
                int(s["has_gauss"]),
                float(s["cached_gaussian"]),
            )
        )
    if "python" in state:
        version, internal, gauss = state["python"]
        random.setstate((int(version), tuple(int(v) for v in internal), gauss))


class CheckpointManager:
    """A directory of ``ckpt_{iteration:06d}.pt`` files plus ``latest.pt``.

    Args:
        dir: checkpoint directory; created if needed.
        keep_last: how many numbered checkpoints to keep (the oldest iterations are deleted
            first; the checkpoint just saved is never deleted). ``None`` keeps all of them.
    """

    def __init__(self, dir: str | os.PathLike, keep_last: int | None = 3) -> None:
        if keep_last is not None and keep_last < 1:
            raise ValueError(f"keep_last must be >= 1 or None, got {keep_last}")
        self.dir = Path(dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.keep_last = keep_last

    def path_for(self, iteration: int) -> Path:
        return self.dir / f"ckpt_{int(iteration):06d}.pt"

    def checkpoints(self) -> list[Path]:
        """The numbered checkpoints, oldest iteration first."""
        found = []
        for p in self.dir.iterdir():
            m = _CKPT_RE.match(p.name)
            if m and p.is_file():
                found.append((int(m.group(1)), p))
        return [p for _, p in sorted(found)]

    def save(self, state: dict, iteration: int) -> Path:
        """Save ``state`` as iteration ``iteration``, point ``latest.pt`` at it, prune."""
        path = save_checkpoint(self.path_for(iteration), state)
        self._update_latest(path)
        self._prune(keep=path)
        return path

    def _update_latest(self, path: Path) -> None:
        latest = self.dir / LATEST
        tmp = _temp_path(latest)
        try:
            tmp.unlink()
            try:
                os.link(path, tmp)  # a second name for the same bytes: no copy
            except OSError:
                shutil.copyfile(path, tmp)
                with tmp.open("rb+") as f:
                    os.fsync(f.fileno())
            os.replace(tmp, latest)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(self.dir)

    def _prune(self, keep: Path) -> None:
        if self.keep_last is None:
            return
        ckpts = self.checkpoints()
        for p in ckpts[: max(0, len(ckpts) - self.keep_last)]:
            if p != keep:
                p.unlink(missing_ok=True)

    def latest(self) -> Path | None:
        """``latest.pt`` if present, else the highest-iteration checkpoint, else ``None``."""
        latest = self.dir / LATEST
        if latest.is_file():
            return latest
        ckpts = self.checkpoints()
        return ckpts[-1] if ckpts else None

    def load_latest(self, map_location: Any = "cpu", *, weights_only: bool = True) -> dict | None:
        """Load :meth:`latest`, or return ``None`` when there is no checkpoint yet."""
        path = self.latest()
        if path is None:
            return None
        return load_checkpoint(path, map_location, weights_only=weights_only)
