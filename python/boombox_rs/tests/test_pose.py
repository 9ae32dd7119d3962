"""The pose head for Python: a pose network's output decoded and drawn as the service does it, the box's
mirror images, and the first-impact locator the service's TDoA mode and the TDoA baseline run."""

from __future__ import annotations

import math

import numpy as np
import pytest

import boombox_rs
from boombox_rs import BoxDescription, BoxGeometry, ConfigError, MicLayout


def output(x: float, y: float, var: float, yaw2: float, yaw4: float, shape: list[float], up: list[float]) -> np.ndarray:
    return np.array(
        [x, y, var, math.cos(yaw2), math.sin(yaw2), math.cos(yaw4), math.sin(yaw4), *shape, *up], dtype=np.float32
    )


def test_the_layout_is_the_rust_one() -> None:
    assert boombox_rs.POSE_ENTRIES[:3] == ["x", "y", "var_xy"] and len(boombox_rs.POSE_ENTRIES) == 13


def test_a_lying_cuboid_decodes_and_draws_where_it_was_said_to_be() -> None:
    out = output(0.04, -0.02, 1e-4, 2 * 0.5, 0.0, [0.0, 0.1, 0.9], [0.1, 0.1, 0.8])
    drawn = boombox_rs.render_pose(out)
    assert drawn["shape"] == "large_cuboid" and drawn["up"] == "+z"  # +y and +z look alike: named by z
    assert drawn["x"] == pytest.approx(0.04, abs=1e-7) and drawn["yaw"] == pytest.approx(0.5, abs=1e-6)
    assert drawn["sigma_m"] == pytest.approx(0.01, rel=1e-5) and drawn["footprint"] == pytest.approx([0.1, 0.025])
    assert drawn["shape_probability"] == pytest.approx(0.9, abs=1e-6)
    assert drawn["confidence"] == pytest.approx(
        drawn["localization_probability"] * drawn["shape_probability"], rel=1e-12
    )
    mask = drawn["mask"]
    assert mask.shape == (128, 128) and mask.dtype == np.uint8
    pose = boombox_rs.pose_from_mask(mask)
    assert (
        pose is not None
        and pose["x"] == pytest.approx(0.04, abs=0.002)
        and pose["length"] == pytest.approx(0.1, abs=0.005)
    )
    assert drawn["rgb"].shape == (128, 128, 3) and drawn["depth"].min() == pytest.approx(420.0 - 25.0, abs=0.5)
    # decode_pose says the same without the images.
    decoded = boombox_rs.decode_pose(out)
    assert decoded == {k: v for k, v in drawn.items() if k in decoded}


def test_a_custom_layout_and_box_are_read() -> None:
    out = output(0.0, 0.0, 4e-4, 0.0, 4 * 0.3, [1.0, 0.0, 0.0], [1 / 3, 1 / 3, 1 / 3])
    layout = list(boombox_rs.POSE_ENTRIES)
    order = [1, 0, *range(2, 13)]
    decoded = boombox_rs.decode_pose(out[order], layout=[layout[i] for i in order])
    assert decoded["shape"] == "cube" and decoded["yaw"] == pytest.approx(0.3, abs=1e-6)
    big = BoxDescription(blocks={"cube": [0.04, 0.04, 0.04]})
    wide = boombox_rs.decode_pose(out, box=big)
    assert wide["size"] == [0.04, 0.04, 0.04]
    assert wide["localization_probability"] > decoded["localization_probability"]
    with pytest.raises(ConfigError, match='"x" appears twice'):
        boombox_rs.decode_pose(out, layout=["x"] * 13)
    with pytest.raises(boombox_rs.BoomboxError, match="12 values"):
        boombox_rs.decode_pose(out[:12])


def test_mirrors_of_the_default_box_swap_the_opposite_mics() -> None:
    box = BoxDescription()
    assert boombox_rs.mirror_channels(box, "x") == [2, 1, 0, 3]
    assert boombox_rs.mirror_channels(box, "y") == [0, 3, 2, 1]
    skewed = BoxDescription(mics=MicLayout(mics=[{}, {"along": 0.03}, {}, {}]))
    assert boombox_rs.mirror_channels(skewed, "x") is None
    with pytest.raises(boombox_rs.BoomboxError, match='axis must be "x" or "y"'):
        boombox_rs.mirror_channels(box, "z")


def test_the_first_impact_locator_finds_a_simulated_drop_near_its_first_impact() -> None:
    drop = boombox_rs.simulate_drop(seed=3, shape="cube")
    audio, rate = drop["audio"], drop["sample_rate"]
    onset = boombox_rs.detect_events(audio, rate)[0].onset
    config = boombox_rs.FirstImpactConfig()
    assert config.to_dict() == {
        "speed_m_s": 180.0,
        "band_hz": [300.0, 12000.0],
        "window_samples": 4096,
        "pre_samples": 64,
        "grid_m": 0.002,
    }
    delays = boombox_rs.first_impact_delays(audio, 0, onset, rate)
    assert delays["pairs"].shape == (6, 2) and np.all(np.isfinite(delays["delay"]))
    point = boombox_rs.locate_first_impact(audio, 0, onset, rate)
    first = drop["impacts"]["point"][0]
    # Centimetres off on this box (dispersion), but on the floor and nearer the impact than the far corner.
    g = BoxGeometry()
    assert abs(point["x"]) <= g.length / 2 and abs(point["y"]) <= g.width / 2
    assert math.hypot(point["x"] - first[0], point["y"] - first[1]) < 0.1
    # A later start of the same audio moves nothing.
    later = boombox_rs.locate_first_impact(audio[:, 1000:], 1000, onset, rate)
    assert later == point
    with pytest.raises(boombox_rs.ConfigError, match="window_samples 100"):
        boombox_rs.FirstImpactConfig(window_samples=100)
