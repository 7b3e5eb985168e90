"""The on-disk dataset: round trip, train/val disjoint by trajectory, windows cut at sampling
time equal the online HistoryWindow, labels are the truth, errors name the problem."""

import hashlib
import json
import shutil

import pytest
import torch
from tensordict import TensorDict

from embodyrl.adaptation import FEATURE_NAMES, HistoryWindow
from embodyrl.data.dataset import (
    CARD,
    PROGRESS,
    ROW_KEYS,
    STORED_COLUMNS,
    DatasetStorage,
    EmbodimentDataset,
    data_sha256,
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
    assert train.columns == ("kd", "nominal")
    with pytest.raises(
        ValueError, match=r"^columns=\['speed'\]: need distinct .*\['speed'\] unknown"
    ):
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


def _numbered_rows(ids, steps, step_counts):
    """Random rows of trajectories ``ids`` whose features name their place: 1000 (k + 1) + 10 t
    + joint + feature / 10 for the k-th of them, with the given ``step_count`` per trajectory."""
    trajs = len(ids)
    rows = _random_rows(trajs, steps)
    rows["traj"] = torch.tensor(ids)[:, None].expand(trajs, steps).clone()
    k, t, j, f = torch.meshgrid(*(torch.arange(n) for n in (trajs, steps, 12, 8)), indexing="ij")
    rows["features"] = (1000 * (k + 1) + 10 * t + j + f / 10).float()
    rows["step_count"] = torch.tensor(step_counts)
    return rows


def test_windows_by_hand_zero_the_steps_before_each_reset(tmp_path):
    # train holds trajectories 0 and 2 (rows 0-5, 6-11); trajectory 0 resets at its step 3
    rows = _numbered_rows(
        [0, 1, 2], 6, [[0, 1, 2, 0, 1, 2], [0, 1, 2, 3, 4, 5], [0, 1, 2, 3, 4, 5]]
    )
    _storage(tmp_path, 3, 6).write([0, 1, 2], rows)
    train = EmbodimentDataset(tmp_path, "train")
    ends = torch.tensor([2, 3, 5, 6, 11])
    cut = train.windows(ends, 4)
    # the steps each window holds, oldest first (None: before the episode's reset, zeros)
    held = [
        (0, [None, 0, 1, 2]),
        (0, [None, None, None, 3]),
        (0, [None, 3, 4, 5]),
        (2, [None, None, None, 0]),
        (2, [2, 3, 4, 5]),
    ]
    assert cut[HISTORY].shape == (5, 12, 4, 8)
    for b, (k, steps) in enumerate(held):
        assert cut[HISTORY_MASK][b].tolist() == [s is not None for s in steps]
        for i, s in enumerate(steps):
            expected = torch.zeros(12, 8) if s is None else rows["features"][k, s]
            assert torch.equal(cut[HISTORY][b, :, i], expected), (b, i)
    # the end rows' own targets and grid values, and no per-row features or step counts
    served = {"traj", "joint_params", "body_description", "joint_latent", "joint_limit_scale",
              "trunk_mass_offset", HISTORY, HISTORY_MASK}  # fmt: skip
    assert set(cut.keys()) == served
    assert cut["traj"].tolist() == [0, 0, 0, 2, 2]
    for b, (k, t) in enumerate([(0, 2), (0, 3), (0, 5), (2, 0), (2, 5)]):
        for key in ("joint_params", "joint_latent", "body_description", "trunk_mass_offset"):
            assert torch.equal(cut[key][b], rows[key][k, t]), (key, b)


def test_a_window_never_reaches_into_the_trajectory_before(tmp_path):
    """Even when a trajectory's step count says its episode began earlier, the frames before
    the trajectory's first row repeat that row (rows of one trajectory are contiguous)."""
    rows = _numbered_rows([0, 1, 2], 4, [[0, 1, 2, 3], [0, 1, 2, 3], [5, 6, 7, 8]])
    _storage(tmp_path, 3, 4).write([0, 1, 2], rows)
    cut = EmbodimentDataset(tmp_path, "train").windows(torch.tensor([4, 5]), 3)  # trajectory 2
    assert cut[HISTORY_MASK].all()
    first, second = rows["features"][2, 0], rows["features"][2, 1]
    for i, frame in enumerate([first, first, first]):
        assert torch.equal(cut[HISTORY][0, :, i], frame), i
    for i, frame in enumerate([first, first, second]):
        assert torch.equal(cut[HISTORY][1, :, i], frame), i


def test_relabelled_latents_come_from_all_stored_columns_even_when_fewer_are_served(tmp_path):
    rows = _random_rows(3, 4)
    _storage(tmp_path, 3, 4).write([0, 1, 2], rows)
    train = EmbodimentDataset(tmp_path, "train")
    seen = []

    def labeller(params, columns):  # a latent of 2: the nominal and twice the kd column
        seen.append((params.shape, tuple(columns)))
        return torch.stack([params[..., columns.index("nominal")],
                            2 * params[..., columns.index("kd")]], dim=-1)  # fmt: skip

    train.select_columns(["kd"])
    assert train.columns == ("kd",)
    train.relabel_latents(labeller)
    got = train.windows(torch.tensor([0, 3]), 1)
    stored = rows["joint_params"][0, [0, 3]]
    order = list(STORED_COLUMNS)
    assert seen == [((2, 12, len(order)), tuple(order))]
    nominal, kd = stored[..., order.index("nominal")], stored[..., order.index("kd")]
    assert torch.equal(got["joint_latent"], torch.stack([nominal, 2 * kd], dim=-1))
    assert torch.equal(got["joint_params"], kd[..., None])
    train.relabel_latents(None)  # the stored latent again
    assert torch.equal(train.windows(torch.tensor([0, 3]), 1)["joint_latent"],
                       rows["joint_latent"][0, [0, 3]])  # fmt: skip


def test_sample_draws_finished_rows_uniformly_and_repeatably(tmp_path):
    storage = _storage(tmp_path, 4, 5)  # train: trajectories 0, 2, 3; only 3 finished
    storage.write([3], _numbered_rows([3], 5, [[0, 1, 2, 3, 4]]))
    train = EmbodimentDataset(tmp_path, "train")
    first = train.sample(2000, 2, torch.Generator().manual_seed(1))
    again = train.sample(2000, 2, torch.Generator().manual_seed(1))
    other = train.sample(2000, 2, torch.Generator().manual_seed(2))
    assert first[HISTORY].shape == (2000, 12, 2, 8)
    assert torch.equal(first[HISTORY], again[HISTORY])
    assert not torch.equal(first[HISTORY], other[HISTORY])
    assert torch.all(first["traj"] == 3)  # the finished trajectory's rows only
    newest = first[HISTORY][:, 0, -1, 0]  # 1000 + 10 t: which of its 5 steps ends the window
    counts = torch.bincount(((newest - 1000) / 10).long(), minlength=5)
    assert len(counts) == 5 and bool((counts > 300).all()), counts  # 400 expected each


def test_iterate_serves_every_row_in_order_or_evenly_spaced_ones(tmp_path):
    storage = _storage(tmp_path, 3, 6)
    storage.write([0, 1, 2], _numbered_rows([0, 1, 2], 6, [list(range(6))] * 3))
    train = EmbodimentDataset(tmp_path, "train")  # trajectories 0 and 2: 12 rows

    def served(batches):  # (trajectory, step) of each window's newest frame
        newest = torch.cat([b[HISTORY][:, 0, -1, 0] for b in batches])
        return [(int(v) // 1000 - 1, int(v) % 1000 // 10) for v in newest]

    batches = list(train.iterate(5, 3))
    assert [b.batch_size[0] for b in batches] == [5, 5, 2]
    assert served(batches) == [(0, t) for t in range(6)] + [(2, t) for t in range(6)]
    # 4 evenly spaced of 12 rows: linspace(0, 11, 4) = 0, 3.67, 7.33, 11, rounded down
    assert served(train.iterate(3, 3, limit=4)) == [(0, 0), (0, 3), (2, 1), (2, 5)]
    assert len(served(train.iterate(100, 3, limit=12))) == 12
    assert len(served(train.iterate(100, 3, limit=50))) == 12


def test_the_card_counts_each_split_and_hashes_the_recorded_trajectories(tiny_dataset):
    card = json.loads((tiny_dataset / CARD).read_text())
    progress = json.loads((tiny_dataset / PROGRESS).read_text())
    # 10 trajectories of 24 steps, every 5th one (4 and 9) in validation
    assert card["split"] == {"train": [0, 1, 2, 3, 5, 6, 7, 8], "val": [4, 9]}
    assert card["counts"] == {
        "trajectories_finished": 10,
        "trajectories_planned": 10,
        "steps_finished": 240,
        "train": {"trajectories": 8, "steps": 192},
        "val": {"trajectories": 2, "steps": 48},
    }
    assert card["progress_file"] == PROGRESS and card["collect_seconds"] > 0
    assert progress["finished"] == list(range(10))
    lines = "\n".join(f"{k}:{progress['sha256'][str(k)]}" for k in range(10))
    assert card["data_sha256"] == hashlib.sha256(lines.encode()).hexdigest()
    # a trajectory's sha256 is over its bytes on disk, key by key: read here from the files
    shapes = row_shapes(12, card["latent_dim"])
    for split, slot, k in (("train", 1, 1), ("val", 1, 9)):
        h = hashlib.sha256()
        for key in ROW_KEYS:
            shape, dtype = shapes[key]
            size = 24 * torch.Size(shape).numel() * (8 if dtype == torch.int64 else 4)
            with (tiny_dataset / split / f"{key}.memmap").open("rb") as f:
                f.seek(slot * size)
                h.update(key.encode() + f.read(size))
        assert progress["sha256"][str(k)] == h.hexdigest(), k
    assert EmbodimentDataset(tiny_dataset, "val").sha256 == card["data_sha256"]


def test_the_data_sha256_orders_the_trajectories_by_number():
    text = "2:bb\n10:aa"  # 2 before 10, not "10" before "2"
    assert data_sha256({"10": "aa", "2": "bb"}) == hashlib.sha256(text.encode()).hexdigest()
