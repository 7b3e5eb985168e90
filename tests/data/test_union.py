"""Several datasets read as one (embodyrl.data.union): windows drawn over every part, none
crossing parts, validation over all, parts of another base policy refused, and an adapter
trained and exported on a union (its card names every part)."""

import json
import shutil

import pytest
import torch
from tensordict import TensorDict

from embodyrl.data import DatasetUnion, EmbodimentDataset, open_dataset
from embodyrl.data.dataset import CARD, FEATURES
from embodyrl.modules.adapters import load_adapter
from embodyrl.reports.adapter_card import export_adapter
from embodyrl.training.adapter_sl import train_adapter
from tests.data.test_adapter_sl_training import _one_thread, cfg  # noqa: F401 (autouse)

MARK = 1000.0  # added to every feature of the copy: tells its windows apart


@pytest.fixture(scope="module")
def marked_copy(tiny_dataset, tmp_path_factory):
    """The tiny dataset copied, its features shifted by MARK (targets unchanged): edited
    after collection, so its recorded sha256 no longer matches and it opens with verify=False."""
    copy = tmp_path_factory.mktemp("union") / "copy"
    shutil.copytree(tiny_dataset, copy)
    for split in ("train", "val"):
        td = TensorDict.load_memmap(copy / split)
        td[FEATURES].copy_(td[FEATURES] + MARK)
    return copy


def test_a_union_samples_both_parts_and_no_window_crosses_them(tiny_dataset, marked_copy):
    union = open_dataset([tiny_dataset, marked_copy], "train", verify=False)  # edited copy
    one = EmbodimentDataset(tiny_dataset, "train")
    assert isinstance(union, DatasetUnion) and len(union) == 2 * len(one)
    assert union.card["counts"]["train"]["steps"] == 2 * one.card["counts"]["train"]["steps"]
    batch = union.sample(2048, 5, torch.Generator().manual_seed(0))
    assert batch.batch_size == torch.Size([2048])
    feats, mask = batch["history"], batch["history_mask"]  # [B, J, T, 8], [B, T]
    marked = (feats > MARK / 2).flatten(1).any(1)
    assert 0.4 < marked.float().mean() < 0.6  # parts of equal size, drawn uniformly
    valid = mask[:, None, :, None].expand_as(feats)
    assert (feats[marked][valid[marked]] > MARK / 2).all()  # a marked window is marked throughout
    assert (feats[~marked][valid[~marked]] < MARK / 2).all()


def test_validation_iterates_every_part(tiny_dataset, marked_copy):
    union = open_dataset([tiny_dataset, marked_copy], "val", verify=False)  # edited copy
    ends = sum(b.batch_size[0] for b in union.iterate(7, 5))
    assert ends == len(union) == 2 * len(EmbodimentDataset(tiny_dataset, "val"))
    limited = list(union.iterate(1000, 5, limit=10))
    assert sum(b.batch_size[0] for b in limited) == 10
    assert [bool((b["history"] > MARK / 2).any()) for b in limited] == [False, True]


def test_one_path_is_a_plain_dataset_and_an_empty_list_is_refused(tiny_dataset):
    assert isinstance(open_dataset(str(tiny_dataset), "train"), EmbodimentDataset)
    assert isinstance(open_dataset([tiny_dataset], "train"), EmbodimentDataset)
    with pytest.raises(ValueError, match="empty list"):
        open_dataset([], "train")


def test_a_part_from_another_base_policy_is_refused_naming_both(tiny_dataset, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(tiny_dataset, other)
    card = json.loads((other / CARD).read_text())
    card["base_policy"]["sha256"] = "0" * 64
    (other / CARD).write_text(json.dumps(card))
    with pytest.raises(ValueError, match=f"{tiny_dataset}.*{other}.*base policy"):
        open_dataset([tiny_dataset, other], "train")


def test_an_adapter_trains_on_a_union_and_its_card_names_every_part(
    tiny_dataset, marked_copy, tmp_path
):
    union_cfg = {**cfg(f"[{tiny_dataset},{marked_copy}]"), "verify": False}  # edited copy
    result = train_adapter(union_cfg, tmp_path / "run")
    assert result["stopped"] == "max_steps"
    _, state = load_adapter(tmp_path / "run" / "best.pt")
    assert state["dataset"]["path"] == [str(tiny_dataset), str(marked_copy)]
    card = export_adapter(tmp_path / "run", tmp_path / "out").read_text()
    parts = json.loads((tmp_path / "out" / "dataset_card.json").read_text())
    assert [p["config"]["out_dir"] for p in parts] == [str(tiny_dataset)] * 2  # copy's own card
    assert "DAgger union" in card
    assert f"- `{tiny_dataset}`: acting policy oracle" in card
    assert f"- `{marked_copy}`: acting policy oracle" in card
    assert "dataset grew" not in card
