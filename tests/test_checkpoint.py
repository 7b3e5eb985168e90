import random

import numpy as np
import pytest
import torch

from embodyrl import checkpoint as ckpt_mod
from embodyrl.checkpoint import (
    CheckpointManager,
    load_checkpoint,
    rng_state,
    save_checkpoint,
    set_rng_state,
)


def test_save_load_roundtrip(tmp_path):
    model = torch.nn.Linear(3, 2)
    path = save_checkpoint(tmp_path / "sub" / "c.pt", {"model": model.state_dict(), "it": 5})
    state = load_checkpoint(path)
    assert state["it"] == 5
    torch.testing.assert_close(state["model"]["weight"], model.weight.detach())


def test_load_missing_names_path(tmp_path):
    missing = tmp_path / "nope.pt"
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        load_checkpoint(missing)


def test_failed_save_keeps_old_checkpoint(tmp_path, monkeypatch):
    path = save_checkpoint(tmp_path / "c.pt", {"it": 1})

    def broken_save(obj, f, *args, **kwargs):
        f.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(ckpt_mod.torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        save_checkpoint(path, {"it": 2})
    monkeypatch.undo()
    assert load_checkpoint(path) == {"it": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]  # no temp file left behind


def test_manager_prunes_and_tracks_latest(tmp_path):
    manager = CheckpointManager(tmp_path, keep_last=2)
    assert manager.latest() is None and manager.load_latest() is None
    for it in (1, 2, 3, 4):
        saved = manager.save({"it": it}, iteration=it)
        assert saved.name == f"ckpt_{it:06d}.pt"
    assert [p.name for p in manager.checkpoints()] == ["ckpt_000003.pt", "ckpt_000004.pt"]
    assert manager.latest() == tmp_path / "latest.pt"
    assert load_checkpoint(manager.latest())["it"] == 4
    assert manager.load_latest()["it"] == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "ckpt_000003.pt",
        "ckpt_000004.pt",
        "latest.pt",
    ]
    with pytest.raises(ValueError):
        CheckpointManager(tmp_path, keep_last=0)


def test_rng_roundtrip_through_checkpoint(tmp_path):
    torch.manual_seed(0)
    np.random.seed(0)
    random.seed(0)
    np.random.normal()  # leaves a cached gaussian in NumPy's legacy state
    save_checkpoint(tmp_path / "rng.pt", {"rng": rng_state()})

    def draw():
        return torch.rand(4), np.random.rand(4), np.random.normal(), random.random()

    first = draw()
    set_rng_state(load_checkpoint(tmp_path / "rng.pt")["rng"])  # weights_only load
    second = draw()
    torch.testing.assert_close(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert first[2:] == second[2:]
