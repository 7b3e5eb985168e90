"""Crash-safe file writes (the one temp-file + fsync + replace helper of the project) and
the file digest that checkpoints and datasets name their inputs by.

A reader (or a resumed run) sees either the old file or the new one, never half a file. A
process killed mid-write leaves a hidden ``.<name>.*.tmp`` next to the target;
:func:`remove_stale_temps` clears those when a run starts again.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

__all__ = ["atomic_write", "file_md5", "file_sha256", "remove_stale_temps"]

TEMP_SUFFIX = ".tmp"


def _fsync_dir(path: Path) -> None:
    """Persist a rename on POSIX (best effort: some systems cannot open directories)."""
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


def atomic_write(path: str | os.PathLike, data: bytes | str | Callable[[BinaryIO], None]) -> Path:
    """Write ``data`` to ``path`` atomically and return ``path``.

    ``data`` is bytes, text (UTF-8) or a function that writes into the open binary file (e.g.
    ``lambda f: torch.save(state, f)``). The bytes go to a temporary file in the same
    directory, are fsynced, then replace ``path``; on any error the temporary file is removed
    and ``path`` keeps its previous content.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMP_SUFFIX)
    try:
        with os.fdopen(fd, "wb") as f:
            if callable(data):
                data(f)
            else:
                f.write(data.encode("utf-8") if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)
    return path


def remove_stale_temps(directory: str | os.PathLike) -> list[Path]:
    """Delete the temporary files that killed :func:`atomic_write` calls left in
    ``directory``; returns them. Call it only when no other process writes there."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    stale = [p for p in directory.glob(f".*{TEMP_SUFFIX}") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def _file_digest(path: str | os.PathLike, digest) -> str:
    with Path(path).open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file, read in 1 MiB blocks (checkpoints and datasets name their base
    policy and adapter by it)."""
    return _file_digest(path, hashlib.sha256())


def file_md5(path: str | os.PathLike) -> str:
    """Hex MD5 of a file, read in 1 MiB blocks (evaluation protocols name the checkpoint they
    ran by it)."""
    return _file_digest(path, hashlib.md5())
