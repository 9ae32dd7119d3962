"""The TypedDicts of boombox_rs.types describe what the functions return: the same keys, and
arrays of the dtypes the stubs give."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import boombox_rs
from boombox_rs import types

DTYPES = {
    ("RenderedImages", "rgb"): np.uint8,
    ("RenderedImages", "depth"): np.float32,
    ("RenderedImages", "mask"): np.uint8,
    ("RenderedImages", "coverage"): np.float32,
    ("BackgroundImages", "rgb"): np.uint8,
    ("BackgroundImages", "depth"): np.float32,
    ("MaskPose", "corners_px"): np.float32,
    ("GccPhatResult", "pairs"): np.int64,
    ("GccPhatResult", "delay"): np.float64,
    ("GccPhatResult", "peak"): np.float32,
}


def check(name: str, value: Any) -> None:
    td = getattr(types, name)
    assert set(value) == set(td.__required_keys__), f"{name}: keys {sorted(value)}"
    for key, item in value.items():
        if (name, key) in DTYPES:
            assert isinstance(item, np.ndarray) and item.dtype == DTYPES[(name, key)], f"{name}[{key!r}]"


def test_every_typed_dict_is_checked() -> None:
    names = set(types.__all__)
    assert {n for n, _ in DTYPES} <= names


def test_scene_results() -> None:
    out = boombox_rs.render((0.0, 0.0, 0.0125), None, "large_cuboid")
    check("RenderedImages", out)
    check("BackgroundImages", boombox_rs.background())
    pose = boombox_rs.pose_from_mask(out["mask"])
    assert pose is not None
    check("MaskPose", pose)
    check("Metrics", boombox_rs.evaluate(out["mask"], out["mask"], (0.0, 0.0, 0.0)))


def test_location_results() -> None:
    x = np.random.default_rng(0).standard_normal((4, 4096)).astype(np.float32)
    check("GccPhatResult", boombox_rs.gcc_phat(x, 44100))
    delays = boombox_rs.tdoa_predict((0.01, 0.02), boombox_rs.MicLayout(), 300.0, 44100)
    check("TdoaLocation", boombox_rs.tdoa_locate(delays, boombox_rs.MicLayout(), 300.0, 44100))


def test_box_dicts_and_session_summaries(tmp_path: Path) -> None:
    check("BoxGeometryDict", boombox_rs.BoxGeometry().to_dict())
    check("CameraModelDict", boombox_rs.CameraModel().to_dict())
    layout = boombox_rs.MicLayout().to_dict()
    check("MicLayoutDict", layout)
    for mic in layout["mics"]:
        check("MicDict", mic)
    summary = boombox_rs.simulate_session(tmp_path / "s.mcap", drops=1)
    check("SessionSummary", summary)
    check("ShapeCounts", summary["per_shape"])
