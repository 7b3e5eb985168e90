"""Checkpoints that cannot run code, survive a kill mid-save, and roll over.

:func:`save_checkpoint` writes through :func:`embodyrl.io.atomic_write` (old file or new file,
never half a file). :func:`load_checkpoint` reads with ``torch.load(weights_only=True)``:
tensors, containers and plain values load; anything a pickle would have to import (and so
could run) is refused before it runs, with a :class:`CheckpointError` that names the file.
Old checkpoints holding arbitrary objects load only through the explicit ``trusted=True``.
``CheckpointManager`` keeps ``ckpt_{iteration:06d}.pt`` files plus ``latest.pt``.

Every checkpoint carries the sha256 of its own content (``content_sha256``: every tensor's
bytes, dtype and shape and every plain value, in a fixed order; :func:`state_sha256`), and
:func:`load_checkpoint` recomputes it: flipped bytes that still unpickle are a
:class:`CheckpointError` naming both hashes (``verify=False`` skips the check). A file's own
sha256 (what cards and the model registry record) is checked by
:func:`embodyrl.io.verify_sha256`.

Not ``torchrl.checkpoint.Checkpoint``: that writes a directory (or ZIP) of components with a
JSON manifest, while runs, model cards and the committed ``artifacts/*/policy.pt`` use one
``torch.save`` dict per file. Process RNGs go through ``torchrl.checkpoint.GlobalRNGState``.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import re
import shutil
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchrl.checkpoint import CheckpointError

from embodyrl.io import atomic_write, remove_stale_temps
from embodyrl.signals import Interrupted, flush_streams, say

__all__ = [
    "BEST",
    "CHECKPOINTS",
    "LATEST",
    "CheckpointError",
    "CheckpointManager",
    "load_checkpoint",
    "run_latest",
    "save_checkpoint",
    "state_sha256",
]

_CKPT_RE = re.compile(r"^ckpt_(\d+)\.pt$")
LATEST, BEST = "latest.pt", "best.pt"  # the newest checkpoint; an adapter run's best one
CHECKPOINTS = "checkpoints"  # a PPO run's checkpoint folder, under its run folder
DIGEST = "content_sha256"


def _feed(h, obj: Any) -> None:
    """Add ``obj`` to the hash ``h`` in a canonical form (tensors by their bytes)."""
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous()
        h.update(f"T{t.dtype}{tuple(t.shape)};".encode())
        if t.numel():
            h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    elif isinstance(obj, np.ndarray):
        h.update(f"A{obj.dtype.str}{obj.shape};".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, Mapping):
        h.update(f"D{len(obj)};".encode())
        for key in sorted(obj, key=repr):
            _feed(h, key)
            _feed(h, obj[key])
    elif isinstance(obj, list | tuple):
        h.update(f"{'L' if isinstance(obj, list) else 'U'}{len(obj)};".encode())
        for item in obj:
            _feed(h, item)
    elif isinstance(obj, str):
        h.update(f"S{len(obj)};{obj}".encode())
    elif isinstance(obj, bytes | bytearray):
        h.update(f"B{len(obj)};".encode() + bytes(obj))
    elif obj is None or isinstance(obj, bool | int | float | np.generic):
        h.update(f"V{obj!r};".encode())
    else:  # other objects (trusted loads only): their type
        h.update(f"O{type(obj).__qualname__};".encode())


def state_sha256(state: Mapping[str, Any]) -> str:
    """sha256 of a checkpoint dict's content (its ``content_sha256`` entry left out)."""
    h = hashlib.sha256()
    _feed(h, {k: v for k, v in state.items() if k != DIGEST})
    return h.hexdigest()


def save_checkpoint(path: str | os.PathLike, state: dict) -> Path:
    """Atomically ``torch.save`` ``state`` with its ``content_sha256`` to ``path`` (parent
    directories are created).

    An ``OSError`` (read-only folder, full disk) becomes one :class:`CheckpointError` naming
    the file; the previous file at ``path`` is untouched.
    """
    path = Path(path)
    state = {**state, DIGEST: state_sha256(state)}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write(path, lambda f: torch.save(state, f))
    except OSError as e:
        raise CheckpointError(
            f"could not write checkpoint {path}: {e.strerror or e} "
            "(is the run folder writable and the disk not full?); the previous checkpoint "
            "is kept"
        ) from None


def load_checkpoint(
    path: str | os.PathLike,
    map_location: Any = "cpu",
    *,
    trusted: bool = False,
    verify: bool = True,
) -> dict:
    """Load a checkpoint dict safely (``torch.load(weights_only=True)``) and check its
    ``content_sha256`` (``verify=False``: skip; checkpoints from before it have none).

    ``trusted=True`` unpickles anything (it can run code): only for old checkpoints from a
    source you trust. Missing, empty, truncated or corrupt files, files whose content does not
    match their recorded sha256 and files that would need ``trusted=True`` raise one error
    that names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    if path.stat().st_size == 0:
        raise CheckpointError(f"checkpoint {path} is empty (0 bytes): not a checkpoint")
    try:
        state = torch.load(path, map_location=map_location, weights_only=not trusted)
    except pickle.UnpicklingError as e:
        if not trusted and "weights_only" in str(e).lower().replace(" ", "_"):
            raise CheckpointError(
                f"refusing to load checkpoint {path}: it holds objects that only a full unpickle "
                f"could build, which can run arbitrary code ({_first_line(e)}). Nothing was "
                "executed. If you wrote this file yourself, load it with trusted=True."
            ) from None
        raise CheckpointError(f"checkpoint {path} is corrupt: {_first_line(e)}") from None
    except (EOFError, OSError, RuntimeError, zipfile.BadZipFile, ValueError) as e:
        raise CheckpointError(
            f"checkpoint {path} is truncated or corrupt ({type(e).__name__}: {_first_line(e)})"
        ) from None
    if not isinstance(state, dict):
        raise CheckpointError(f"checkpoint {path} holds a {type(state).__name__}, expected a dict")
    recorded = state.pop(DIGEST, None)
    if verify and recorded is not None:
        actual = state_sha256(state)
        if actual != recorded:
            raise CheckpointError(
                f"checkpoint {path} is corrupt: its content has sha256 {actual}, but "
                f"{recorded} was recorded when it was saved (flipped or edited bytes); use "
                "another checkpoint, or load it anyway with verify=False"
            )
    return state


def run_latest(run_dir: str | os.PathLike) -> Path:
    """A PPO run folder's newest checkpoint: ``<run_dir>/checkpoints/latest.pt``."""
    return Path(run_dir) / CHECKPOINTS / LATEST


def exit_on_bad_input(main: Callable[..., Any]) -> Callable[..., Any]:
    """A command-line entry point whose bad input (a missing, unfinished or corrupt
    checkpoint, a bad value) ends the program on one ``error:`` line, not a traceback
    (``HYDRA_FULL_ERROR=1`` keeps the traceback, as it does for Hydra's own errors). A stage
    or variant a signal stopped after its save (:class:`~embodyrl.signals.Interrupted`) ends
    it with 128 + the signal."""

    @functools.wraps(main)
    def run(*args: Any, **kwargs: Any) -> Any:
        try:
            return main(*args, **kwargs)
        except Interrupted as stop:
            say(f"{stop}; run the same command again to continue")
            flush_streams()
            raise SystemExit(stop.exit_code) from None
        except (CheckpointError, FileNotFoundError, ValueError) as e:
            if os.environ.get("HYDRA_FULL_ERROR") == "1":
                raise
            raise SystemExit(f"error: {e}") from None

    return run


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


class CheckpointManager:
    """A directory of ``ckpt_{iteration:06d}.pt`` files plus ``latest.pt``.

    Args:
        dir: checkpoint directory; created if needed (stale temp files of killed saves in it
            are removed).
        keep_last: how many numbered checkpoints to keep (the oldest iterations are deleted
            first; the checkpoint just saved is never deleted). ``None`` keeps all of them.
        keep_every: also keep, for good, every checkpoint whose iteration is a multiple of this
            (the candidates a checkpoint selection compares; ``None``: none kept beyond
            ``keep_last``).
    """

    def __init__(
        self, dir: str | os.PathLike, keep_last: int | None = 3, keep_every: int | None = None
    ) -> None:
        if keep_last is not None and keep_last < 1:
            raise ValueError(f"keep_last must be >= 1 or None, got {keep_last}")
        if keep_every is not None and keep_every < 1:
            raise ValueError(f"keep_every must be >= 1 or None, got {keep_every}")
        self.dir = Path(dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(self.dir)
        self.keep_last = keep_last
        self.keep_every = keep_every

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
        try:
            with path.open("rb") as src:
                atomic_write(self.dir / LATEST, lambda f: shutil.copyfileobj(src, f))
        except OSError as e:
            raise CheckpointError(f"could not update {self.dir / LATEST}: {e}") from None
        self._prune(keep=path)
        return path

    def _prune(self, keep: Path) -> None:
        if self.keep_last is None:
            return
        ckpts = self.checkpoints()
        for p in ckpts[: max(0, len(ckpts) - self.keep_last)]:
            if p != keep and not self._milestone(p):
                p.unlink(missing_ok=True)

    def _milestone(self, path: Path) -> bool:
        """Whether ``path`` is kept for good (its iteration is a multiple of ``keep_every``)."""
        m = _CKPT_RE.match(path.name)
        return self.keep_every is not None and int(m.group(1)) % self.keep_every == 0

    def latest(self) -> Path | None:
        """``latest.pt`` if present, else the highest-iteration checkpoint, else ``None``."""
        latest = self.dir / LATEST
        if latest.is_file():
            return latest
        ckpts = self.checkpoints()
        return ckpts[-1] if ckpts else None

    def load_latest(self, map_location: Any = "cpu") -> dict | None:
        """The newest checkpoint that loads (``latest.pt``, then the numbered ones, newest
        first), or ``None`` when there is none."""
        candidates = [self.dir / LATEST, *reversed(self.checkpoints())]
        for path in candidates:
            if path.is_file():
                try:
                    return load_checkpoint(path, map_location)
                except CheckpointError:
                    continue
        return None
