"""One collection per dataset folder (a second one is refused naming the holder's PID), and a
full disk stops a collection with a named ENOSPC before it writes, finished trajectories kept
(issue 25, 3-4)."""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import subprocess
import sys
from collections import namedtuple

import pytest

from embodyrl import io
from embodyrl.data import Collection
from embodyrl.data.dataset import CARD, PROGRESS
from tests.data.conftest import ROOT, tiny_config
from tests.data.test_collect_resume import _assert_same_rows, _finished
from tests.data.test_dataset import _random_rows, _storage

TINY_ENV = {"episode_length": 10}
HOLD = (
    "import sys, time\n"
    "from embodyrl.locks import FolderLock\n"
    "FolderLock(sys.argv[1], 'dataset folder').acquire()\n"
    "print('held', flush=True)\n"
    "time.sleep(120)\n"
)


@pytest.fixture
def holder(tmp_path):
    """A child process holding the lock of ``tmp_path / "held"``."""
    folder = tmp_path / "held"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(folder)], cwd=ROOT, env=env, stdout=subprocess.PIPE
    )
    assert proc.stdout.readline().strip() == b"held"
    yield folder, proc
    proc.kill()
    proc.wait()


def test_a_second_collection_into_a_held_folder_is_refused_naming_the_holder(holder):
    from embodyrl.locks import FolderLockedError

    folder, proc = holder
    held = (
        rf"^dataset folder {re.escape(str(folder))} is in use by another process \(PID {proc.pid},"
    )
    with pytest.raises(FolderLockedError, match=held):
        Collection(tiny_config(folder, env=TINY_ENV)).run()
    assert not (folder / CARD).exists() and not (folder / "train").exists()  # nothing written


def test_the_lock_goes_with_its_process(tmp_path):
    from embodyrl.locks import FolderLock, FolderLockedError

    held = FolderLock(tmp_path, "run folder").acquire()
    with pytest.raises(FolderLockedError, match=rf"PID {os.getpid()}"):
        FolderLock(tmp_path, "run folder").acquire()
    held.release()
    FolderLock(tmp_path).acquire().release()  # released: free again


Usage = namedtuple("Usage", "total used free")


def test_a_full_disk_stops_before_the_chunk_and_a_rerun_completes(
    tmp_path, tiny_dataset, monkeypatch
):
    root = tmp_path / "full"
    real = shutil.disk_usage
    calls = []

    def disk_full_after_the_first_chunk(path):
        calls.append(path)
        total, used, free = real(path)
        return Usage(total, used, free if len(calls) <= 3 else 1000)  # 3: reserve, chunk 1

    monkeypatch.setattr(io.shutil, "disk_usage", disk_full_after_the_first_chunk)
    with pytest.raises(OSError, match=rf"no space left for a chunk in {re.escape(str(root))}") as e:
        Collection(tiny_config(root, env=TINY_ENV)).run()
    assert e.value.errno == errno.ENOSPC
    assert _finished(root) == [0, 1, 2, 3, 4]  # the finished chunk is kept
    card = (root / CARD).read_text()
    with pytest.raises(
        OSError, match=rf"no space left for a chunk in {re.escape(str(root))}"
    ):  # still full
        Collection(tiny_config(root, env=TINY_ENV)).run()
    assert (root / CARD).read_text() == card and _finished(root) == [0, 1, 2, 3, 4]
    monkeypatch.setattr(io.shutil, "disk_usage", real)
    Collection(tiny_config(root, env=TINY_ENV)).run()
    assert _finished(root) == list(range(10))
    _assert_same_rows(root, tiny_dataset)


def test_a_disk_that_cannot_reserve_the_rows_fails_before_writing(tmp_path, monkeypatch):
    storage = _storage(tmp_path, 3, 4)
    storage.write([0], _random_rows(1, 4))

    def no_space(fd, offset, length):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "posix_fallocate", no_space)
    before = (tmp_path / "train" / "features.memmap").read_bytes()
    with pytest.raises(
        OSError, match=rf"could not reserve .* in {re.escape(str(tmp_path / 'train'))}"
    ) as e:
        storage.write([2], _random_rows(1, 4, seed=1))
    assert e.value.errno == errno.ENOSPC
    assert (tmp_path / "train" / "features.memmap").read_bytes() == before
    assert json.loads((tmp_path / PROGRESS).read_text())["finished"] == [0]
