"""Scoring a network's output, as training validates it and ``boombox.evaluate`` evaluates it: masks from
predicted images (``MaskRule``, its thresholds from the label images: ``calibrate_thresholds``) and the
per-sample metrics of ``boombox_rs.evaluate`` (``Evaluator``); a pose network's poses are drawn as masks
(``boombox.pose_training.score_pose``) and scored the same way.

Masks (the rule the service applies to a network's output):

- from RGB: a pixel is block where its colour lies farther than ``rgb_threshold`` (Euclidean, 0..255
  units) from the empty floor's colour (``manifest["background"]["rgb"]``);
- from depth: a pixel is block where it stands more than ``depth_threshold_mm`` above the empty floor
  (``manifest["background"]["depth_mm"]`` minus the predicted depth in mm).

The thresholds come from the label images (``calibrate_thresholds``): half way between the floor and
the block as the labels show them — half the distance from the floor colour to the median colour of
the labelled block pixels, and half the median height of the labelled block pixels above the floor. A
network trained with MSE / L1 predicts, at a pixel it is unsure of, a blend ``p * block + (1 - p) *
floor``; the midpoint keeps the pixels with ``p > 1/2``, the pixels more likely block than floor. On
the simulated default box this gives about 63 colour units (floor 192/192/188, block pixels about 127
away) and 12.4 mm (a block lying down is 25 mm high), well above the label images' own noise (the
floor's colour varies by under 40 units in 99 % of pixels), so the rule also reproduces the label
masks from the label images themselves (``label_mask_iou`` reports how well).

The midpoint is right pixel by pixel, but a network that is unsure where the block lies spreads it
into a faint blob whose peak can stay below ``p = 1/2``: its mask is empty, although the blob sits
where the block is. So training also scores, at every validation, the thresholds at the fractions
``THRESHOLD_FRACTIONS`` of the floor-to-block contrast (0.5 is the midpoint; ``MaskRule.at_fraction``)
and reports the best one's IoU; the rule of a trained network (``run.json``, and the bundle's
``mask_thresholds``) carries the fraction that was best on the validation split for its best checkpoint.

Per sample ``boombox_rs.evaluate`` gives IoU, detection, the paper's localization success, centre
error (cm) and yaw error (degrees, with the footprint's symmetry: ``boombox_rs.yaw_period`` of the true
shape and resting face, a square footprint repeating every pi/2, any other every pi); the truth pose is
the sample's own truth where the data set has it, otherwise the min-area-rectangle pose of the label
mask. The shape is told from the predicted mask's size by ``boombox_rs.guess_shape`` against the box's
blocks (a pose network says its shape itself).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

import boombox_rs

#: Depth scale of the network's depth output: the image holds mm / DEPTH_SCALE (the authors' 430).
DEPTH_SCALE = 430.0
#: Defaults of the mask thresholds where no labels are at hand (the default box's calibration).
DEFAULT_RGB_THRESHOLD = 63.0
DEFAULT_DEPTH_THRESHOLD_MM = 12.4
#: Mask thresholds scored at every validation, as fractions of the floor-to-block contrast of the labels
#: (0.5 is the labels' midpoint, the threshold of ``calibrate_thresholds``).
THRESHOLD_FRACTIONS: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)


class EvaluationError(ValueError):
    """Evaluation input that does not fit (shapes, runs, data sets)."""


@dataclasses.dataclass(frozen=True)
class MaskRule:
    """How a predicted image becomes a mask: the empty floor and the two thresholds."""

    background_rgb: tuple[float, float, float]
    background_depth_mm: float
    rgb_threshold: float = DEFAULT_RGB_THRESHOLD
    depth_threshold_mm: float = DEFAULT_DEPTH_THRESHOLD_MM

    @classmethod
    def from_manifest(
        cls,
        manifest: Mapping[str, Any],
        *,
        rgb_threshold: float = DEFAULT_RGB_THRESHOLD,
        depth_threshold_mm: float = DEFAULT_DEPTH_THRESHOLD_MM,
    ) -> MaskRule:
        """The rule for a data set's empty floor, with the given or default thresholds."""
        bg = manifest["background"]
        rgb = [float(c) for c in bg["rgb"]]
        if len(rgb) != 3:
            raise EvaluationError(f"background rgb must have 3 values, got {len(rgb)}")
        return cls(
            background_rgb=(rgb[0], rgb[1], rgb[2]),
            background_depth_mm=float(bg["depth_mm"]),
            rgb_threshold=rgb_threshold,
            depth_threshold_mm=depth_threshold_mm,
        )

    def to_dict(self) -> dict[str, Any]:
        """The rule as a plain dict."""
        return dataclasses.asdict(self)

    def at_fraction(self, target: str, fraction: float) -> MaskRule:
        """This rule with the threshold of ``target`` at ``fraction`` of the floor-to-block contrast, this rule's
        threshold being the contrast's midpoint (as ``calibrate_thresholds`` makes it): 0.5 gives this rule."""
        if not 0.0 < fraction < 1.0:
            raise EvaluationError(f"a threshold fraction must lie in (0, 1), got {fraction}")
        if target == "rgb":
            return dataclasses.replace(self, rgb_threshold=2.0 * fraction * self.rgb_threshold)
        if target == "depth":
            return dataclasses.replace(self, depth_threshold_mm=2.0 * fraction * self.depth_threshold_mm)
        raise EvaluationError(f"target must be 'rgb' or 'depth', got {target!r}")

    def mask_rgb(self, rgb: np.ndarray) -> np.ndarray:
        """Mask [..., H, W] uint8 of RGB images, [..., 3, H, W] in 0..1 (network output) or [..., H, W, 3] uint8,
        by the Rust rule the service applies (``boombox_rs.rgb_mask``)."""
        image = np.asarray(rgb)
        if image.dtype != np.uint8:
            image = np.ascontiguousarray(image, dtype=np.float32)
        try:
            return boombox_rs.rgb_mask(image, floor_rgb=self.background_rgb, threshold=self.rgb_threshold)
        except boombox_rs.SceneError as err:
            raise EvaluationError(str(err)) from err

    def mask_depth_mm(self, depth_mm: np.ndarray) -> np.ndarray:
        """Mask [..., H, W] uint8 of depth images in mm (zero = no reading, never block), by the Rust rule the
        service applies (``boombox_rs.depth_mask``)."""
        depth = np.ascontiguousarray(depth_mm, dtype=np.float32)
        try:
            return boombox_rs.depth_mask(
                depth, floor_depth_mm=self.background_depth_mm, threshold_mm=self.depth_threshold_mm
            )
        except boombox_rs.SceneError as err:
            raise EvaluationError(str(err)) from err

    def mask(self, output: np.ndarray, target: str) -> np.ndarray:
        """Masks [B, H, W] of network outputs [B, K, H, W] for ``target`` "rgb" or "depth"."""
        if target == "rgb":
            return self.mask_rgb(output)
        if target == "depth":
            return self.mask_depth_mm(np.asarray(output)[:, 0] * DEPTH_SCALE)
        raise EvaluationError(f"target must be 'rgb' or 'depth', got {target!r}")


def calibrate_thresholds(data: Any, indices: Sequence[int] | np.ndarray, *, limit: int = 2000) -> dict[str, float]:
    """The mask thresholds of the label images of ``indices`` (the first ``limit``): see the module doc."""
    idx = np.asarray(indices, dtype=np.int64)[:limit]
    if len(idx) == 0:
        raise EvaluationError("calibrating the mask thresholds needs at least one labelled sample, got none")
    bg = data.manifest["background"]
    bg_rgb = np.asarray(bg["rgb"], dtype=np.float32)
    colours, heights = [], []
    for i in idx:
        m = np.asarray(data.mask[i]).astype(bool)
        if m.any():
            colours.append(np.median(np.asarray(data.rgb[i])[m].astype(np.float32), axis=0))
            depth = np.asarray(data.depth[i])[m]
            depth = depth[depth > 0]
            if len(depth):
                heights.append(float(np.median(bg["depth_mm"] - depth)))
    if not colours or not heights:
        raise EvaluationError(f"none of the {len(idx)} label masks holds a block; cannot calibrate the thresholds")
    block_rgb = np.median(np.stack(colours), axis=0)
    return {
        "rgb_threshold": float(0.5 * np.linalg.norm(block_rgb - bg_rgb)),
        "depth_threshold_mm": float(0.5 * np.median(heights)),
    }


def footprint(mask: np.ndarray, camera: boombox_rs.CameraModel) -> tuple[float, float] | None:
    """(length, width) in metres of the mask's min-area rectangle; None for an empty mask."""
    pose = boombox_rs.pose_from_mask(np.ascontiguousarray(mask, dtype=np.uint8), camera=camera)
    return None if pose is None else (float(pose["length"]), float(pose["width"]))


class Evaluator:
    """Scores predicted masks of a data set's samples with ``boombox_rs.evaluate``, the shapes and yaw
    periods told by the box's blocks (``box``, the data set's by default) through the Rust definitions
    (``boombox_rs.guess_shape``, ``boombox_rs.yaw_period``)."""

    def __init__(self, data: Any, *, box: boombox_rs.BoxDescription | None = None) -> None:
        self.data = data
        self.box = box if box is not None else data.box
        self.camera = self.box.camera
        self.blocks = self.box.blocks
        self._truth: dict[int, tuple[dict[str, float], float]] = {}

    def truth(self, index: int) -> tuple[dict[str, float], float]:
        """The truth pose {x, y, yaw} and the yaw period of sample ``index``: its true pose and resting face
        where the data set has them, else the label mask's rectangle and the face of the block it fits."""
        if index not in self._truth:
            truth = self.data.samples[index].get("truth")
            shape = self.data.samples[index].get("shape")
            if truth is not None and shape is not None:
                pose = {k: float(truth[k]) for k in ("x", "y", "yaw")}
                period = boombox_rs.yaw_period(shape, truth["face_up"], blocks=self.blocks)
            else:
                label = np.ascontiguousarray(self.data.mask[index], dtype=np.uint8)
                label_pose = boombox_rs.pose_from_mask(label, camera=self.camera)
                if label_pose is None:
                    raise EvaluationError(f"sample {index} has neither a truth pose nor a block in its label mask")
                pose = {k: float(label_pose[k]) for k in ("x", "y", "yaw")}
                guess = boombox_rs.guess_shape(label_pose["length"], label_pose["width"], blocks=self.blocks)
                period = (
                    math.pi if guess is None else boombox_rs.yaw_period(guess["shape"], guess["up"], blocks=self.blocks)
                )
            self._truth[index] = (pose, period)
        return self._truth[index]

    def score(self, pred_mask: np.ndarray, index: int) -> dict[str, Any]:
        """The metrics of one predicted mask [H, W] of sample ``index``, with the shape guessed from its size."""
        pose, period = self.truth(index)
        pred = np.ascontiguousarray(pred_mask, dtype=np.uint8)
        label = np.ascontiguousarray(self.data.mask[index], dtype=np.uint8)
        metrics = dict(boombox_rs.evaluate(pred, label, pose, period, camera=self.camera))
        shape = self.data.samples[index].get("shape")
        size = footprint(pred, self.camera) if metrics["detected"] else None
        guess = None if size is None else boombox_rs.guess_shape(size[0], size[1], blocks=self.blocks)
        name = None if guess is None else guess["shape"]
        metrics.update(
            index=index, shape=shape, shape_pred=name, shape_correct=None if shape is None else name == shape
        )
        return metrics

    def score_batch(self, masks: np.ndarray, indices: Iterable[int]) -> list[dict[str, Any]]:
        """The metrics of each mask of a batch [B, H, W]."""
        return [self.score(m, int(i)) for m, i in zip(masks, indices, strict=True)]
