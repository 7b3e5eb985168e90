"""policy=adaptive: the adaptive policy acts (its window length from the adapter), on the
states stored, and the rows are still labelled with the truth."""

import json

import pytest
import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from embodyrl.checkpoint import save_checkpoint
from embodyrl.data import Collection, EmbodimentDataset
from embodyrl.data.dataset import FEATURES
from embodyrl.data.grid import CollectionGrid
from embodyrl.envs.description import MASS_SCALE
from embodyrl.io import file_sha256
from embodyrl.keys import ACTION, HISTORY
from embodyrl.modules.adapters import AdapterConfig, adapter_state, make_adapter
from embodyrl.modules.adaptive_policy import load_adaptive_policy
from embodyrl.modules.loading import load_policy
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


class Recorder(TensorDictModuleBase):
    """Passes every call through to ``actor`` and keeps (input, action) of each."""

    def __init__(self, actor):
        super().__init__()
        self.actor, self.in_keys, self.out_keys = actor, actor.in_keys, actor.out_keys
        self.calls = []

    def forward(self, td):
        seen = td.clone()
        out = self.actor(td)
        self.calls.append((seen, out[ACTION].clone()))
        return out


def test_the_adapter_acts_on_the_rows_it_collects(tmp_path):
    """Each step's action is the adaptive policy's on the very state stored in that row
    (its newest history frame), and not what the oracle would have done there."""
    torch.manual_seed(0)
    adapter = make_adapter(AdapterConfig(window=4, embed_dim=16, joint_layers=1, heads=2))
    path = tmp_path / "adapter.pt"
    save_checkpoint(
        path, {**adapter_state(adapter), "base_policy": {"sha256": file_sha256(POLICY)}}
    )
    cfg = tiny_config(tmp_path / "d", trajectories=3, steps=6, num_envs=3, batch_steps=6,
                      policy="adaptive", adapter=str(path))  # fmt: skip
    collection = Collection(cfg)
    recorder = Recorder(collection.actor)
    collection.actor = recorder
    rows = collection.collect_chunk([0, 1, 2])
    adaptive, _ = load_adaptive_policy(POLICY, path)
    oracle, _ = load_policy(POLICY)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for seen, action in recorder.calls:
            torch.testing.assert_close(action, adaptive(seen.clone())[ACTION])
            assert (action - oracle(seen.clone())[ACTION]).abs().max() > 1e-2
    # the acting calls are those on the stored states (the collector may make one more)
    newest = [seen[HISTORY][..., -1, :] for seen, _ in recorder.calls]
    for t in range(6):
        assert any(torch.equal(rows[FEATURES][:, t], frame) for frame in newest), t
