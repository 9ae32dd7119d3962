"""Rendering, mask -> pose and the metrics: shapes, determinism, and poses checked against an
independent pinhole model of the default camera (the 26 x 15.5 cm floor fills the 128 x 128 image
from 0.42 m up)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import boombox_rs
from boombox_rs import SceneError

L, W, CAM_H, N = 0.26, 0.155, 0.42, 128
FX = (N / 2) * CAM_H / (L / 2)  # the floor's x = +L/2 maps to u = 128
FY = (N / 2) * CAM_H / (W / 2)
PX_X = L / N  # one pixel on the floor, metres
PX_Y = W / N


def project(x: float, y: float, z: float) -> tuple[float, float]:
    """Pixel (u, v) of a box-frame point: u grows with x, v with -y, pixel centres at half-integers."""
    return N / 2 + FX * x / (CAM_H - z), N / 2 - FY * y / (CAM_H - z)


def unproject(u: float, v: float, z: float) -> tuple[float, float]:
    return (u - N / 2) * (CAM_H - z) / FX, -(v - N / 2) * (CAM_H - z) / FY


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def yaw_diff(a: float, b: float, period: float) -> float:
    d = (a - b) % period
    return math.degrees(min(d, period - d))


def test_render_shapes_and_dtypes() -> None:
    out = boombox_rs.render((0.01, -0.02, 0.0125), yaw_quat(0.3), "small_cuboid")
    assert set(out) == {"rgb", "depth", "mask", "coverage"}
    assert out["rgb"].shape == (N, N, 3) and out["rgb"].dtype == np.uint8
    assert out["depth"].shape == (N, N) and out["depth"].dtype == np.float32
    assert out["mask"].shape == (N, N) and out["mask"].dtype == np.uint8
    assert out["coverage"].shape == (N, N) and out["coverage"].dtype == np.float32
    assert set(np.unique(out["mask"])) <= {0, 1}
    assert 0.0 <= out["coverage"].min() and out["coverage"].max() <= 1.0


def test_render_is_deterministic_in_the_seed() -> None:
    args = ((0.02, 0.01, 0.0125), yaw_quat(1.0), "large_cuboid")
    a, b = boombox_rs.render(*args, seed=5), boombox_rs.render(*args, seed=5)
    for key in a:
        assert a[key].tobytes() == b[key].tobytes(), key
    c = boombox_rs.render(*args, seed=6)
    assert a["rgb"].tobytes() != c["rgb"].tobytes()
    assert np.array_equal(a["mask"], c["mask"])  # the geometry does not depend on the sensor noise
    # Without the sensor's noise only the wood grain's phases still come from the seed.
    quiet = [boombox_rs.render(*args, seed=s, noise=False) for s in (1, 2)]
    assert quiet[0]["depth"].tobytes() == quiet[1]["depth"].tobytes()
    assert np.array_equal(quiet[0]["mask"], a["mask"])
    assert np.abs(quiet[0]["rgb"].astype(int) - quiet[1]["rgb"].astype(int)).max() < 40
    floor = a["coverage"] == 0
    assert np.array_equal(quiet[0]["rgb"][floor], boombox_rs.background()["rgb"][floor])


def test_depth_is_z_distance_in_millimetres() -> None:
    bg = boombox_rs.background()
    assert bg["rgb"].shape == (N, N, 3) and bg["depth"].shape == (N, N)
    np.testing.assert_allclose(bg["depth"], 1000 * CAM_H, atol=1e-3)
    out = boombox_rs.render((0.0, 0.0, 0.0125), None, "cube", noise=False)
    u, v = project(0.0, 0.0, 0.025)
    assert out["depth"][int(v), int(u)] == pytest.approx(1000 * (CAM_H - 0.025), abs=0.01)
    assert out["mask"][int(v), int(u)] == 1
    # Far from the block the image is the background.
    assert np.array_equal(out["rgb"][:10], bg["rgb"][:10])
    # Right below the camera the cube shows only its top face: a 2.5 cm square seen from 0.395 m.
    expected_area = (0.025 * FX / (CAM_H - 0.025)) * (0.025 * FY / (CAM_H - 0.025))
    assert out["coverage"].sum() == pytest.approx(expected_area, rel=0.01)


def test_size_overrides_shape_and_matches_the_named_shape() -> None:
    pos, rot = (0.03, 0.02, 0.0125), yaw_quat(0.4)
    named = boombox_rs.render(pos, rot, "large_cuboid", noise=False)
    sized = boombox_rs.render(pos, rot, size=(0.10, 0.025, 0.025), noise=False)
    assert np.array_equal(named["rgb"], sized["rgb"])
    default = boombox_rs.render(pos, rot, noise=False)
    cube = boombox_rs.render(pos, rot, "cube", noise=False)
    assert np.array_equal(default["mask"], cube["mask"])
    with pytest.raises(ValueError, match="either shape or size"):
        boombox_rs.render(pos, rot, "cube", size=(0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match='unknown shape "sphere"'):
        boombox_rs.render(pos, rot, "sphere")  # type: ignore[arg-type]


def test_render_rejects_bad_poses_with_the_rust_message() -> None:
    with pytest.raises(SceneError, match="rotation 0 is out of range: expected a finite quaternion"):
        boombox_rs.render((0.0, 0.0, 0.0125), (0.0, 0.0, 0.0, 0.0))
    with pytest.raises(SceneError, match="size.y -0.01 is out of range"):
        boombox_rs.render((0.0, 0.0, 0.0125), None, size=(0.05, -0.01, 0.02))
    with pytest.raises(ValueError, match=r"position \(x, y, z, m\) must be 3 numbers, got 2"):
        boombox_rs.render((0.0, 0.0))
    # numpy inputs are fine.
    out = boombox_rs.render(np.array([0.0, 0.0, 0.0125]), np.array([1.0, 0, 0, 0]), "cube")
    assert out["mask"].sum() > 0


@pytest.mark.parametrize(
    ("x", "y", "yaw"),
    [(0.0, 0.0, 0.3), (0.05, -0.03, 1.2), (-0.07, 0.035, 2.6), (0.02, 0.04, 0.0)],
)
def test_pose_from_mask_recovers_the_rendered_pose(x: float, y: float, yaw: float) -> None:
    out = boombox_rs.render((x, y, 0.0125), yaw_quat(yaw), "large_cuboid", seed=3)
    pose = boombox_rs.pose_from_mask(out["mask"])
    assert pose is not None
    assert abs(pose["x"] - x) < 1.0 * PX_X and abs(pose["y"] - y) < 1.0 * PX_Y, (pose["x"], pose["y"])
    assert yaw_diff(pose["yaw"], yaw, math.pi) < 3.0
    assert 0.0 <= pose["yaw"] < math.pi
    assert pose["corners_px"].shape == (4, 2) and pose["corners_px"].dtype == np.float32
    # The pixel rectangle's centre is near the projection of the block's centre at half height.
    u, v = project(x, y, 0.0125)
    cu, cv = pose["corners_px"].mean(axis=0)
    assert abs(cu - u) < 1.5 and abs(cv - v) < 1.5
    # Its sides: the top face, magnified by (H - h/2) / (H - h) when unprojected at half height h/2,
    # plus the sides that face the camera (up to h * offset / H off-centre), less about a pixel (the
    # rectangle runs through outline pixel centres).
    grow = (CAM_H - 0.0125) / (CAM_H - 0.025)
    side = 0.025 * math.hypot(x, y) / (CAM_H - 0.025)
    assert 0.10 * grow - 1.5 * PX_X < pose["length"] < 0.10 * grow + side + 1.5 * PX_X
    assert 0.025 * grow - 1.5 * PX_Y < pose["width"] < 0.025 * grow + side + 1.5 * PX_Y
    assert pose["area_px"] == pytest.approx(out["mask"].sum(), rel=0.25)


def test_pose_from_mask_of_a_drawn_rectangle() -> None:
    mask = np.zeros((N, N), np.uint8)
    r0, r1, c0, c1 = 40, 52, 30, 70  # rows [40, 52), cols [30, 70): wide, so the long side is along x
    mask[r0:r1, c0:c1] = 1
    pose = boombox_rs.pose_from_mask(mask.astype(bool))
    assert pose is not None
    # The outline pixel centres span [c0 + 0.5, c1 - 0.5] x [r0 + 0.5, r1 - 0.5].
    u, v = (c0 + c1) / 2, (r0 + r1) / 2
    ex, ey = unproject(u, v, 0.0125)
    assert pose["x"] == pytest.approx(ex, abs=1e-5) and pose["y"] == pytest.approx(ey, abs=1e-5)
    assert yaw_diff(pose["yaw"], 0.0, math.pi) < 0.01
    assert pose["area_px"] == pytest.approx((c1 - c0 - 1) * (r1 - r0 - 1))
    cu, cv = pose["corners_px"].mean(axis=0)
    assert (cu, cv) == (pytest.approx(u, abs=1e-3), pytest.approx(v, abs=1e-3))
    low = boombox_rs.pose_from_mask(mask, height=0.0)
    assert low is not None
    assert low["x"] == pytest.approx(unproject(u, v, 0.0)[0], abs=1e-5)
    # Only the largest blob counts.
    mask[100:103, 100:103] = 1
    again = boombox_rs.pose_from_mask(mask)
    assert again is not None and again["x"] == pytest.approx(pose["x"])


def test_pose_from_mask_empty_and_bad_input() -> None:
    assert boombox_rs.pose_from_mask(np.zeros((N, N), np.uint8)) is None
    with pytest.raises(SceneError, match=r"mask has shape \[64, 64\]: expected \[128, 128\]"):
        boombox_rs.pose_from_mask(np.zeros((64, 64), np.uint8))
    with pytest.raises(SceneError, match="uint8 or bool array, got float32"):
        boombox_rs.pose_from_mask(np.zeros((N, N), np.float32))  # type: ignore[arg-type]
    with pytest.raises(SceneError, match="unproject height 0.5 is out of range"):
        boombox_rs.pose_from_mask(np.ones((N, N), np.uint8), height=0.5)


def test_iou_identities_and_reference(rng: np.random.Generator) -> None:
    a = rng.random((N, N)) < 0.3
    b = rng.random((N, N)) < 0.3
    assert boombox_rs.iou(a, a) == 1.0
    assert boombox_rs.iou(a, ~a) == 0.0
    empty = np.zeros((N, N), np.uint8)
    assert boombox_rs.iou(empty, empty) == 1.0
    assert boombox_rs.iou(a, empty) == 0.0
    expected = (a & b).sum() / (a | b).sum()
    assert boombox_rs.iou(a, b) == pytest.approx(expected, rel=1e-12)
    assert boombox_rs.iou(a.astype(np.uint8) * 255, b) == pytest.approx(expected, rel=1e-12)
    assert boombox_rs.iou(a, b) == boombox_rs.iou(b, a)
    with pytest.raises(SceneError, match=r"shapes differ: expected \[128, 128\], got \[128, 127\]"):
        boombox_rs.iou(a, b[:, :-1])


def test_evaluate_perfect_shifted_and_empty_predictions() -> None:
    x, y, yaw = 0.03, -0.02, 0.7
    truth = boombox_rs.render((x, y, 0.0125), yaw_quat(yaw), "small_cuboid")["mask"]
    m = boombox_rs.evaluate(truth, truth, (x, y, yaw))
    assert m["iou"] == 1.0 and m["detected"] and m["localized"]
    assert m["centre_error_cm"] < 0.2 and m["yaw_error_deg"] < 4.0
    assert boombox_rs.evaluate(truth, truth, {"x": x, "y": y, "yaw": yaw}) == m

    # A prediction 2 cm off in x: the centre error says so, the localization rule (half the true
    # rectangle's diagonal, about 14 px) still passes, and a 6 cm miss fails it.
    shifted = boombox_rs.render((x + 0.02, y, 0.0125), yaw_quat(yaw), "small_cuboid")["mask"]
    m = boombox_rs.evaluate(shifted, truth, (x, y, yaw))
    assert m["centre_error_cm"] == pytest.approx(2.0, abs=0.2)
    assert m["localized"] and 0.0 < m["iou"] < 1.0
    far = boombox_rs.render((x - 0.06, y, 0.0125), yaw_quat(yaw), "small_cuboid")["mask"]
    assert not boombox_rs.evaluate(far, truth, (x, y, yaw))["localized"]

    # A cube turned by 90 degrees is the same cube with period pi/2.
    cube = boombox_rs.render((x, y, 0.0125), yaw_quat(yaw), "cube")["mask"]
    m = boombox_rs.evaluate(cube, cube, (x, y, yaw + math.pi / 2), math.pi / 2)
    assert m["yaw_error_deg"] < 4.0

    none = boombox_rs.evaluate(np.zeros_like(truth), truth, (x, y, yaw))
    assert none == {"iou": 0.0, "detected": False, "localized": False, "centre_error_cm": None, "yaw_error_deg": None}
    with pytest.raises(SceneError, match="truth mask is empty"):
        boombox_rs.evaluate(truth, np.zeros_like(truth), (x, y, yaw))
    with pytest.raises(SceneError, match="yaw period 0 is out of range"):
        boombox_rs.evaluate(truth, truth, (x, y, yaw), 0.0)
    with pytest.raises(ValueError, match='truth_pose has no "yaw"'):
        boombox_rs.evaluate(truth, truth, {"x": x, "y": y})
