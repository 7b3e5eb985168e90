"""Crash-safe file writes (the one temp-file + fsync + replace helper of the project), the
file digest that checkpoints and datasets name their inputs by (and its check), JSON files
whose errors name the file, and a free-space check before large writes.

A reader (or a resumed run) sees either the old file or the new one, never half a file. A
process killed mid-write leaves a hidden ``.<name>.*.tmp`` next to the target;
:func:`remove_stale_temps` clears those when a run starts again.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

__all__ = [
    "atomic_write",
    "check_free_space",
    "file_md5",
    "fsync_file",
    "file_sha256",
    "read_json",
    "remove_stale_temps",
    "verify_sha256",
    "write_json",
]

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


def fsync_file(path: str | os.PathLike) -> None:
    """Flush a file's dirty pages (those written through a memory map too) to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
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


def verify_sha256(path: str | os.PathLike, expected: str, *, what: str) -> str:
    """Check that file ``path`` has sha256 ``expected`` (as a card or registry records it);
    returns the digest. A mismatch is a ``ValueError`` naming ``what``, the file and both
    hashes (the file changed since it was recorded: flipped bytes, a partial copy, another
    file)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what}: {path} not found (expected sha256 {expected})")
    actual = file_sha256(path)
    if actual != str(expected).lower():
        raise ValueError(
            f"{what}: {path} has sha256 {actual}, but {expected} was recorded for it: the file "
            "changed since (corrupt or replaced); restore it, or skip the check with verify=false"
        )
    return actual


def read_json(path: str | os.PathLike, what: str = "JSON file") -> dict:
    """The JSON object in ``path``; a missing file or a parse error names the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: {what}")
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path} is not valid JSON ({what}): {e}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{path} holds a JSON {type(value).__name__}, expected an object ({what})")
    return value


def write_json(path: str | os.PathLike, value: dict) -> None:
    """Write ``value`` atomically as sorted, indented JSON; an ``OSError`` names the file."""
    try:
        atomic_write(path, json.dumps(value, indent=2, sort_keys=True) + "\n")
    except OSError as e:
        raise OSError(e.errno, f"could not write {path}: {e.strerror or e}") from None


def check_free_space(folder: str | os.PathLike, nbytes: int, what: str) -> None:
    """Raise ``OSError(ENOSPC)`` naming ``folder`` when its disk has less than ``nbytes`` free
    (before a large write, so a full disk stops the work before it starts)."""
    free = shutil.disk_usage(folder).free
    if free < nbytes:
        raise OSError(
            errno.ENOSPC,
            f"no space left for {what} in {folder}: it needs {nbytes / 2**20:.1f} MiB, the disk "
            f"has {free / 2**20:.1f} MiB free (nothing was written; free some space and rerun)",
        )
