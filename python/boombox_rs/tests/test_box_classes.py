"""BoxGeometry, MicLayout and CameraModel: frozen wrappers of the boombox_core types, with dict and
TOML round trips, and the box a BoxConfig describes (BoxDescription has tests of its own:
test_box_description.py)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import boombox_rs
from boombox_rs import BoxConfig, BoxGeometry, CameraModel, ConfigError, MicLayout

CLASSES = [BoxGeometry, MicLayout, CameraModel]
# The default mics unfolded: 4 cm up each wall's centre, beyond the 26 x 15.5 cm floor's edge.
MICS = np.array([[-0.17, 0.0], [0.0, 0.1175], [0.17, 0.0], [0.0, -0.1175]])


def customs() -> list[object]:
    return [
        BoxGeometry(length=0.4, width=0.3, height=0.2),
        MicLayout(
            mics=[
                {"wall": "minus_x", "along": 0.02},
                {"height": 0.05},
                {},
                {},
                {"wall": "plus_x", "along": -0.03, "height": 0.1},
            ]
        ),
        CameraModel(height=0.6, fx=200.0, fy=210.0, cx=40.0, cy=30.5, width=80, height_px=60),
    ]


def test_defaults_are_the_papers_bin() -> None:
    g = BoxGeometry()
    assert (g.length, g.width, g.height) == (0.26, 0.155, 0.13)
    cam = CameraModel()
    assert (cam.height, cam.width, cam.height_px, cam.cx, cam.cy) == (0.42, 128, 128, 64.0, 64.0)
    # The floor fills the image: x = +L/2 on the floor maps to u = 128.
    assert cam.project((0.13, 0.0775, 0.0)) == pytest.approx((128.0, 0.0))
    assert cam == CameraModel.cropped_to_floor(BoxGeometry(), height=0.42, size=128)
    mics = MicLayout()
    assert mics.channels == 4
    assert [m["wall"] for m in mics.mics] == ["minus_x", "plus_y", "plus_x", "minus_y"]
    np.testing.assert_allclose(mics.unfolded(), MICS)
    np.testing.assert_allclose(mics.positions()[:, 2], 0.04)
    # What a BoxConfig holds by default is the same box.
    config = BoxConfig()
    assert (config.geometry, config.mics, config.camera) == (g, mics, cam)


@pytest.mark.parametrize("value", customs(), ids=lambda v: type(v).__name__)
def test_dict_toml_and_repr_round_trip(value: object) -> None:
    cls = type(value)
    assert cls.from_dict(value.to_dict()) == value  # type: ignore[attr-defined]
    assert cls.from_toml(value.to_toml()) == value  # type: ignore[attr-defined]
    assert eval(repr(value), vars(boombox_rs)) == value  # noqa: S307 - our own repr
    assert value != cls()


@pytest.mark.parametrize("cls", CLASSES)
def test_frozen_with_read_only_attributes(cls: Any) -> None:
    value = cls()
    field = next(iter(value.to_dict()))
    with pytest.raises(AttributeError):
        setattr(value, field, 1.0)
    with pytest.raises((AttributeError, TypeError)):
        value.extra = 1  # type: ignore[attr-defined]
    # The dict handed out is a copy: changing it changes nothing.
    d = value.to_dict()
    d[field] = "changed"
    assert value == cls()


@pytest.mark.parametrize("cls", CLASSES)
def test_partial_dicts_take_the_defaults_and_unknown_fields_are_refused(cls: Any) -> None:
    assert cls.from_dict({}) == cls()
    assert cls.from_toml("") == cls()
    with pytest.raises(ConfigError, match="unknown field `colour`"):
        cls.from_dict({"colour": 1})
    with pytest.raises(ConfigError, match="(?s)invalid TOML for .*unknown field `colour`"):
        cls.from_toml("colour = 1")


def test_partial_tables() -> None:
    assert BoxGeometry.from_toml("length = 0.5") == BoxGeometry(length=0.5)
    assert CameraModel.from_dict({"width": 64}) == CameraModel(width=64)
    # A partial mic takes the rest from its channel's default; a fifth mic has no default.
    layout = MicLayout.from_toml("[[mics]]\nalong = 0.01\n[[mics]]\n[[mics]]\n[[mics]]\nheight = 0.08\n")
    assert layout.mics[0] == {"wall": "minus_x", "along": 0.01, "height": 0.04}
    assert layout.mics[3] == {"wall": "minus_y", "along": 0.0, "height": 0.08}
    with pytest.raises(ConfigError, match="mic 4 has no default.*missing wall, along"):
        MicLayout(mics=[{}, {}, {}, {}, {"height": 0.1}])


def test_impossible_values_are_refused_with_the_field_and_the_value() -> None:
    with pytest.raises(ConfigError, match="length -1 is out of range: expected a finite value > 0"):
        BoxGeometry(length=-1.0)
    with pytest.raises(ConfigError, match="width NaN is out of range"):
        BoxGeometry.from_toml("width = nan")
    with pytest.raises(ConfigError, match="fx 0 is out of range"):
        CameraModel(fx=0.0)
    with pytest.raises(ConfigError, match="image width 0 is out of range: expected 1 ..= 4096 pixels"):
        CameraModel(width=0)
    with pytest.raises(ConfigError, match="height_px is -1, expected an integer"):
        CameraModel(height_px=-1)
    with pytest.raises(ConfigError, match="camera height 0 is out of range"):
        CameraModel.cropped_to_floor(height=0.0)
    with pytest.raises(ConfigError, match="no mics: expected at least one"):
        MicLayout(mics=[])
    with pytest.raises(ConfigError, match="mic 1 along inf is out of range: expected a finite value"):
        MicLayout.from_toml("[[mics]]\n[[mics]]\nalong = inf\n")
    assert MicLayout(mics=({}, {}, {}, {})) == MicLayout()
    with pytest.raises(ConfigError, match='invalid type: string "minus_x", expected a sequence'):
        MicLayout(mics="minus_x")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="unknown variant `up`"):
        MicLayout(mics=[{"wall": "up"}])


def test_camera_projects_and_unprojects_and_geometry_contains() -> None:
    cam = CameraModel.cropped_to_floor(BoxGeometry(length=0.4, width=0.3), height=0.5, size=64)
    assert (cam.width, cam.height_px, cam.height) == (64, 64, 0.5)
    uv = cam.project((0.05, -0.02, 0.01))
    assert uv is not None
    assert cam.unproject(uv, 0.01) == pytest.approx((0.05, -0.02, 0.01))
    assert cam.project((0.0, 0.0, 0.5)) is None
    g = BoxGeometry(length=0.4, width=0.3)
    assert g.contains(0.2, -0.15) and not g.contains(0.21, 0.0)


def test_mics_unfold_on_the_geometry_given() -> None:
    big = BoxGeometry(length=0.4, width=0.3)
    np.testing.assert_allclose(MicLayout().unfolded(big), [[-0.24, 0.0], [0.0, 0.19], [0.24, 0.0], [0.0, -0.19]])
    np.testing.assert_allclose(MicLayout().positions(big)[0], [-0.2, 0.0, 0.04])


def test_a_custom_box_config_hands_out_its_box() -> None:
    config = BoxConfig.from_dict(
        {
            "box": {
                "geometry": {"length": 0.3},
                "camera": {"height": 0.5, "width": 96, "height_px": 96},
                "mics": {"mics": [{"along": 0.01}, {}, {}, {}]},
                # A camera 8 cm higher sees the floor 80 mm further away.
                "background": {"depth_mm": 500.0},
            }
        }
    )
    assert config.geometry == BoxGeometry(length=0.3)
    assert config.camera == CameraModel(height=0.5, width=96, height_px=96)
    assert config.mics.mics[0]["along"] == 0.01
    assert config.camera.to_dict() == config.to_dict()["box"]["camera"]
    # geometry, mics and camera are the box's.
    assert (config.box.geometry, config.box.mics, config.box.camera) == (config.geometry, config.mics, config.camera)
    assert config.box.background == {"rgb": [192.0, 192.0, 188.0], "depth_mm": 500.0}
