"""The embodiment dataset on disk: per-step rows in memory-mapped TensorDicts, windows cut
when sampled.

Layout of a dataset directory::

    card.json       config, base policy + sha256, grid, split, counts, commit (see collect)
    progress.json   the finished trajectory ids (written atomically after each chunk)
    train/ val/     memory-mapped TensorDicts (tensordict ``memmap``), one row per step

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

import json
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import torch
from tensordict import TensorDict

from embodyrl.adaptation import NUM_FEATURES
from embodyrl.envs.description import ADAPTABLE_COLUMNS, ESTIMABLE_COLUMNS, check_columns
from embodyrl.io import atomic_write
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


def read_json(path: Path, what: str) -> dict:
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: {what}")
    return json.loads(path.read_text())


def write_json(path: Path, value: dict) -> None:
    atomic_write(path, json.dumps(value, indent=2, sort_keys=True) + "\n")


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
        shapes = row_shapes(num_joints, latent_dim)
        self.data: dict[str, TensorDict] = {}
        for split in SPLITS:
            path = self.root / split
            rows = len(split_trajs[split]) * self.steps
            if (path / "meta.json").is_file():
                td = TensorDict.load_memmap(path)
                if td.batch_size[0] != rows:
                    raise ValueError(
                        f"{path} holds {td.batch_size[0]} rows, the config needs {rows}: the "
                        "dataset was made with another size; use a new directory"
                    )
            else:
                zeros = {
                    k: torch.zeros(shape, dtype=dtype).expand(rows, *shape)
                    for k, (shape, dtype) in shapes.items()
                }
                td = TensorDict(zeros, batch_size=[rows]).memmap_like(path)
            self.data[split] = td

    def finished(self) -> list[int]:
        path = self.root / PROGRESS
        return json.loads(path.read_text())["finished"] if path.is_file() else []

    def write(self, trajs: Sequence[int], rows: TensorDict) -> None:
        """Write trajectories ``trajs`` (``rows`` [len(trajs), steps]) and record them finished."""
        if tuple(rows.batch_size) != (len(trajs), self.steps):
            raise ValueError(
                f"rows have batch {tuple(rows.batch_size)}, expected ({len(trajs)}, {self.steps})"
            )
        for k, traj_rows in zip(trajs, rows.unbind(0), strict=True):
            split, i = self.position[k]
            self.data[split][i * self.steps : (i + 1) * self.steps] = traj_rows
        done = sorted(set(self.finished()) | {int(k) for k in trajs})
        write_json(self.root / PROGRESS, {"finished": done})


class EmbodimentDataset:
    """One split of a collected dataset, read-only: windows of any length T at sample time.

    Only finished trajectories are used (a dataset whose collection was stopped early is
    still usable). ``latent_dim``, ``num_joints``, ``card`` and ``stored_columns`` (the
    ``joint_params`` columns on disk) describe what it holds; ``columns`` are those served.
    """

    def __init__(self, root: str | Path, split: str = "train") -> None:
        self.root = Path(root)
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; splits: {list(SPLITS)}")
        if not self.root.is_dir():
            raise FileNotFoundError(f"dataset directory {self.root} does not exist")
        self.card = read_json(self.root / CARD, "not a dataset (make one with recipes/collect.py)")
        self.steps = int(self.card["steps_per_trajectory"])
        trajs = self.card["split"][split]
        finished = set(read_json(self.root / PROGRESS, "no finished trajectories yet")["finished"])
        self.trajectories = [k for k in trajs if k in finished]
        if not self.trajectories:
            raise ValueError(f"{self.root}: split {split!r} has no finished trajectories yet")
        self.data = TensorDict.load_memmap(self.root / split)
        slots = torch.tensor([i for i, k in enumerate(trajs) if k in finished])
        self.rows = (slots[:, None] * self.steps + torch.arange(self.steps)).reshape(-1)
        self.num_joints, self.latent_dim = self.data[LATENT_TARGET].shape[1:]
        self.stored_columns = tuple(self.card.get("joint_param_columns", ADAPTABLE_COLUMNS))
        width = self.data[JOINT_PARAMS].shape[-1]
        if width != len(self.stored_columns):
            raise ValueError(
                f"{self.root}: joint_params has {width} columns but its card names "
                f"{len(self.stored_columns)} ({list(self.stored_columns)})"
            )
        self.columns = self.stored_columns
        self._column_index: torch.Tensor | None = None
        self._relabel: LatentLabeller | None = None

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
