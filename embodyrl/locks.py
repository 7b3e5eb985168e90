"""One writer per folder: an exclusive ``fcntl.flock`` on ``<folder>/.lock`` naming its holder.

A collection holds its dataset folder and a training its run folder for as long as it writes
there; a second process that tries the same folder gets a :class:`FolderLockedError` naming
the holder's PID at once (before it reads or writes anything). The lock goes with the
process: a killed holder releases it (the kernel drops the ``flock``), so a rerun after a kill
or a crash never needs a manual unlock.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

__all__ = ["LOCK_FILE", "FolderLock", "FolderLockedError"]

LOCK_FILE = ".lock"


class FolderLockedError(RuntimeError):
    """Another process holds the folder."""


class FolderLock:
    """``with FolderLock(folder, "dataset"):`` (or ``acquire()`` / ``release()``)."""

    def __init__(self, folder: str | os.PathLike, what: str = "folder") -> None:
        self.folder = Path(folder)
        self.what = what
        self._fd: int | None = None

    @property
    def path(self) -> Path:
        return self.folder / LOCK_FILE

    def acquire(self) -> FolderLock:
        """Take the lock (the folder is created); raise :class:`FolderLockedError` if held."""
        if self._fd is not None:
            return self
        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise FolderLockedError(
                f"{self.what} {self.folder} is in use by another process (PID {holder}, "
                f"holding {self.path}): wait for it to end, stop it, or pick another folder"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)  # closing drops the flock

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
