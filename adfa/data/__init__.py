"""Traverse I/O: one reader for Oxford RobotCar folders and night-town traverses, training datasets,
splits, GPS sampling and ground-truth depth.

The torch datasets are imported on first use, so `import adfa.data` stays light.
"""

from adfa.data.frame_sampling import sample_by_distance
from adfa.data.resolve import resolve_traverse
from adfa.data.splits import read_split, write_split
from adfa.data.traverse import Traverse

__all__ = ["ImageDataset", "Traverse", "TripletDataset", "read_split", "resolve_traverse", "sample_by_distance",
           "write_split"]


def __getattr__(name: str):
    if name in ("TripletDataset", "ImageDataset"):
        from adfa.data import datasets

        return getattr(datasets, name)
    raise AttributeError(f"module 'adfa.data' has no attribute {name!r}")
