"""The on-disk dataset: round trip, train/val disjoint by trajectory, windows cut at sampling
time equal the online HistoryWindow, labels are the truth, errors name the problem."""

import json
import shutil

import pytest
import torch
from tensordict import TensorDict

from embodyrl.adaptation import FEATURE_NAMES, HistoryWindow
from embodyrl.data.dataset import (
    CARD,
    STORED_COLUMNS,
    DatasetStorage,
    EmbodimentDataset,
    row_shapes,
    write_json,
)
from embodyrl.envs.description import ADAPTABLE_COLUMNS, ESTIMABLE_COLUMNS, KP_SCALE
from embodyrl.io import file_sha256
from embodyrl.keys import HISTORY, HISTORY_MASK
from embodyrl.robots.go2 import constants as go2
from embodyrl.tasks.factory import make_env
from tests.data.conftest import POLICY


def _storage(root, trajs, steps, latent_dim=3, columns=STORED_COLUMNS):
    """Storage with a minimal card (``columns=None``: a card from before the gains)."""
    split = {"train": [k for k in range(trajs) if k != 1], "val": [1]}
    card = {"steps_per_trajectory": steps, "split": split}
    if columns is not None:
        card["joint_param_columns"] = list(columns)
    write_json(root / CARD, card)
    return DatasetStorage(root, split, steps, 12, latent_dim)


def _random_rows(trajs, steps, latent_dim=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    rows = {}
    for key, (shape, dtype) in row_shapes(12, latent_dim).items():
        if dtype == torch.int64:
            rows[key] = torch.randint(0, 5, (trajs, steps, *shape), generator=g)
        else:
            rows[key] = torch.randn(trajs, steps, *shape, generator=g)
    return TensorDict(rows, batch_size=[trajs, steps])


def test_round_trip_same_values_and_splits_disjoint_by_trajectory(tmp_path):
    storage = _storage(tmp_path, 3, 6)
    rows = _random_rows(3, 6)
    storage.write([0, 1, 2], rows)
    train, val = EmbodimentDataset(tmp_path, "train"), EmbodimentDataset(tmp_path, "val")
    assert (len(train), len(val)) == (12, 6)
    for name in ("features", "joint_params", "joint_latent", "step_count"):
        assert torch.equal(train.data[name][:6], rows[0][name])
        assert torch.equal(train.data[name][6:], rows[2][name])
        assert torch.equal(val.data[name][:], rows[1][name])


def test_unfinished_trajectories_are_not_served(tmp_path):
    storage = _storage(tmp_path, 3, 4)
    storage.write([2], _random_rows(1, 4))
    assert len(EmbodimentDataset(tmp_path, "train")) == 4
    with pytest.raises(ValueError, match="split 'val' has no finished trajectories"):
        EmbodimentDataset(tmp_path, "val")


def test_windows_cut_at_sampling_time_equal_the_online_window(tmp_path):
    window, steps = 5, 16
    env = make_env(3, 0, {"episode_length": 6}, nthread=1)
    env.append_transform(HistoryWindow(window))
    ro = env.rollout(steps, break_when_any_done=False)
    rows = _random_rows(3, steps)
    rows["features"] = ro[HISTORY][..., -1, :]
    rows["step_count"] = ro["step_count"][..., 0]
    _storage(tmp_path, 3, steps).write([0, 1, 2], rows)
    train = EmbodimentDataset(tmp_path, "train")
    cut = train.windows(torch.arange(len(train)), window)
    online = torch.cat([ro[0], ro[2]])  # train holds trajectories 0 and 2, in order
    assert torch.equal(cut[HISTORY_MASK], online[HISTORY_MASK])
    assert torch.equal(cut[HISTORY], online[HISTORY])
    assert bool((~online[HISTORY_MASK][:, 0]).any())  # some windows cross an episode start


def test_collected_card_and_truth_labels(tiny_dataset):
    card = json.loads((tiny_dataset / CARD).read_text())
    assert card["base_policy"]["sha256"] == file_sha256(POLICY)
    assert card["counts"]["trajectories_finished"] == 10 and card["counts"]["train"]["steps"] == 192
    assert card["commits"] and card["grid"]["joint_limit_scales"][0] == 0.0
    assert card["features"] == {"names": list(FEATURE_NAMES), "action_scale": 0.3,
                                "joint_pos_scale": 1.0}  # fmt: skip
    assert set(card["split"]["train"]).isdisjoint(card["split"]["val"])
    train = EmbodimentDataset(tiny_dataset, "train")
    # trajectory 0: front-left leg locked (scale 0): range min = max = nominal on its joints
    first = train.data[:24]
    assert torch.all(first["traj"] == 0) and torch.all(first["joint_limit_scale"][:, 0] == 0)
    assert card["joint_param_columns"] == list(ESTIMABLE_COLUMNS)
    col = {name: i for i, name in enumerate(card["joint_param_columns"])}
    params = first["joint_params"][:, :3]
    torch.testing.assert_close(params[..., col["range_min"]], params[..., col["nominal"]])
    torch.testing.assert_close(params[..., col["range_max"]], params[..., col["nominal"]])
    assert torch.all(first["trunk_mass_offset"] == -3.0)
    free = first["joint_params"][:, 3:]  # other legs intact: a real range
    assert torch.all(free[..., col["range_max"]] - free[..., col["range_min"]] > 0.1)
    # the PD gains are stored in description units, drawn per joint around the Go2's own
    kp = first["joint_params"][..., col["kp"]] * KP_SCALE
    assert torch.all((kp > 0.5 * go2.KP - 1e-4) & (kp < 1.5 * go2.KP + 1e-4))
    assert kp[0].std() > 0  # the joints draw their own values
    assert bool((first["step_count"] == 0).sum() >= 3)  # fell or truncated: episodes restart


def test_bad_paths_and_splits_are_named(tmp_path, tiny_dataset):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        EmbodimentDataset(tmp_path / "missing")
    with pytest.raises(FileNotFoundError, match="not a dataset"):
        EmbodimentDataset(tmp_path)
    with pytest.raises(ValueError, match="unknown split 'test'"):
        EmbodimentDataset(tiny_dataset, "test")
    storage = _storage(tmp_path, 3, 4)
    with pytest.raises(ValueError, match=r"rows have batch \(2, 5\), expected \(2, 4\)"):
        storage.write([0, 2], _random_rows(2, 5))
    with pytest.raises(ValueError, match="holds 8 rows, the config needs 10"):
        DatasetStorage(tmp_path, {"train": [0, 2], "val": [1]}, 5, 12, 3)


def test_select_columns_serves_the_named_columns_in_order(tmp_path):
    storage = _storage(tmp_path, 3, 4)
    rows = _random_rows(3, 4)
    storage.write([0, 1, 2], rows)
    train = EmbodimentDataset(tmp_path, "train")
    train.select_columns(["kd", "nominal"])
    got = train.windows(torch.arange(4), 1)["joint_params"]
    stored = rows[0]["joint_params"]
    order = list(ESTIMABLE_COLUMNS)
    torch.testing.assert_close(got[..., 0], stored[..., order.index("kd")])
    torch.testing.assert_close(got[..., 1], stored[..., order.index("nominal")])
    with pytest.raises(ValueError, match=r"\['speed'\] unknown"):
        train.select_columns(["speed"])


def test_a_dataset_without_the_gains_refuses_to_serve_them(tmp_path):
    storage = _storage(tmp_path, 3, 4, columns=None)  # an older dataset's card
    storage.write([0, 1, 2], _random_rows(3, 4))
    for split in ("train", "val"):  # ... whose rows hold the paper's four columns only
        td = TensorDict.load_memmap(tmp_path / split).to_tensordict()
        td.set("joint_params", td.get("joint_params")[..., :4].clone())
        shutil.rmtree(tmp_path / split)
        td.memmap(tmp_path / split)
    train = EmbodimentDataset(tmp_path, "train", verify=False)  # rewritten after collection
    assert train.stored_columns == tuple(ADAPTABLE_COLUMNS)
    with pytest.raises(ValueError, match=r"not \['kp'\]: collect it again"):
        train.select_columns(["nominal", "kp"])


def test_a_card_that_misnames_the_stored_columns_is_refused(tmp_path):
    rows = _random_rows(3, 4)  # six columns, the card names four
    _storage(tmp_path, 3, 4, columns=ADAPTABLE_COLUMNS).write([0, 1, 2], rows)
    with pytest.raises(ValueError, match="joint_params has 6 columns but its card names 4"):
        EmbodimentDataset(tmp_path, "train")
