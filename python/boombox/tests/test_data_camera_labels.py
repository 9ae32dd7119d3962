"""``camera_label``: the shape and pose a rendered label frame shows (its mask as the builder makes it),
and no label where the frame shows no block. ``test_data_recordings`` checks the labels of whole
simulated sessions against the simulator's truth."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import boombox_rs
from boombox.data import camera_label
from boombox.data.build import masks_from_depth

BOX = boombox_rs.BoxDescription()
FLOOR = boombox_rs.background()["depth"].astype(np.float32)


def about_z(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def times(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


X_UP = (math.cos(-math.pi / 4), 0.0, math.sin(-math.pi / 4), 0.0)  # about y: the block's +x points up


def label(position: tuple[float, float, float], rotation: tuple[float, ...], **render: Any) -> Any:
    images = boombox_rs.render(position, rotation, **render)
    depth = images["depth"].astype(np.float32)
    return camera_label(masks_from_depth(depth, FLOOR, 10.0), depth, FLOOR, BOX)


@pytest.mark.parametrize(
    ("shape", "up", "face", "yaw"),
    [
        ("small_cuboid", None, "+z", 0.6),
        ("large_cuboid", None, "+z", 2.5),
        ("cube", None, "+z", 0.3),
        ("small_cuboid", X_UP, "+x", 0.4),  # on its end: a cube's footprint, twice its height
        ("large_cuboid", X_UP, "+x", 0.2),
    ],
)
def test_a_resting_block_is_read_back(shape: str, up: tuple[float, ...] | None, face: str, yaw: float) -> None:
    size = BOX.blocks[shape]
    height = size[0] if up is not None else size[2]
    rotation = times(about_z(yaw), up) if up is not None else about_z(yaw)
    x, y = 0.03, -0.02
    found = label((x, y, height / 2), rotation, shape=shape, seed=1)
    assert found is not None
    got_shape, truth = found
    assert (got_shape, truth["face_up"], truth["leaning"]) == (shape, face, False)
    assert math.hypot(truth["x"] - x, truth["y"] - y) < 0.004, truth
    period = boombox_rs.yaw_period(shape, face, blocks=BOX.blocks)
    d = (truth["yaw"] - yaw) % period
    assert math.degrees(min(d, period - d)) < 5.0, truth


def test_no_block_no_label() -> None:
    empty = np.zeros_like(FLOOR, dtype=np.uint8)
    assert camera_label(empty, FLOOR, FLOOR, BOX) is None
    # something far taller than any block (a hand in view): an implausible height
    assert label((0.0, 0.0, 0.1), about_z(0.0), size=(0.06, 0.05, 0.2), noise=False) is None
    # a footprint no block has (a slab): no shape fits
    assert label((0.0, 0.0, 0.0125), about_z(0.0), size=(0.2, 0.12, 0.025), noise=False) is None
    # a block with no depth reading in the mask
    mask = np.zeros_like(FLOOR, dtype=np.uint8)
    mask[60:70, 60:70] = 1
    assert camera_label(mask, np.zeros_like(FLOOR), FLOOR, BOX) is None
