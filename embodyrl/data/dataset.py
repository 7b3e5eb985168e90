"""The embodiment dataset on disk: per-step rows in memory-mapped TensorDicts, windows cut
when sampled.

Layout of a dataset directory::

    card.json       config, base policy + sha256, grid, split, counts, commit, data_sha256
    progress.json   the finished trajectory ids and each one's sha256 (written atomically
                    after each chunk)
    train/ val/     memory-mapped TensorDicts (tensordict's ``memmap`` layout), one row per step
    .lock           held by the collection writing the folder (:mod:`embodyrl.locks`)

Reading never unpickles and never resizes (:mod:`embodyrl.data.memmap`): every file is checked
against its metadata, every finished trajectory against its recorded sha256 (``verify=False``
skips this for large datasets) and its features and targets must be finite.

Every trajectory has the same number of steps and sits contiguously at a fixed place in its
split (its rank among the split's trajectories x steps), so a killed collection leaves
finished trajectories intact and a rerun rewrites only unfinished ones. Row keys
(``ROW_KEYS``): ``traj``, ``step_count`` (steps since the episode's reset; the env resets
fallen robots inside a trajectory), ``features`` [J, 8], the targets ``joint_params`` [J, 6]
(``ESTIMABLE_COLUMNS`` of the true joint description, named in the card's
``joint_param_columns``; datasets made before the PD gains were stored hold the four
``ADAPTABLE_COLUMNS``), ``body_description`` [1] and
``joint_latent`` [J, L] (the frozen E_lat of the true joint description), and the grid values
``joint_limit_scale`` [4], ``trunk_mass_offset`` [1].

A reader serves the stored columns an adapter estimates (:meth:`EmbodimentDataset.select_columns`)
and may relabel the latent target from them (:meth:`EmbodimentDataset.relabel_latents`).

A window ending at row ``e`` holds rows ``e - T + 1 .. e``; steps before the episode's reset
(``d > step_count[e]`` steps back) are zeroed and masked, exactly as
:class:`~embodyrl.adaptation.HistoryWindow` pads online.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import torch
from tensordict import TensorDict

from embodyrl.adaptation import NUM_FEATURES
from embodyrl.data.memmap import META, create_split, nbytes, open_split, preallocate
from embodyrl.envs.description import ADAPTABLE_COLUMNS, ESTIMABLE_COLUMNS, check_columns
from embodyrl.io import check_free_space, fsync_file, read_json, write_json
from embodyrl.keys import HISTORY, HISTORY_MASK

SPLITS = ("train", "val")
CARD = "card.json"
PROGRESS = "progress.json"
# Row keys: the dataset's own on-disk names (not env keys; see the module docstring).
TRAJ, STEP, FEATURES = "traj", "step_count", "features"
JOINT_PARAMS, BODY_TARGET, LATENT_TARGET = "joint_params", "body_description", "joint_latent"
JOINT_LIMIT_SCALE, TRUNK_MASS_OFFSET = "joint_limit_scale", "trunk_mass_offset"
TARGET_KEYS = (JOINT_PARAMS, BODY_TARGET, LATENT_TARGET)
GRID_KEYS = (JOINT_LIMIT_SCALE, TRUNK_MASS_OFFSET)
#: The columns of ``joint_params`` this code stores (the card's ``joint_param_columns``).
STORED_COLUMNS = tuple(ESTIMABLE_COLUMNS)
#: (stored joint_params [B, J, P], their column names) -> per-joint latent target [B, J, L].
LatentLabeller = Callable[[torch.Tensor, Sequence[str]], torch.Tensor]
ROW_KEYS = (TRAJ, STEP, FEATURES, *TARGET_KEYS, *GRID_KEYS)


def row_shapes(num_joints: int, latent_dim: int) -> dict[str, tuple[tuple[int, ...], torch.dtype]]:
    """Shape (per row) and dtype of every row key."""
    f32 = torch.float32
    return {
        TRAJ: ((), torch.int64),
        STEP: ((), torch.int64),
        FEATURES: ((num_joints, NUM_FEATURES), f32),
        JOINT_PARAMS: ((num_joints, len(STORED_COLUMNS)), f32),
        BODY_TARGET: ((1,), f32),
        LATENT_TARGET: ((num_joints, latent_dim), f32),
        JOINT_LIMIT_SCALE: ((4,), f32),
        TRUNK_MASS_OFFSET: ((1,), f32),
    }


#: Keys whose values must be finite (the adapter's inputs and targets, the grid values).
FLOAT_KEYS = (FEATURES, *TARGET_KEYS, *GRID_KEYS)

__all__ = ["DatasetStorage", "EmbodimentDataset", "data_sha256", "read_json", "write_json"]


def _row_bytes(shapes) -> int:
    return sum(nbytes(shape, dtype) for shape, dtype in shapes.values())


def trajectory_sha256(data: Mapping[str, torch.Tensor], rows: slice) -> str:
    """sha256 of one trajectory's rows, key by key in ``ROW_KEYS`` order (its bytes on disk)."""
    h = hashlib.sha256()
    for key in ROW_KEYS:
        h.update(key.encode())
        h.update(data[key][rows].contiguous().numpy().tobytes())
    return h.hexdigest()


def data_sha256(hashes: Mapping[str, str]) -> str:
    """One sha256 for a dataset's data: over its trajectories' sha256, in trajectory order."""
    text = "\n".join(f"{k}:{hashes[k]}" for k in sorted(hashes, key=int))
    return hashlib.sha256(text.encode()).hexdigest()


def check_finite(root: Path, split: str, key: str, traj: int, values: torch.Tensor) -> None:
    """A ``ValueError`` naming the dataset, key and trajectory when ``values`` hold NaN/inf."""
    if values.is_floating_point() and not bool(torch.isfinite(values).all()):
        bad = int((~torch.isfinite(values)).sum())
        raise ValueError(
            f"dataset {root}: {key} of trajectory {traj} ({split}) holds {bad} NaN or inf "
            "values; an adapter cannot learn from it (collect that trajectory again)"
        )


def read_progress(root: Path) -> dict:
    """``progress.json`` (``finished`` ids, ``sha256`` by id) or an empty one."""
    path = root / PROGRESS
    progress = read_json(path, "collection progress") if path.is_file() else {}
    finished = progress.get("finished", [])
    if not isinstance(finished, list) or not all(isinstance(k, int) for k in finished):
        raise ValueError(f"{path}: 'finished' must be a list of trajectory ids, got {finished!r}")
    return {"finished": finished, "sha256": dict(progress.get("sha256", {}))}


class DatasetStorage:
    """The two memory-mapped splits of one dataset directory, created on first use.

    Args:
        root: dataset directory.
        split_trajs: ``{"train": [...], "val": [...]}`` trajectory ids of each split.
        steps: rows per trajectory.
        num_joints, latent_dim: row sizes (``row_shapes``).
    """

    def __init__(
        self,
        root: str | Path,
        split_trajs: dict[str, Sequence[int]],
        steps: int,
        num_joints: int,
        latent_dim: int,
    ) -> None:
        self.root = Path(root)
        self.steps = int(steps)
        self.position = {k: (s, i) for s in SPLITS for i, k in enumerate(split_trajs[s])}
        self.shapes = row_shapes(num_joints, latent_dim)
        self.data: dict[str, TensorDict] = {}
        for split in SPLITS:
            path = self.root / split
            rows = len(split_trajs[split]) * self.steps
            if (path / META).is_file():
                held = read_json(path / META, "the split's memmap metadata").get("shape")
                if held != [rows]:
                    raise ValueError(
                        f"{path} holds {held[0] if held else held} rows, the config needs "
                        f"{rows}: the dataset was made with another size; use a new directory"
                    )
            else:
                create_split(path, self.shapes, rows)
            self.data[split] = open_split(path, self.shapes, rows, writable=True)

    def finished(self) -> list[int]:
        return read_progress(self.root)["finished"]

    def write(self, trajs: Sequence[int], rows: TensorDict) -> None:
        """Write trajectories ``trajs`` (``rows`` [len(trajs), steps]) and record them finished
        with their sha256. Non-finite values are refused and disk space is reserved first, so
        a full disk is an ``OSError(ENOSPC)`` naming the folder before anything is written."""
        if tuple(rows.batch_size) != (len(trajs), self.steps):
            raise ValueError(
                f"rows have batch {tuple(rows.batch_size)}, expected ({len(trajs)}, {self.steps})"
            )
        for k, traj_rows in zip(trajs, rows.unbind(0), strict=True):
            for key in FLOAT_KEYS:
                check_finite(self.root, self.position[k][0], key, k, traj_rows.get(key))
        self.reserve(trajs)
        progress = read_progress(self.root)
        for k, traj_rows in zip(trajs, rows.unbind(0), strict=True):
            split, i = self.position[k]
            where = slice(i * self.steps, (i + 1) * self.steps)
            for key in ROW_KEYS:
                self.data[split][key][where] = traj_rows.get(key)
            progress["sha256"][str(int(k))] = trajectory_sha256(self.data[split], where)
        for split in SPLITS:  # on disk before progress.json says so
            for key in ROW_KEYS:
                fsync_file(self.root / split / f"{key}.memmap")
        progress["finished"] = sorted(set(progress["finished"]) | {int(k) for k in trajs})
        write_json(self.root / PROGRESS, progress)

    def reserve(self, trajs: Sequence[int]) -> None:
        """Free space for, then the disk blocks of, the rows of trajectories ``trajs``."""
        check_free_space(self.root, len(trajs) * self.steps * _row_bytes(self.shapes), "a chunk")
        for split in SPLITS:
            slots = [self.position[k][1] for k in trajs if self.position[k][0] == split]
            ranges = {}
            for key, (shape, dtype) in self.shapes.items():
                step = self.steps * nbytes(shape, dtype)
                ranges[key] = [(i * step, step) for i in slots]
            if slots:
                preallocate(self.root / split, ranges)


class EmbodimentDataset:
    """One split of a collected dataset, read-only: windows of any length T at sample time.

    Only finished trajectories are used (a dataset whose collection was stopped early is
    still usable). ``latent_dim``, ``num_joints``, ``card`` and ``stored_columns`` (the
    ``joint_params`` columns on disk) describe what it holds; ``columns`` are those served.
    """

    def __init__(self, root: str | Path, split: str = "train", *, verify: bool = True) -> None:
        self.root = Path(root)
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; splits: {list(SPLITS)}")
        if not self.root.is_dir():
            raise FileNotFoundError(f"dataset directory {self.root} does not exist")
        self.card = read_json(self.root / CARD, "not a dataset (make one with recipes/collect.py)")
        self.steps = int(self.card["steps_per_trajectory"])
        trajs = self.card["split"][split]
        if not (self.root / PROGRESS).is_file():
            raise FileNotFoundError(
                f"{self.root / PROGRESS} not found: no finished trajectories yet"
            )
        progress = read_progress(self.root)
        finished = set(progress["finished"])
        self.trajectories = [k for k in trajs if k in finished]
        if not self.trajectories:
            raise ValueError(f"{self.root}: split {split!r} has no finished trajectories yet")
        self.stored_columns = tuple(self.card.get("joint_param_columns", ADAPTABLE_COLUMNS))
        shapes = row_shapes(None, self.card.get("latent_dim"))
        shapes[JOINT_PARAMS] = ((None, None), torch.float32)  # the card's columns: checked below
        self.data = open_split(self.root / split, shapes, len(trajs) * self.steps)
        width = self.data[JOINT_PARAMS].shape[-1]
        if width != len(self.stored_columns):
            raise ValueError(
                f"{self.root}: joint_params has {width} columns but its card names "
                f"{len(self.stored_columns)} ({list(self.stored_columns)})"
            )
        joints = {k: self.data[k].shape[1] for k in (FEATURES, JOINT_PARAMS, LATENT_TARGET)}
        if len(set(joints.values())) != 1:
            raise ValueError(f"{self.root / split}: the joint counts of {joints} differ")
        self.num_joints, self.latent_dim = self.data[LATENT_TARGET].shape[1:]
        self.sha256 = data_sha256(progress["sha256"]) if progress["sha256"] else None
        slots = [i for i, k in enumerate(trajs) if k in finished]
        self._check_rows(split, trajs, slots, progress["sha256"] if verify else {})
        slots = torch.tensor(slots)
        self.rows = (slots[:, None] * self.steps + torch.arange(self.steps)).reshape(-1)
        self.columns = self.stored_columns
        self._column_index: torch.Tensor | None = None
        self._relabel: LatentLabeller | None = None

    def _check_rows(self, split: str, trajs, slots, hashes: Mapping[str, str]) -> None:
        """Every finished trajectory: finite features and targets, and its recorded sha256
        (when ``hashes`` holds it; a mismatch names both)."""
        for i in slots:
            k, where = trajs[i], slice(i * self.steps, (i + 1) * self.steps)
            for key in FLOAT_KEYS:
                check_finite(self.root, split, key, k, self.data[key][where])
            expected = hashes.get(str(k))
            if expected is not None:
                actual = trajectory_sha256(self.data, where)
                if actual != expected:
                    raise ValueError(
                        f"dataset {self.root}: trajectory {k} ({split}) has sha256 {actual}, "
                        f"but {PROGRESS} records {expected}: its files changed since it was "
                        "collected (damaged or edited); collect it again, or skip the check "
                        "with verify=false"
                    )

    def relabel_latents(self, labeller: LatentLabeller | None) -> None:
        """Serve ``joint_latent`` as ``labeller(joint_params, stored_columns)`` instead of the
        stored latent (e.g. :class:`~embodyrl.data.targets.AdaptableLatent`); None: stored."""
        self._relabel = labeller

    def select_columns(self, columns) -> None:
        """Serve ``joint_params`` as the stored ``columns`` only, in that order (an explicit
        adapter's targets); a column the dataset lacks is a ``ValueError`` naming it."""
        columns = check_columns(columns, "columns")
        missing = [c for c in columns if c not in self.stored_columns]
        if missing:
            raise ValueError(
                f"dataset {self.root} stores joint_params columns {list(self.stored_columns)}, "
                f"not {missing}: collect it again with this code (recipes/collect.py)"
            )
        self.columns = columns
        self._column_index = torch.tensor([self.stored_columns.index(c) for c in columns])

    def __len__(self) -> int:
        return len(self.rows)

    def windows(self, ends: torch.Tensor, window: int) -> TensorDict:
        """Windows ending at split rows ``ends`` [B]: ``history`` [B, J, T, 8],
        ``history_mask`` [B, T] and the end rows' targets and grid values."""
        d = torch.arange(window - 1, -1, -1)  # steps back, oldest first
        start = ends - ends % self.steps  # rows of one trajectory are contiguous
        idx = (ends[:, None] - d).clamp_min(start[:, None])
        mask = d <= self.data[STEP][ends][:, None]
        feats = self.data[FEATURES][idx.reshape(-1)].reshape(*idx.shape, self.num_joints, -1)
        feats = feats * mask[..., None, None]
        out = self.data[ends].exclude(FEATURES, STEP).to_tensordict()
        if self._relabel is not None:
            with torch.no_grad():
                out.set(LATENT_TARGET, self._relabel(out.get(JOINT_PARAMS), self.stored_columns))
        if self._column_index is not None:
            out.set(JOINT_PARAMS, out.get(JOINT_PARAMS).index_select(-1, self._column_index))
        out.set(HISTORY, feats.transpose(1, 2).contiguous())
        out.set(HISTORY_MASK, mask)
        return out

    def sample(self, batch: int, window: int, generator: torch.Generator | None = None):
        """``batch`` windows with uniformly drawn end steps."""
        pick = torch.randint(len(self.rows), (batch,), generator=generator)
        return self.windows(self.rows[pick], window)

    def iterate(self, batch: int, window: int, limit: int | None = None) -> Iterator[TensorDict]:
        """All end steps in order (or ``limit`` of them, evenly spaced), in batches."""
        rows = self.rows
        if limit is not None and limit < len(rows):
            rows = rows[torch.linspace(0, len(rows) - 1, limit).long()]
        for chunk in rows.split(batch):
            yield self.windows(chunk, window)
