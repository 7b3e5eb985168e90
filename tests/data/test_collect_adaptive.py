"""policy=adaptive: the adaptive policy acts (its window length from the adapter) and the
rows are still labelled with the truth."""

import json

import pytest
import torch

from embodyrl.checkpoint import save_checkpoint
from embodyrl.data import Collection, EmbodimentDataset
from embodyrl.data.grid import CollectionGrid
from embodyrl.envs.description import MASS_SCALE
from embodyrl.io import file_sha256
from embodyrl.modules.adapters import AdapterConfig, adapter_state, make_adapter
from tests.data.conftest import POLICY, tiny_config


def test_adaptive_collection_labels_with_the_truth(tmp_path):
    adapter = make_adapter(AdapterConfig(window=7, embed_dim=16, joint_layers=1, heads=2))
    path = tmp_path / "adapter.pt"
    base = {"sha256": file_sha256(POLICY)}
    save_checkpoint(path, {**adapter_state(adapter), "base_policy": base})
    root = tmp_path / "round2"
    collection = Collection(
        tiny_config(root, trajectories=5, steps=12, policy="adaptive", adapter=str(path))
    )
    assert collection.window == 7
    card = collection.run()
    assert card["adapter"]["sha256"] == file_sha256(path)
    assert json.loads((root / "card.json").read_text())["config"]["policy"] == "adaptive"
    train = EmbodimentDataset(root, "train")
    grid = CollectionGrid()
    for i, k in enumerate(train.trajectories):
        rows = train.data[i * 12 : (i + 1) * 12]
        scale, mass, _ = grid.assignment(k)
        assert float(rows["trunk_mass_offset"].unique()) == pytest.approx(mass)
        assert float(rows["joint_limit_scale"].min()) == pytest.approx(scale)
        assert torch.allclose(rows["body_description"], torch.tensor(mass / MASS_SCALE))
