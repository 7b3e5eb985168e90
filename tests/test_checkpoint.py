"""Checkpoints: atomic saves, the safe loader (no code runs), clear errors, rotation, RNGs."""

import errno
import os
import pickle
import random
from pathlib import Path

import numpy as np
import pytest
import torch
from torchrl.checkpoint import GlobalRNGState

from embodyrl import io as io_mod
from embodyrl.checkpoint import (
    CheckpointError,
    CheckpointManager,
    load_checkpoint,
    save_checkpoint,
)

ROOT = Path(__file__).resolve().parents[1]


class _CreatesFile:
    """Unpickling this calls ``open(path, "w")``: a crafted checkpoint that runs code."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_save_load_roundtrip(tmp_path):
    model = torch.nn.Linear(3, 2)
    path = save_checkpoint(tmp_path / "sub" / "c.pt", {"model": model.state_dict(), "it": 5})
    state = load_checkpoint(path)
    assert state["it"] == 5
    torch.testing.assert_close(state["model"]["weight"], model.weight.detach())


def test_load_missing_names_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        load_checkpoint(tmp_path / "nope.pt")


@pytest.mark.parametrize("how", ["torch_save", "raw_pickle"])
def test_a_checkpoint_that_would_run_code_is_refused_and_runs_nothing(tmp_path, how):
    victim = tmp_path / "pwned.txt"
    path = tmp_path / "evil.pt"
    payload = {"actor": {}, "config": _CreatesFile(victim)}
    if how == "torch_save":
        torch.save(payload, path)
    else:
        path.write_bytes(pickle.dumps(payload))
    with pytest.raises(CheckpointError, match=r"refusing to load checkpoint .*evil\.pt.*trusted"):
        load_checkpoint(path)
    assert not victim.exists()
    if how == "torch_save":  # the payload is real: the explicit trusted path runs it
        load_checkpoint(path, trusted=True)
        assert victim.exists()


@pytest.mark.parametrize(
    "content, words",
    [(b"", "empty"), (b"not a checkpoint at all", "corrupt"), ("truncate", "truncated or corrupt")],
)
def test_corrupt_files_give_one_clear_error_naming_the_file(tmp_path, content, words):
    path = tmp_path / "bad.pt"
    if content == "truncate":
        save_checkpoint(path, {"w": torch.randn(64, 64)})
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    else:
        path.write_bytes(content)
    with pytest.raises(CheckpointError, match=rf"bad\.pt.*{words}|{words}.*bad\.pt"):
        load_checkpoint(path)


def test_trusted_is_an_explicit_opt_in_for_pickled_objects(tmp_path):
    path = tmp_path / "old.pt"
    torch.save({"size": torch.Size([2, 3]), "note": pickle.loads(pickle.dumps(Path("x")))}, path)
    with pytest.raises(CheckpointError, match="trusted=True"):
        load_checkpoint(path)
    assert load_checkpoint(path, trusted=True)["note"] == Path("x")


def test_committed_policies_load_with_the_safe_loader():
    paths = sorted(ROOT.glob("artifacts/*/policy.pt"))
    assert len(paths) >= 2
    for path in paths:
        assert {"actor", "config", "counters"} <= set(load_checkpoint(path))


@pytest.mark.parametrize("error", [errno.ENOSPC, errno.EACCES, errno.EROFS])
def test_full_disk_or_read_only_folder_keeps_the_old_checkpoint(tmp_path, monkeypatch, error):
    path = save_checkpoint(tmp_path / "c.pt", {"it": 1})

    def fail(*args, **kwargs):
        raise OSError(error, os.strerror(error))

    monkeypatch.setattr(io_mod.tempfile, "mkstemp", fail)
    with pytest.raises(
        CheckpointError, match=rf"could not write checkpoint .*c\.pt: {os.strerror(error)}"
    ):
        save_checkpoint(path, {"it": 2})
    monkeypatch.undo()
    assert load_checkpoint(path) == {"it": 1}


def test_failed_save_keeps_old_checkpoint_and_leaves_no_temp_file(tmp_path, monkeypatch):
    path = save_checkpoint(tmp_path / "c.pt", {"it": 1})

    def half_written(obj, f, *args, **kwargs):
        f.write(b"half a checkpoint")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", half_written)
    with pytest.raises(CheckpointError, match="No space left"):
        save_checkpoint(path, {"it": 2})
    monkeypatch.undo()
    assert load_checkpoint(path) == {"it": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]


def test_manager_prunes_tracks_latest_and_clears_stale_temps(tmp_path):
    stale = tmp_path / ".ckpt_000001.pt.abc123.tmp"
    stale.write_bytes(b"")  # left by a save that was killed
    manager = CheckpointManager(tmp_path, keep_last=2)
    assert not stale.exists()
    assert manager.latest() is None and manager.load_latest() is None
    for it in (1, 2, 3, 4):
        assert manager.save({"it": it}, iteration=it).name == f"ckpt_{it:06d}.pt"
    assert [p.name for p in manager.checkpoints()] == ["ckpt_000003.pt", "ckpt_000004.pt"]
    assert manager.latest() == tmp_path / "latest.pt"
    assert manager.load_latest()["it"] == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "ckpt_000003.pt",
        "ckpt_000004.pt",
        "latest.pt",
    ]
    (tmp_path / "latest.pt").write_bytes(b"")  # a damaged latest: the newest valid one loads
    (tmp_path / "ckpt_000004.pt").write_bytes(b"garbage")
    assert manager.load_latest()["it"] == 3
    with pytest.raises(ValueError, match="keep_last must be >= 1 or None, got 0"):
        CheckpointManager(tmp_path, keep_last=0)


def test_rng_roundtrip_through_a_safe_checkpoint(tmp_path):
    torch.manual_seed(0)
    np.random.seed(0)
    random.seed(0)
    np.random.normal()  # leaves a cached gaussian in NumPy's legacy state
    save_checkpoint(tmp_path / "rng.pt", {"rng": GlobalRNGState().state_dict()})

    def draw():
        return torch.rand(4), np.random.rand(4), np.random.normal(), random.random()

    first = draw()
    GlobalRNGState().load_state_dict(load_checkpoint(tmp_path / "rng.pt")["rng"])
    second = draw()
    torch.testing.assert_close(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert first[2:] == second[2:]


def test_keep_every_keeps_milestones_for_good_beside_the_last_few(tmp_path):
    manager = CheckpointManager(tmp_path, keep_last=2, keep_every=40)
    for it in range(0, 101, 10):
        manager.save({"it": it}, it)
    kept = [int(p.stem.split("_")[1]) for p in manager.checkpoints()]
    assert kept == [0, 40, 80, 90, 100]
    with pytest.raises(ValueError, match="keep_every must be >= 1"):
        CheckpointManager(tmp_path, keep_every=0)


def _flip_a_byte_of(path, tensor: torch.Tensor) -> None:
    """Flip one byte inside ``tensor``'s stored bytes (the zip record stays readable)."""
    data = bytearray(path.read_bytes())
    at = data.find(tensor.numpy().tobytes())
    assert at >= 0
    data[at + 101] ^= 0x01
    path.write_bytes(bytes(data))


def test_flipped_bytes_that_still_load_are_refused_naming_both_hashes(tmp_path):
    weights = torch.arange(1000, dtype=torch.float32) + 0.5
    path = save_checkpoint(tmp_path / "w.pt", {"weights": weights, "step": 3})
    assert set(load_checkpoint(path)) == {"weights", "step"}  # the digest is not an entry
    _flip_a_byte_of(path, weights)
    with pytest.raises(CheckpointError, match=r"w\.pt is corrupt: its content has sha256 \w{64}"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError, match=r"but \w{64} was recorded when it was saved"):
        load_checkpoint(path)
    changed = load_checkpoint(path, verify=False)["weights"]  # on request, as it is
    assert int((changed != weights).sum()) == 1


def test_a_file_hash_recorded_elsewhere_is_verified_naming_both(tmp_path):
    from embodyrl.io import file_sha256, verify_sha256

    path = save_checkpoint(tmp_path / "m.pt", {"x": torch.ones(3)})
    good = file_sha256(path)
    assert verify_sha256(path, good, what="model m") == good
    path.write_bytes(path.read_bytes() + b"\0")
    with pytest.raises(ValueError, match=rf"model m: .*m\.pt has sha256 \w{{64}}, but {good}"):
        verify_sha256(path, good, what="model m")
    with pytest.raises(FileNotFoundError, match="model m"):
        verify_sha256(tmp_path / "missing.pt", good, what="model m")


def test_bad_input_ends_an_entry_point_on_one_error_line_unless_hydra_full_error(monkeypatch):
    from embodyrl.checkpoint import exit_on_bad_input

    @exit_on_bad_input
    def main(error):
        raise error

    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    for error in (ValueError("trials=0 is not allowed"), FileNotFoundError("x.pt: no such file"),
                  CheckpointError("x.pt is empty")):  # fmt: skip
        with pytest.raises(SystemExit) as e:
            main(error)
        assert str(e.value) == f"error: {error}"
    with pytest.raises(RuntimeError, match="a bug"):  # not bad input: the traceback stays
        main(RuntimeError("a bug"))
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    with pytest.raises(ValueError, match="trials=0"):
        main(ValueError("trials=0 is not allowed"))
