"""BoxDescription: the one description of a box (geometry, mics, camera, background, blocks), what a
BoxConfig holds as ``box``; and the yaw period and shape guess that read the box's blocks."""

from __future__ import annotations

import math

import numpy as np
import pytest

import boombox_rs
from boombox_rs import BoxConfig, BoxDescription, BoxGeometry, CameraModel, ConfigError, MicLayout

DEFAULT_BLOCKS = {
    "cube": (0.025, 0.025, 0.025),
    "small_cuboid": (0.05, 0.025, 0.025),
    "large_cuboid": (0.1, 0.025, 0.025),
}


def custom() -> BoxDescription:
    return BoxDescription(
        geometry=BoxGeometry(length=0.32, width=0.2, height=0.15),
        mics=MicLayout(mics=[{"along": 0.05}, {"height": 0.07}, {}, {}]),
        camera=CameraModel(height=0.5, width=96, height_px=96),
        background={"rgb": [180.0, 170.5, 160.0], "depth_mm": 500.0},
        blocks={"large_cuboid": [0.12, 0.03, 0.02]},
    )


def test_the_default_is_the_papers_bin_and_the_box_of_the_default_box_config() -> None:
    d = BoxDescription()
    assert (d.geometry, d.mics, d.camera) == (BoxGeometry(), MicLayout(), CameraModel())
    # What the default render shows of the empty floor (boombox_scene's test pins it in Rust).
    assert d.background == {"rgb": [192.0, 192.0, 188.0], "depth_mm": 420.0}
    floor = boombox_rs.background()
    assert np.all(floor["rgb"] == np.array(d.background["rgb"], dtype=np.uint8))
    assert np.all(floor["depth"] == d.background["depth_mm"])
    assert d.blocks == DEFAULT_BLOCKS
    assert BoxConfig().box == d
    assert BoxDescription.from_toml("") == BoxDescription.from_dict({}) == d


def test_dict_toml_and_repr_round_trip() -> None:
    c = custom()
    assert c != BoxDescription()
    assert BoxDescription.from_dict(c.to_dict()) == c
    assert BoxDescription.from_toml(c.to_toml()) == c
    assert eval(repr(c), vars(boombox_rs)) == c  # noqa: S307 - our own repr
    assert c.blocks == {**DEFAULT_BLOCKS, "large_cuboid": (0.12, 0.03, 0.02)}
    assert c.background == {"rgb": [180.0, 170.5, 160.0], "depth_mm": 500.0}
    assert c.mics.mics[0]["along"] == 0.05 and c.camera.height == 0.5
    d = c.to_dict()
    assert set(d) == {"geometry", "mics", "camera", "background", "blocks"}
    assert d["geometry"] == c.geometry.to_dict() and d["camera"] == c.camera.to_dict()
    text = c.to_toml()
    for table in ("[geometry]", "[[mics.mics]]", "[camera]", "[background]", "[blocks]"):
        assert table in text, text


def test_frozen_and_handing_out_copies() -> None:
    c = custom()
    with pytest.raises(AttributeError):
        c.geometry = BoxGeometry()  # type: ignore[misc]
    c.to_dict()["blocks"]["cube"] = [1.0, 1.0, 1.0]
    c.background["rgb"][0] = 0.0
    c.blocks["cube"] = (1.0, 1.0, 1.0)
    assert c == custom()


def test_a_box_config_holds_it_under_box() -> None:
    c = custom()
    # The custom camera and floor colour are not what the simulator's render shows: the config says what to set.
    with pytest.raises(ConfigError, match=r"box.background: .*set \[box.background\] rgb = \[192.0, 192.0, 188.0\]"):
        BoxConfig.from_dict({"box": c.to_dict()})
    config = BoxConfig.from_dict({"box": {**c.to_dict(), "background": {"depth_mm": 500.0}}})
    assert config.box.geometry == c.geometry and config.box.blocks == c.blocks
    assert (config.geometry, config.mics, config.camera) == (c.geometry, c.mics, c.camera)
    assert BoxConfig.from_toml(config.to_toml()) == config
    assert config.to_dict()["box"] == config.box.to_dict()


def test_bad_values_name_their_field_path() -> None:
    cases = {
        "[[mics.mics]]\nalong = 0.5\n": r"box.mics.along: channel 0: 0.5 m is off its wall: .*\|along\| <= 0.0775",
        "[mics]\nmics = []\n": r"box.mics.mics: 0 microphones: expected 1 ..= 64",
        "[geometry]\nlength = -1.0\n": r"box.geometry.length: length -1 is out of range",
        "[camera]\nwidth = 0\n": r"box.camera.width: image width 0 is out of range",
        "[background]\nrgb = [192.0, 300.0, 188.0]\n": r"box.background.rgb\[1\]: 300 is out of range: .*0 ..= 255",
        "[background]\ndepth_mm = 0.0\n": r"box.background.depth_mm: 0 mm is out of range",
        "[blocks]\ncube = [0.025, 0.0, 0.025]\n": r"box.blocks.cube: extent 0 m is out of range",
        "[blocks]\nlarge_cuboid = [0.2, 0.025, 0.025]\n": r"box.blocks.large_cuboid: the large_cuboid block does not",
    }
    for text, message in cases.items():
        with pytest.raises(ConfigError, match=message):
            BoxDescription.from_toml(text)
    with pytest.raises(ConfigError, match="unknown field `rgbb`"):
        BoxDescription.from_dict({"background": {"rgbb": [0.0, 0.0, 0.0]}})
    with pytest.raises(ConfigError, match="unknown field `stick`"):
        BoxDescription(blocks={"stick": [0.1, 0.025, 0.025]})
    with pytest.raises(ConfigError, match=r"box.background.rgb\[2\]: -1"):
        BoxDescription(background={"rgb": [0.0, 0.0, -1.0]})


def test_yaw_period_follows_the_face_up_and_the_blocks() -> None:
    for face in ("+x", "-x", "+y", "-y", "+z", "-z"):
        assert boombox_rs.yaw_period("cube", face) == math.pi / 2
    assert boombox_rs.yaw_period("large_cuboid", "+z") == math.pi
    assert boombox_rs.yaw_period("large_cuboid", "-y") == math.pi
    assert boombox_rs.yaw_period("large_cuboid", "+x") == math.pi / 2  # standing on its square end
    # A slab whose x and y are equal repeats every quarter turn lying flat, not on its side.
    slab = {"small_cuboid": (0.04, 0.04, 0.01)}
    assert boombox_rs.yaw_period("small_cuboid", "+z", blocks=slab) == math.pi / 2
    assert boombox_rs.yaw_period("small_cuboid", "+x", blocks=slab) == math.pi
    # The same period a simulated drop reports for its truth.
    drop = boombox_rs.simulate_drop(3, "large_cuboid")
    assert boombox_rs.yaw_period("large_cuboid", drop["face_up"]) == drop["yaw_period"]
    with pytest.raises(boombox_rs.BoomboxError, match='unknown face "up"'):
        boombox_rs.yaw_period("cube", "up")  # type: ignore[arg-type]
    with pytest.raises(boombox_rs.BoomboxError, match='unknown shape "stick"'):
        boombox_rs.yaw_period("stick", "+z")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="box.blocks.cube"):
        boombox_rs.yaw_period("cube", "+z", blocks={"cube": (0.0, 0.0, 0.0)})


def test_guess_shape_reads_the_footprint_against_the_blocks() -> None:
    assert boombox_rs.guess_shape(0.025, 0.025) == {"shape": "cube", "fit": pytest.approx(1.0), "up": "+z"}
    assert boombox_rs.guess_shape(0.024, 0.048)["shape"] == "small_cuboid"  # type: ignore[index]
    assert boombox_rs.guess_shape(0.095, 0.024)["shape"] == "large_cuboid"  # type: ignore[index]
    assert boombox_rs.guess_shape(0.0, 0.02) is None
    assert boombox_rs.guess_shape(math.nan, 0.02) is None
    far = boombox_rs.guess_shape(0.2, 0.1)
    assert far is not None and far["fit"] < 0.3
    # Another box's stick is a 20 x 5 cm slab: a 10 x 2.5 cm footprint is its small cuboid then.
    blocks = {"large_cuboid": (0.2, 0.05, 0.01)}
    assert boombox_rs.guess_shape(0.1, 0.025, blocks=blocks) == {
        "shape": "small_cuboid",
        "fit": pytest.approx(0.5),
        "up": "+z",
    }
    assert boombox_rs.guess_shape(0.2, 0.05, blocks=custom().blocks | blocks)["shape"] == "large_cuboid"  # type: ignore[index]
    # A slab standing on its long edge shows its 20 x 1 cm side: the face up is then another one.
    assert boombox_rs.guess_shape(0.2, 0.01, blocks=blocks)["up"] != "+z"  # type: ignore[index]
