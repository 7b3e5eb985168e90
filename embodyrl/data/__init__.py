"""The embodiment dataset: collection over the grid, on-disk storage, windows at sample time."""

from embodyrl.data.collect import CollectConfig, Collection
from embodyrl.data.dataset import DatasetStorage, EmbodimentDataset
from embodyrl.data.grid import CollectionGrid, is_validation, split_trajectories
from embodyrl.data.union import DatasetUnion, dataset_paths, open_dataset

__all__ = [
    "CollectConfig",
    "Collection",
    "CollectionGrid",
    "DatasetStorage",
    "DatasetUnion",
    "EmbodimentDataset",
    "dataset_paths",
    "is_validation",
    "open_dataset",
    "split_trajectories",
]
