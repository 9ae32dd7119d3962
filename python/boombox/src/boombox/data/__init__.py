"""Data sets from Boombox sessions: ``build_dataset`` (streamed, parallel, cached on disk),
``BoomboxData`` (the memory-mapped arrays and the per-sample records), ``split_indices`` and
``TorchDataset`` (imported on first use, so that building a data set does not import torch).

The format is described in the "Data sets" section of python/boombox/README.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .build import DEFAULT_AUDIO_MARGIN, FORMAT_VERSION, REASONS, BoxSource, Recording, build_dataset, load_box_config
from .camera_labels import camera_label
from .dataset import BoomboxData
from .errors import DatasetError
from .splits import split_indices

if TYPE_CHECKING:
    from .torch_dataset import DEPTH_SCALE, Augment, TorchDataset

__all__ = [
    "DEFAULT_AUDIO_MARGIN",
    "DEPTH_SCALE",
    "FORMAT_VERSION",
    "REASONS",
    "Augment",
    "BoomboxData",
    "BoxSource",
    "DatasetError",
    "Recording",
    "TorchDataset",
    "build_dataset",
    "camera_label",
    "load_box_config",
    "split_indices",
]


def __getattr__(name: str) -> Any:
    if name in ("TorchDataset", "DEPTH_SCALE", "Augment"):
        from . import torch_dataset

        return getattr(torch_dataset, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
