"""The scene and location functions compute for the box they are given, not silently for the
paper's bin: a render seen by a custom camera unprojects back to its pose through that camera
(and not through the default one), and TDoA location on a custom bin finds the point again."""

from __future__ import annotations

import math

import numpy as np
import pytest

import boombox_rs
from boombox_rs import BoxConfig, BoxGeometry, CameraModel, MicLayout, SceneError

# A camera at the default height that sees a 40 x 30 cm area: the default bin's floor fills only
# part of its image, so unprojecting its pixels through the default camera scales x and y.
WIDE = CameraModel.cropped_to_floor(BoxGeometry(length=0.4, width=0.3), height=0.42, size=128)
X, Y, YAW = 0.06, -0.03, 0.4


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def yaw_error_deg(a: float, b: float) -> float:
    d = (a - b) % math.pi
    return math.degrees(min(d, math.pi - d))


def test_render_then_pose_from_mask_through_the_same_camera_gives_the_pose_back() -> None:
    out = boombox_rs.render((X, Y, 0.0125), yaw_quat(YAW), "large_cuboid", noise=False, camera=WIDE)
    pose = boombox_rs.pose_from_mask(out["mask"], camera=WIDE)
    assert pose is not None
    assert abs(pose["x"] - X) < 0.003 and abs(pose["y"] - Y) < 0.003
    assert yaw_error_deg(pose["yaw"], YAW) < 3.0
    assert pose["length"] == pytest.approx(0.10, abs=0.006)
    # Through the default camera the same pixels land elsewhere: x scaled by 0.26 / 0.4.
    wrong = boombox_rs.pose_from_mask(out["mask"])
    assert wrong is not None
    assert wrong["x"] == pytest.approx(pose["x"] * 0.26 / 0.4, abs=0.002)
    assert abs(wrong["x"] - X) > 0.015
    assert wrong["length"] < 0.08
    # The default camera and the paper's bin, given explicitly, are what the defaults are.
    default = boombox_rs.render((X, Y, 0.0125), yaw_quat(YAW), "large_cuboid", noise=False)
    explicit = boombox_rs.render(
        (X, Y, 0.0125), yaw_quat(YAW), "large_cuboid", noise=False, camera=CameraModel(), geometry=BoxGeometry()
    )
    for key in ("rgb", "depth", "mask", "coverage"):
        np.testing.assert_array_equal(default[key], explicit[key])
    assert not np.array_equal(default["mask"], out["mask"])


def test_evaluate_scores_through_the_camera_given() -> None:
    mask = boombox_rs.render((X, Y, 0.0125), yaw_quat(YAW), "large_cuboid", noise=False, camera=WIDE)["mask"]
    right = boombox_rs.evaluate(mask, mask, (X, Y, YAW), camera=WIDE)
    assert right["localized"] and right["centre_error_cm"] is not None and right["centre_error_cm"] < 0.3
    wrong = boombox_rs.evaluate(mask, mask, (X, Y, YAW))
    assert wrong["centre_error_cm"] is not None and wrong["centre_error_cm"] > 1.5


def test_image_sizes_follow_the_camera_and_the_bin_follows_the_geometry() -> None:
    small = CameraModel(width=96, height_px=64, cx=48.0, cy=32.0, fx=150.0, fy=170.0)
    out = boombox_rs.render((0.0, 0.0, 0.0125), camera=small)
    assert out["rgb"].shape == (64, 96, 3) and out["mask"].shape == (64, 96)
    assert boombox_rs.background(camera=small)["depth"].shape == (64, 96)
    assert boombox_rs.pose_from_mask(out["mask"], camera=small) is not None
    with pytest.raises(SceneError, match=r"mask has shape \[64, 96\]: expected \[128, 128\]"):
        boombox_rs.pose_from_mask(out["mask"])
    # The wide camera sees the walls of the paper's bin inside its image; a 40 x 30 cm bin's
    # floor fills it.
    paper = boombox_rs.background(camera=WIDE)["depth"]
    big = boombox_rs.background(camera=WIDE, geometry=BoxGeometry(length=0.4, width=0.3))["depth"]
    floor_mm = 420.0
    assert np.isclose(big, floor_mm, atol=1.0).mean() > 0.95
    assert np.isclose(paper, floor_mm, atol=1.0).mean() < 0.7


def test_tdoa_on_a_custom_bin_finds_the_point_again() -> None:
    big = BoxGeometry(length=0.4, width=0.3)
    point, speed, sr = (0.1, 0.05), 300.0, 44100
    delays = boombox_rs.tdoa_predict(point, MicLayout(), speed, sr, geometry=big)
    np.testing.assert_array_equal(delays, boombox_rs.tdoa_predict(point, MicLayout().unfolded(big), speed, sr))
    loc = boombox_rs.tdoa_locate(delays, MicLayout(), speed, sr, geometry=big)
    assert abs(loc["x"] - point[0]) < 0.002 and abs(loc["y"] - point[1]) < 0.002 and loc["rms_error"] < 0.05
    # The same delays located with the paper's bin (its mics unfolded on its walls) miss the point
    # and fit badly.
    off = boombox_rs.tdoa_locate(delays, MicLayout(), speed, sr)
    assert math.hypot(off["x"] - point[0], off["y"] - point[1]) > 0.008 and off["rms_error"] > 0.5
    points = np.array([[0.1, 0.05], [-0.15, 0.1], [0.0, -0.12]])
    measured = np.stack([boombox_rs.tdoa_predict(tuple(p), MicLayout(), speed, sr, geometry=big) for p in points])
    fitted = boombox_rs.fit_wave_speed(MicLayout(), points, measured, sr, geometry=big)
    assert fitted == pytest.approx(speed, rel=1e-6)
    with pytest.raises(TypeError, match="mics must be a MicLayout or an \\[M, 2\\] float64 array, got str"):
        boombox_rs.tdoa_predict(point, "mics", speed, sr)  # type: ignore[arg-type]


def test_a_simulated_drop_unprojects_through_its_configs_camera() -> None:
    config = BoxConfig.from_dict({"box": {"camera": WIDE.to_dict()}})
    drop = boombox_rs.simulate_drop(3, "large_cuboid", config)
    truth = drop["pose"]
    pose = boombox_rs.pose_from_mask(drop["mask"], camera=config.camera)
    assert pose is not None
    assert math.hypot(pose["x"] - truth["x"], pose["y"] - truth["y"]) < 0.005
    wrong = boombox_rs.pose_from_mask(drop["mask"])
    assert wrong is not None
    assert wrong["length"] < 0.8 * pose["length"]
