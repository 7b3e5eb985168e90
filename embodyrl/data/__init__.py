"""The embodiment dataset: collection over the grid, on-disk storage, windows at sample time."""

from embodyrl.data.collect import CollectConfig, Collection
from embodyrl.data.dataset import DatasetStorage, EmbodimentDataset
from embodyrl.data.grid import CollectionGrid, is_validation, split_trajectories

__all__ = [
    "CollectConfig",
    "Collection",
    "CollectionGrid",
    "DatasetStorage",
    "EmbodimentDataset",
    "is_validation",
    "split_trajectories",
]
