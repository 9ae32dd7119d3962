"""Opening a built data set: ``BoomboxData``."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

import boombox_rs

from .build import FORMAT_VERSION
from .errors import DatasetError

_ARRAYS = ("features", "audio", "rgb", "depth", "mask")


class BoomboxData:
    """A built data set: ``manifest`` (dict), ``samples`` (one dict per sample), and the arrays
    ``features``, ``audio``, ``rgb``, ``depth``, ``mask``, memory-mapped read-only on first use (and
    again in each process, so DataLoader workers fork cleanly)."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        try:
            self.manifest: dict[str, Any] = json.loads((self.root / "manifest.json").read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"{self.root}: no manifest.json: expected a folder build_dataset wrote") from None
        except ValueError as e:
            raise DatasetError(f"{self.root / 'manifest.json'}: not valid JSON ({e})") from None
        version = self.manifest.get("format_version")
        if version != FORMAT_VERSION:
            raise DatasetError(f"{self.root}: data set format version {version}, expected {FORMAT_VERSION}")
        with open(self.root / "samples.jsonl") as f:
            self.samples: list[dict[str, Any]] = [json.loads(line) for line in f if line.strip()]
        if len(self.samples) != self.manifest["counts"]["samples"]:
            raise DatasetError(
                f"{self.root}: samples.jsonl has {len(self.samples)} lines, the manifest counts "
                f"{self.manifest['counts']['samples']} samples"
            )
        self._arrays: dict[str, np.ndarray] = {}
        self._pid = os.getpid()

    def __len__(self) -> int:
        return len(self.samples)

    def __repr__(self) -> str:
        return f"BoomboxData({str(self.root)!r}, samples={len(self)})"

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_arrays"] = {}
        return state

    def array(self, name: str) -> np.ndarray:
        """The memory-mapped array ``name`` (one of features, audio, rgb, depth, mask)."""
        if name not in _ARRAYS:
            raise DatasetError(f"no array {name!r}: expected one of {', '.join(_ARRAYS)}")
        if self._pid != os.getpid():
            self._arrays, self._pid = {}, os.getpid()
        a = self._arrays.get(name)
        if a is None:
            a = np.load(self.root / f"{name}.npy", mmap_mode="r")
            if len(a) != len(self.samples):
                raise DatasetError(f"{self.root / name}.npy has {len(a)} rows, expected {len(self.samples)}")
            self._arrays[name] = a
        return a

    @property
    def features(self) -> npt.NDArray[np.float32]:
        """Log-mel features [N, C, n_mels, frames] float32."""
        return self.array("features")

    @property
    def audio(self) -> npt.NDArray[np.int16]:
        """Event windows with margins [N, C, window_samples + 2 * audio_margin] int16."""
        return self.array("audio")

    @property
    def rgb(self) -> npt.NDArray[np.uint8]:
        """Label images [N, H, W, 3] uint8."""
        return self.array("rgb")

    @property
    def depth(self) -> npt.NDArray[np.float32]:
        """Label depth [N, H, W] float32, mm."""
        return self.array("depth")

    @property
    def mask(self) -> npt.NDArray[np.uint8]:
        """Label masks [N, H, W] uint8 (1 = block)."""
        return self.array("mask")

    @property
    def feature_config(self) -> boombox_rs.FeatureConfig:
        """The feature config the features were computed with."""
        return boombox_rs.FeatureConfig.from_dict(self.manifest["feature_config"])

    @property
    def detector_config(self) -> boombox_rs.DetectorConfig:
        """The detector config the events were found with."""
        return boombox_rs.DetectorConfig.from_dict(self.manifest["detector_config"])

    @property
    def camera(self) -> boombox_rs.CameraModel:
        """The camera of the label images."""
        return boombox_rs.CameraModel.from_dict(self.manifest["camera"])

    @property
    def geometry(self) -> boombox_rs.BoxGeometry:
        """The bin."""
        return boombox_rs.BoxGeometry.from_dict(self.manifest["geometry"])

    @property
    def box(self) -> boombox_rs.BoxDescription:
        """The box the sessions were recorded (or simulated) in: geometry, mics, camera, background, blocks."""
        if "box" not in self.manifest:
            raise DatasetError(
                f'{self.root / "manifest.json"}: no box description: expected a manifest with "box" '
                "(this data set was built before manifests carried it; delete the folder to rebuild it)"
            )
        return boombox_rs.BoxDescription.from_dict(self.manifest["box"])

    @property
    def audio_margin(self) -> int:
        """Samples kept before and after each window in ``audio``."""
        return int(self.manifest["audio_margin"])
