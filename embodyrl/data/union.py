"""Several collected datasets read as one: DAgger-style aggregation of RMA's rounds.

RMA's later rounds, and DAgger generally, train on every round's data so far rather than on the
newest round alone; :class:`DatasetUnion` samples windows uniformly over the rows of all its
parts (each window stays inside one trajectory of one part). The parts must come from the
same frozen base policy and the same window features, or the targets and inputs would mean
different things: both are checked and a mismatch names the dataset.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import torch
from tensordict import TensorDict

from embodyrl.data.dataset import EmbodimentDataset

__all__ = ["Dataset", "DatasetUnion", "dataset_paths", "open_dataset", "summed_counts"]


def dataset_paths(dataset: str | Path | Sequence[str | Path]) -> list[str]:
    """The dataset directories of a ``dataset`` config value (one path or a list of them)."""
    paths = [dataset] if isinstance(dataset, (str, Path)) else list(dataset)
    if not paths:
        raise ValueError("dataset is an empty list: give one dataset directory or several")
    return [str(p) for p in paths]


class DatasetUnion:
    """The union of one split of several datasets, with :class:`EmbodimentDataset`'s
    reading interface (``sample``, ``iterate``, ``len``, ``card``, ``latent_dim``, ...).

    ``card`` is the first part's, with ``counts`` summed over the parts; ``parts`` holds each.
    """

    def __init__(
        self, roots: Sequence[str | Path], split: str = "train", *, verify: bool = True
    ) -> None:
        self.parts = [EmbodimentDataset(r, split, verify=verify) for r in roots]
        first = self.parts[0]
        for part in self.parts[1:]:
            for what, key in (("base policy", "base_policy"), ("window features", "features")):
                mine, theirs = first.card.get(key), part.card.get(key)
                if key == "base_policy":
                    mine, theirs = mine["sha256"], theirs["sha256"]
                if mine != theirs:
                    raise ValueError(
                        f"datasets {first.root} and {part.root} differ in their {what} "
                        f"({mine} vs {theirs}): a union must share both"
                    )
            if part.latent_dim != first.latent_dim or part.num_joints != first.num_joints:
                raise ValueError(f"datasets {first.root} and {part.root} differ in row sizes")
        self.root = Path(first.root)
        self.num_joints, self.latent_dim = first.num_joints, first.latent_dim
        self.steps = min(p.steps for p in self.parts)  # the shortest trajectories
        self.card = {**first.card, "counts": summed_counts([p.card["counts"] for p in self.parts])}
        self.sizes = torch.tensor([len(p) for p in self.parts])
        self.offsets = torch.cumsum(self.sizes, 0) - self.sizes

    def __len__(self) -> int:
        return int(self.sizes.sum())

    def select_columns(self, columns) -> None:
        """:meth:`EmbodimentDataset.select_columns` on every part."""
        for part in self.parts:
            part.select_columns(columns)

    def relabel_latents(self, labeller) -> None:
        """:meth:`EmbodimentDataset.relabel_latents` on every part (each with its own columns)."""
        for part in self.parts:
            part.relabel_latents(labeller)

    def sample(self, batch: int, window: int, generator: torch.Generator | None = None):
        """``batch`` windows with end steps drawn uniformly over every part's rows."""
        pick = torch.randint(len(self), (batch,), generator=generator)
        part = torch.searchsorted(self.offsets, pick, right=True) - 1
        out = []
        for i, data in enumerate(self.parts):
            local = pick[part == i] - self.offsets[i]
            if len(local):
                out.append(data.windows(data.rows[local], window))
        return torch.cat(out)

    def iterate(self, batch: int, window: int, limit: int | None = None) -> Iterator[TensorDict]:
        """Every part's end steps in turn (``limit`` shared in proportion to their sizes)."""
        for i, data in enumerate(self.parts):
            share = None if limit is None else max(1, round(limit * int(self.sizes[i]) / len(self)))
            yield from data.iterate(batch, window, share)


def summed_counts(counts: Sequence[dict]) -> dict:
    """Per-dataset ``counts`` of collection cards, added up (nested dicts key by key)."""
    total: dict = {}
    for c in counts:
        for key, value in c.items():
            if isinstance(value, dict):
                total[key] = summed_counts([total.get(key, {}), value])
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                total[key] = total.get(key, 0) + value
    return total


#: What :func:`open_dataset` returns: one dataset or a union, read the same way.
Dataset = EmbodimentDataset | DatasetUnion


def open_dataset(
    dataset: str | Path | Sequence[str | Path], split: str, *, verify: bool = True
) -> Dataset:
    """One split of a ``dataset`` config value: an :class:`EmbodimentDataset` for one path,
    a :class:`DatasetUnion` for several (``verify``: check the recorded sha256s)."""
    paths = dataset_paths(dataset)
    if len(paths) == 1:
        return EmbodimentDataset(paths[0], split, verify=verify)
    return DatasetUnion(paths, split, verify=verify)
