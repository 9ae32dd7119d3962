"""Labels from the camera: the pose and shape of a recorded drop read from its own label frame, for
sessions without the simulator's truth.

The rule (``camera_label``), on the builder's mask (depth above the empty floor) and the frame's depth:

- **top**: the block's height above the floor, mm: the median height (empty floor's depth less the
  frame's) of the mask's pixels higher than half the mask's 95th-percentile height — its top face, not
  the sides the camera sees in perspective;
- **footprint**: ``boombox_rs.pose_from_mask`` of the mask through the box's camera, unprojected at
  half the top (the block's centre);
- **shape**: ``boombox_rs.guess_shape`` of the footprint against the box's blocks; when the top fits
  none of that block's extents but fits one of other blocks whose footprint fits too (``MIN_FIT``; a
  small cuboid standing on its end shows a cube's footprint), the one of those whose footprint
  ``guess_shape`` fits best;
- **face up**: the block's extent nearest the top is the vertical one; the face is ``+`` that axis
  (``+z``, then ``+y``, then ``+x`` among equal extents: ``guess_shape``'s order). The camera cannot tell a
  face from its opposite, nor faces of equal extents apart, and the pose network does not ask it to
  (``PoseTargets``: the axis, and the axes alike to it);
- **leaning**: the top fits no extent of the block: farther than ``height_tolerance`` (relative, and at
  least ``MIN_TOLERANCE_MM``) from each;
- **centre and yaw**: ``pose_from_mask`` unprojected at half the vertical extent (the block's centre, as
  the simulator's truth and ``boombox_rs.evaluate`` place it), or at half the top when leaning.

No label (``None``) when the mask holds no block with a depth reading, the top is implausible (higher than
``MAX_HEIGHT_FACTOR`` times the largest block extent: a hand, the camera's view blocked), or the footprint
is no block's (``guess_shape``'s fit below ``MIN_FIT``: two blocks, a hand, a shadow in the depth).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

import boombox_rs

DEFAULT_HEIGHT_TOLERANCE = 0.1
"""An extent fits the measured top within this fraction of it (``build_dataset(height_tolerance=)``)."""
MIN_TOLERANCE_MM = 3.0
"""... and within at least this many mm (the depth camera's noise on a 25 mm block)."""
MAX_HEIGHT_FACTOR = 1.5
"""A top higher than this times the box's largest block extent is no block lying in the bin."""
MIN_FIT = 0.5
"""The least ``guess_shape`` fit of a labelled footprint (0.5: the footprint's sides a factor 2 off)."""
# guess_shape's order among faces of equal extents: +z, +y, +x.
_AXIS_ORDER = (2, 1, 0)


def top_height_mm(mask: np.ndarray, depth: np.ndarray, background_depth: np.ndarray) -> float | None:
    """The block's top above the floor, mm (see the module doc); None without a depth reading in the mask."""
    inside = mask.astype(bool) & np.isfinite(depth) & (depth > 0)
    heights = (background_depth - depth)[inside].astype(np.float64)
    if len(heights) == 0:
        return None
    top = heights[heights >= 0.5 * np.percentile(heights, 95)]
    return float(np.median(top))


def _fits(top_mm: float, extent_m: float, tolerance: float) -> bool:
    extent_mm = 1000.0 * extent_m
    return abs(top_mm - extent_mm) <= max(tolerance * extent_mm, MIN_TOLERANCE_MM)


def _shape(
    length: float, width: float, top_mm: float, blocks: Mapping[str, tuple[float, float, float]], tolerance: float
) -> tuple[str, float] | None:
    """The block of a footprint and top (the module doc's rule) and guess_shape's fit of its footprint."""
    guess = boombox_rs.guess_shape(length, width, blocks=blocks)
    if guess is None:
        return None
    shape, fit = str(guess["shape"]), float(guess["fit"])
    if any(_fits(top_mm, e, tolerance) for e in blocks[shape]):
        return shape, fit
    # The footprint of each block alone: guess_shape against a box whose blocks are all that one.
    others = []
    for name, size in blocks.items():
        if name != shape and any(_fits(top_mm, e, tolerance) for e in size):
            alone = boombox_rs.guess_shape(length, width, blocks={n: size for n in blocks})
            if alone is not None and alone["fit"] >= MIN_FIT:
                others.append((float(alone["fit"]), name))
    if others:
        best_fit, best = max(others)
        return best, best_fit
    return shape, fit


def camera_label(
    mask: np.ndarray,
    depth: np.ndarray,
    background_depth: np.ndarray,
    box: boombox_rs.BoxDescription,
    *,
    height_tolerance: float = DEFAULT_HEIGHT_TOLERANCE,
) -> tuple[str, dict[str, Any]] | None:
    """The shape and truth ``{x, y, yaw, face_up, leaning}`` a label frame shows (mask [H, W] 1 = block,
    depth [H, W] mm, the empty floor's depth [H, W] mm), or None when it shows no block (module doc)."""
    blocks = box.blocks
    top = top_height_mm(mask, depth, background_depth)
    largest = max(max(size) for size in blocks.values())
    if top is None or not 0.0 < top <= MAX_HEIGHT_FACTOR * 1000.0 * largest:
        return None
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    camera = box.camera
    unproject = min(top / 2000.0, 0.5 * camera.to_dict()["height"])
    pose = boombox_rs.pose_from_mask(m, height=unproject, camera=camera)
    if pose is None:
        return None
    found = _shape(float(pose["length"]), float(pose["width"]), top, blocks, height_tolerance)
    if found is None or found[1] < MIN_FIT:
        return None
    shape = found[0]
    size = blocks[shape]
    axis = min(_AXIS_ORDER, key=lambda k: (round(abs(top - 1000.0 * size[k]), 9), _AXIS_ORDER.index(k)))
    leaning = not _fits(top, size[axis], height_tolerance)
    if not leaning and abs(size[axis] / 2.0 - unproject) > 1e-6:
        pose = boombox_rs.pose_from_mask(m, height=size[axis] / 2.0, camera=camera)
        assert pose is not None  # the same mask
    truth = {
        "x": float(pose["x"]),
        "y": float(pose["y"]),
        "yaw": float(pose["yaw"]),
        "face_up": "+" + "xyz"[axis],
        "leaning": bool(leaning),
    }
    return shape, truth
