"""A dataset folder cannot run code, and damaged data is never trained on: pickles refused,
every memmap checked against its metadata (read-only, never resized), each trajectory against
its recorded sha256, non-finite values refused, JSON errors naming the file (issue 25, 1-2)."""

from __future__ import annotations

import json
import os
import re
import shutil

import pytest
import torch
from tensordict import TensorDict

from embodyrl.data import Collection, EmbodimentDataset
from embodyrl.data.dataset import CARD, PROGRESS, DatasetStorage
from tests.data.conftest import tiny_config
from tests.data.test_dataset import _random_rows, _storage

ROWS_PER_TRAJ = 24  # tiny_config's steps


class RunsCode:
    """Unpickling this calls ``os.mkdir(path)``: proof that loading ran code."""

    def __init__(self, path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (os.mkdir, (self.path,))


@pytest.fixture
def copy(tiny_dataset, tmp_path):
    """A private copy of the tiny dataset to damage."""
    root = tmp_path / "copy"
    shutil.copytree(tiny_dataset, root)
    return root


def _plant_pickle(split_dir, marker) -> None:
    """A non-tensor entry whose ``other.pickle`` runs ``os.mkdir(marker)`` when unpickled, as
    tensordict's own ``memmap`` writes one, listed in the split's ``meta.json``."""
    td = TensorDict({}, batch_size=[])
    td.set_non_tensor("note", RunsCode(marker))
    staging = split_dir.parent / "staging"
    td.memmap(staging)
    shutil.move(str(staging / "note"), str(split_dir / "note"))
    meta = json.loads((split_dir / "meta.json").read_text())
    meta["note"] = json.loads((staging / "meta.json").read_text())["note"]
    (split_dir / "meta.json").write_text(json.dumps(meta))


def test_a_pickle_in_the_folder_is_refused_before_anything_runs(copy, tmp_path):
    marker = tmp_path / "code_ran"
    _plant_pickle(copy / "train", marker)
    with pytest.raises(ValueError, match=r"holds pickle files .*other\.pickle"):
        EmbodimentDataset(copy, "train")
    with pytest.raises(ValueError, match="pickle"):  # a collection rerun into the folder
        Collection(tiny_config(copy, env={"episode_length": 10})).run()
    assert not marker.exists()  # nothing was unpickled


def test_a_truncated_or_emptied_memmap_is_refused_and_left_as_it_is(copy):
    features = copy / "train" / "features.memmap"
    size = features.stat().st_size
    with features.open("r+b") as f:
        f.truncate(size // 2)
    with pytest.raises(ValueError, match=rf"features\.memmap holds {size // 2} bytes, expected"):
        EmbodimentDataset(copy, "train")
    assert features.stat().st_size == size // 2  # not zero-filled back, not rewritten
    (copy / "val" / "joint_params.memmap").write_bytes(b"")
    with pytest.raises(ValueError, match=r"joint_params\.memmap holds 0 bytes, expected"):
        EmbodimentDataset(copy, "val")


def test_a_missing_memmap_names_the_file(copy):
    (copy / "train" / "joint_latent.memmap").unlink()
    with pytest.raises(ValueError, match=r"train/joint_latent\.memmap is missing"):
        EmbodimentDataset(copy, "train")


def test_metadata_that_disagrees_with_the_rows_names_file_and_expectation(copy):
    meta_path = copy / "train" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["features"]["dtype"] = "torch.float64"
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"features\.memmap: dtype 'torch\.float64'.*float32"):
        EmbodimentDataset(copy, "train")


def test_flipped_bytes_are_found_by_the_recorded_sha256(copy):
    card = json.loads((copy / CARD).read_text())
    progress = json.loads((copy / PROGRESS).read_text())
    assert card["data_sha256"] and len(progress["sha256"]) == 10  # one per trajectory
    path = copy / "train" / "features.memmap"
    data = bytearray(path.read_bytes())
    data[ROWS_PER_TRAJ * 12 * 8 * 4 + 5] ^= 0x10  # a byte of the train split's 2nd trajectory
    path.write_bytes(bytes(data))
    second = card["split"]["train"][1]
    recorded = progress["sha256"][str(second)]
    with pytest.raises(ValueError, match=rf"trajectory {second} \(train\) has sha256 \w{{64}}, "):
        EmbodimentDataset(copy, "train")
    with pytest.raises(ValueError, match=recorded):  # both hashes named
        EmbodimentDataset(copy, "train")
    assert len(EmbodimentDataset(copy, "train", verify=False)) > 0  # skipped on request


def test_non_finite_values_are_refused_naming_dataset_key_and_trajectory(copy):
    path = copy / "val" / "joint_params.memmap"
    values = torch.from_file(str(path), shared=False, size=path.stat().st_size // 4)
    values[3] = float("nan")
    path.write_bytes(values.numpy().tobytes())
    first_val = json.loads((copy / CARD).read_text())["split"]["val"][0]
    with pytest.raises(
        ValueError, match=rf"{re.escape(str(copy))}: joint_params of trajectory {first_val} \(val"
    ):
        EmbodimentDataset(copy, "val", verify=False)


def test_non_finite_rows_are_refused_at_collection_and_not_recorded(tmp_path):
    storage = _storage(tmp_path, 3, 4)
    rows = _random_rows(3, 4)
    rows["features"][2, 1, 0, 0] = float("inf")
    with pytest.raises(ValueError, match=r"features of trajectory 2 \(train\) holds 1 NaN or inf"):
        storage.write([0, 1, 2], rows)
    assert storage.finished() == []


@pytest.mark.parametrize("name", [CARD, PROGRESS, "train/meta.json"])
def test_corrupt_json_names_the_file(copy, name):
    (copy / name).write_text('{"finished": [0, 1,')
    with pytest.raises(ValueError, match=rf"{re.escape(str(copy / name))} is not valid JSON"):
        EmbodimentDataset(copy, "train")


def test_the_writer_checks_the_files_too(tmp_path):
    storage = _storage(tmp_path, 3, 4)
    storage.write([0], _random_rows(1, 4))
    with (tmp_path / "train" / "features.memmap").open("r+b") as f:
        f.truncate(10)
    split = {"train": [0, 2], "val": [1]}
    with pytest.raises(ValueError, match=r"features\.memmap holds 10 bytes"):
        DatasetStorage(tmp_path, split, 4, 12, 3)
