"""The baselines every network is compared with, each a mask per held-out sample, scored exactly as a
network's masks are (``boombox.scoring.Evaluator``):

- ``centre of bin``: a block of the training labels' mean footprint at the bin's centre, yaw 0;
- ``average box``: a block of that footprint at the training drops' mean centre and mean yaw (the
  circular mean of the yaw modulo a half turn);
- ``random training image``: the label mask of a training sample drawn at random (seeded);
- ``nearest neighbour``: the label mask of the training sample whose features lie nearest (L2 over the
  whole feature window);
- ``tdoa``: the training footprint at the floor point the first impact's arrival-time differences give
  (``boombox_rs.locate_first_impact``, the service's TDoA locator), with the wave speed fitted on the
  training split against the drops' resting centres;
- ``mean image (rgb)`` / ``mean image (depth)``: the per-pixel mean training image through a network's
  mask rule (the paper's networks' "learnt the mean" floor).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
from tqdm import tqdm

import boombox_rs
from boombox.timing import pair_delays

#: Height of the blocks drawn by the baselines: the data set's blocks lie 2.5 cm high.
BLOCK_HEIGHT = 0.025


class BaselineError(ValueError):
    """A baseline that cannot be made from the data given."""


def mean_footprint(data: Any, train: Sequence[int] | np.ndarray) -> tuple[float, float]:
    """(length, width) m of the training label masks' min-area rectangles, averaged."""
    camera = data.camera
    sizes = []
    for i in np.asarray(train, dtype=np.int64):
        pose = boombox_rs.pose_from_mask(np.ascontiguousarray(data.mask[i], dtype=np.uint8), camera=camera)
        if pose is not None:
            sizes.append((float(pose["length"]), float(pose["width"])))
    if not sizes:
        raise BaselineError("the baselines need training labels with a block, got none")
    length, width = np.mean(np.asarray(sizes), axis=0)
    return float(length), float(width)


def block_mask(data: Any, x: float, y: float, yaw: float, footprint: tuple[float, float]) -> np.ndarray:
    """The clean mask of a block of ``footprint`` lying at (x, y) turned by ``yaw``, kept on the floor."""
    length, width = footprint
    g = data.geometry
    # The half extents of the turned footprint along x and y: its centre stays that far from the walls.
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    half_x, half_y = (length * c + width * s) / 2, (length * s + width * c) / 2
    x = float(np.clip(x, -max(g.length / 2 - half_x, 0.0), max(g.length / 2 - half_x, 0.0)))
    y = float(np.clip(y, -max(g.width / 2 - half_y, 0.0), max(g.width / 2 - half_y, 0.0)))
    images = boombox_rs.render(
        [x, y, BLOCK_HEIGHT / 2],
        [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)],
        size=[length, width, BLOCK_HEIGHT],
        noise=False,
        camera=data.camera,
        geometry=g,
    )
    return np.asarray(images["mask"], dtype=np.uint8)


def _truths(data: Any, indices: np.ndarray) -> np.ndarray:
    rows = [data.samples[int(i)].get("truth") for i in indices]
    if any(t is None for t in rows):
        raise BaselineError("this baseline needs the training drops' true poses; the data set has none for some")
    return np.array([[t["x"], t["y"], t["yaw"]] for t in rows], dtype=np.float64)


def average_box(data: Any, train: np.ndarray, footprint: tuple[float, float]) -> np.ndarray:
    """The ``average box`` mask (see the module doc)."""
    t = _truths(data, train)
    yaw = 0.5 * math.atan2(float(np.sin(2 * t[:, 2]).mean()), float(np.cos(2 * t[:, 2]).mean()))
    return block_mask(data, float(t[:, 0].mean()), float(t[:, 1].mean()), yaw, footprint)


def nearest_neighbours(data: Any, train: np.ndarray, indices: np.ndarray, *, chunk: int = 256) -> np.ndarray:
    """For each of ``indices``, the training sample whose features are nearest in L2."""

    def flat(idx: np.ndarray) -> np.ndarray:
        return np.asarray(data.features[np.sort(idx)], dtype=np.float32).reshape(len(idx), -1)

    order = np.sort(train)
    best_d = np.full(len(indices), np.inf)
    best = np.zeros(len(indices), dtype=np.int64)
    queries = flat(indices)[np.argsort(np.argsort(indices))]
    q2 = (queries.astype(np.float64) ** 2).sum(axis=1)
    for a in range(0, len(order), chunk):
        block = flat(order[a : a + chunk])
        d = q2[:, None] - 2.0 * queries.astype(np.float64) @ block.T.astype(np.float64)
        d += (block.astype(np.float64) ** 2).sum(axis=1)[None]
        k = d.argmin(axis=1)
        better = d[np.arange(len(indices)), k] < best_d
        best_d[better] = d[np.arange(len(indices)), k][better]
        best[better] = order[a + k[better]]
    return best


def tdoa_points(data: Any, train: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, float]:
    """The first impact's floor point [N, 2] of each of ``indices`` and the wave speed (m/s) fitted on the
    training drops' delays against their resting centres."""
    box = data.box
    rate = data.feature_config.sample_rate
    onset = data.audio_margin + data.feature_config.pre_roll_samples
    config = boombox_rs.FirstImpactConfig()
    fit = np.asarray(train, dtype=np.int64)
    truth = _truths(data, fit)[:, :2]
    delays = np.ascontiguousarray(pair_delays(data, fit)["delay"])
    speed = boombox_rs.fit_wave_speed(box.mics, np.ascontiguousarray(truth), delays, rate, geometry=box.geometry)
    located = boombox_rs.FirstImpactConfig.from_dict(config.to_dict() | {"speed_m_s": float(speed)})
    points = [
        boombox_rs.locate_first_impact(np.asarray(data.audio[int(i)]), 0, onset, rate, box=box, config=located)
        for i in indices
    ]
    return np.array([[p["x"], p["y"]] for p in points], dtype=np.float64).reshape(-1, 2), float(speed)


def baseline_masks(
    data: Any,
    train: Sequence[int] | np.ndarray,
    indices: Sequence[int] | np.ndarray,
    *,
    mean_image_masks: Callable[[], dict[str, np.ndarray]] | None = None,
    seed: int = 0,
    fit_limit: int = 2000,
) -> dict[str, Callable[[int], np.ndarray]]:
    """Each baseline as a function from a held-out sample's position in ``indices`` to its mask.
    ``mean_image_masks`` gives the two mean-image masks (they need a network's mask rule); the TDoA speed is
    fitted on at most ``fit_limit`` training drops (seeded)."""
    train = np.asarray(train, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    footprint = mean_footprint(data, train[:fit_limit])
    centre = block_mask(data, 0.0, 0.0, 0.0, footprint)
    average = average_box(data, train, footprint)
    rng = np.random.default_rng(seed)
    random_pick = rng.choice(train, size=len(indices))
    nearest = nearest_neighbours(data, train, indices)
    fit = np.sort(rng.choice(train, size=min(fit_limit, len(train)), replace=False))
    points, _ = tdoa_points(data, fit, indices)
    out: dict[str, Callable[[int], np.ndarray]] = {
        "centre of bin": lambda k: centre,
        "average box": lambda k: average,
        "random training image": lambda k: np.asarray(data.mask[int(random_pick[k])], dtype=np.uint8),
        "nearest neighbour": lambda k: np.asarray(data.mask[int(nearest[k])], dtype=np.uint8),
        "tdoa": lambda k: block_mask(data, float(points[k, 0]), float(points[k, 1]), 0.0, footprint),
    }
    if mean_image_masks is not None:
        for name, mask in mean_image_masks().items():
            out[name] = _constant(mask)
    return out


def _constant(mask: np.ndarray) -> Callable[[int], np.ndarray]:
    """The mask of every sample: ``mask``."""
    return lambda k: mask


def baseline_records(
    evaluator: Any, masks: dict[str, Callable[[int], np.ndarray]], indices: Iterable[int], *, progress: bool = True
) -> dict[str, list[dict[str, Any]]]:
    """Per-sample metrics of every baseline of ``masks`` on ``indices``."""
    indices = list(indices)
    return {
        name: [
            evaluator.score(mask_of(k), int(i))
            for k, i in enumerate(tqdm(indices, desc=name, disable=not progress, leave=False))
        ]
        for name, mask_of in masks.items()
    }
