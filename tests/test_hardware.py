"""The hardware folder matches the code, and its guide from a box to a model runs.

- hardware/*.svg are what hardware/drawings.py draws from `boomboxd config` now (byte for byte), are
  valid XML, render with rsvg-convert to a picture of their size that is not blank, and the mic
  placement's dimension labels are the default box's numbers in mm;
- hardware/mic_clamp.scad renders with openscad to a non-empty, simple (2-manifold) STL without
  warnings;
- every `bash` block of hardware/FROM_BOX_TO_MODEL.md runs, in order, in one shell, on the simulator
  standing in for the box (SOURCE=sim:0:1) and for the camera (the simulated session's own frames,
  written as the PNG folder the guide describes), with one epoch of training: the data set labelled
  from the camera, the pose network trained, evaluated, exported and run by boomboxd. A block whose
  first line is `# guide-test: skip` is not run: only the calibrate block may be, and this test writes
  the default box where calibrate would write the calibrated one.

rsvg-convert and openscad come from `make system-deps` (librsvg2-bin, openscad); without them these
tests fail, saying so.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import tomllib
from PIL import Image

import boombox_rs

ROOT = Path(__file__).resolve().parents[1]
HARDWARE = ROOT / "hardware"
GUIDE = HARDWARE / "FROM_BOX_TO_MODEL.md"
DRAWINGS = ("mic_placement.svg", "wiring.svg", "camera_rig.svg")
SVG_NS = "{http://www.w3.org/2000/svg}"
SKIP_MARKER = "# guide-test: skip"
SYSTEM_DEPS = "run `make system-deps` (as root it installs openscad and librsvg2-bin with apt-get)"


def _tool(name: str, package: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.fail(f"{name} is not installed (Debian package {package}): {SYSTEM_DEPS}")
    return path


@pytest.fixture(scope="module")
def config_file(boomboxd: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`boomboxd config`: the defaults the drawings are drawn from."""
    done = subprocess.run([str(boomboxd), "config"], capture_output=True, text=True, check=True)
    path = tmp_path_factory.mktemp("config") / "boomboxd.toml"
    path.write_text(done.stdout)
    return path


@pytest.fixture(scope="module")
def regenerated(config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("drawings")
    done = subprocess.run(
        [sys.executable, str(HARDWARE / "drawings.py"), "--config", str(config_file), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.parametrize("name", DRAWINGS)
def test_drawing_is_what_the_code_draws(name: str, regenerated: Path) -> None:
    committed = (HARDWARE / name).read_bytes()
    fresh = (regenerated / name).read_bytes()
    assert fresh == committed, (
        f"hardware/{name} is not what hardware/drawings.py draws from `boomboxd config` now: "
        "run `python hardware/drawings.py` and commit the SVGs"
    )


@pytest.mark.parametrize("name", DRAWINGS)
def test_drawing_is_valid_xml_and_renders(name: str, tmp_path: Path) -> None:
    svg = ET.parse(HARDWARE / name).getroot()
    assert svg.tag == f"{SVG_NS}svg", svg.tag
    width, height = int(svg.get("width", "0")), int(svg.get("height", "0"))
    assert width > 300 and height > 300, (width, height)
    assert svg.get("viewBox") == f"0 0 {width} {height}"
    rsvg = _tool("rsvg-convert", "librsvg2-bin")
    png = tmp_path / name.replace(".svg", ".png")
    done = subprocess.run([rsvg, "-o", str(png), str(HARDWARE / name)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stderr.strip() == "", done.stderr
    with Image.open(png) as im:
        assert im.size == (width, height), im.size
        grey = np.asarray(im.convert("L"), dtype=np.float64)
    inked = float(np.mean(grey < 200))
    assert 0.02 < inked < 0.6, f"{name}: {inked:.1%} of the picture is drawn on"
    assert grey.std() > 10, f"{name} renders (nearly) blank"


def _label(v_m: float) -> str:
    """Metres as the drawing's millimetre label."""
    return f"{round(v_m * 1000.0, 1):g}"


def test_mic_placement_labels_are_the_default_box(config_file: Path) -> None:
    box = tomllib.loads(config_file.read_text())["box"]
    g, mics = box["geometry"], box["mics"]["mics"]
    svg = ET.parse(HARDWARE / "mic_placement.svg").getroot()
    labels: dict[tuple[str, str | None], list[tuple[str, str]]] = {}
    for t in svg.iter(f"{SVG_NS}text"):
        if t.get("class") == "dim":
            key = (t.get("data-dim", ""), t.get("data-channel"))
            labels.setdefault(key, []).append((t.get("data-mm", ""), t.text or ""))
    expected = {
        ("length", None): _label(g["length"]),
        ("width", None): _label(g["width"]),
        ("height", None): _label(g["height"]),
        ("wall-height", None): _label(g["height"]),
    }
    assert len(mics) == 4, mics
    walls = ("minus_x", "plus_y", "plus_x", "minus_y")
    for c, m in enumerate(mics):
        assert m["wall"] == walls[c], f"channel {c} is on {m['wall']}: the drawing's channel order is the code's"
        half = g["width"] / 2 if m["wall"] in ("minus_x", "plus_x") else g["length"] / 2
        expected[("mic-height", str(c))] = _label(m["height"])
        expected[("mic-offset", str(c))] = _label(half + m["along"])
    assert set(labels) == set(expected), sorted(set(labels) ^ set(expected), key=str)
    for key, value in expected.items():
        for data_mm, text in labels[key]:
            assert data_mm == value, (key, data_mm, value)
            assert text.split()[0] == value, (key, text, value)
    # the numbers the README and the drawing state for the paper's bin
    assert (expected[("length", None)], expected[("width", None)], expected[("height", None)]) == ("260", "155", "130")
    # the mics sit where the code puts them: each channel's number on its disc, at its unfolded place
    channel_texts = [t.text for t in svg.iter(f"{SVG_NS}text") if t.get("font-size") == "17"]
    assert channel_texts == ["0", "1", "2", "3"], channel_texts


def test_mic_clamp_renders_without_warnings(tmp_path: Path) -> None:
    openscad = _tool("openscad", "openscad")
    stl = tmp_path / "clamp.stl"
    done = subprocess.run(
        [openscad, "-o", str(stl), str(HARDWARE / "mic_clamp.scad")], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert "WARNING" not in done.stderr.upper(), done.stderr
    assert "manifold" not in done.stderr.lower(), done.stderr
    assert re.search(r"Simple:\s+yes", done.stderr), done.stderr
    text = stl.read_text()
    facets = text.count("facet normal")
    assert facets > 100, f"{facets} facets in the STL"
    vertices = np.array(
        [[float(v) for v in line.split()[1:]] for line in text.splitlines() if line.strip().startswith("vertex")]
    )
    size = vertices.max(axis=0) - vertices.min(axis=0)
    # a cup around a 27 mm disc with a clip beside it, a few mm tall
    assert 35 < size[1] < 60 and size[0] > size[1] and 3 < size[2] < 15, size


# --- the guide ---


def _guide_blocks() -> list[str]:
    return re.findall(r"^```bash\n(.*?)^```", GUIDE.read_text(), flags=re.S | re.M)


def test_guide_blocks_are_the_steps() -> None:
    blocks = _guide_blocks()
    skipped = [b for b in blocks if b.lstrip().startswith(SKIP_MARKER)]
    assert len(skipped) == 1 and "boomboxd calibrate" in skipped[0], skipped
    commands = [line for b in blocks for line in b.splitlines() if line and not line.startswith(("#", " "))]
    order = [
        "SOURCE=",
        "boomboxd calibrate",
        "boomboxd record",
        "DATA=$(boombox dataset",
        "boombox train --data",
        "boombox evaluate --run runs/pose",
        "boombox export --run runs/pose --out model/boombox_pose.onnx",
        "boomboxd run",
    ]
    starts = [next((i for i, c in enumerate(commands) if c.startswith(o)), None) for o in order]
    assert None not in starts and starts == sorted(starts), list(zip(order, starts, strict=True))
    # the data set reads BOX.toml itself, and the pose network is what is trained and shipped
    assert not any(c.startswith("python") for c in commands), commands
    assert not any("--arch paper" in c for c in commands), commands


def _camera_frames(seed: int, day: int, drops: int, folder: Path, tmp: Path) -> Path:
    """The simulated camera of day `day` of box `seed`: its session's frames as the guide's PNG folder
    (rgb/<ns>.png 8-bit, depth/<ns>.png 16-bit mm). The simulator source `sim:SEED:DAY` plays the same
    session's audio, so the frames are on the recorded audio's clock. Returns the session."""
    session = tmp / "camera_session.mcap"
    boombox_rs.simulate_session(session, seed=seed, session_id=day, drops=drops)
    s = boombox_rs.read_session(session)
    (folder / "rgb").mkdir(parents=True)
    (folder / "depth").mkdir()
    for t, rgb in zip(s["image_times_ns"], s["rgb"], strict=True):
        Image.fromarray(rgb).save(folder / "rgb" / f"{int(t)}.png")
    for t, depth in zip(s["depth_times_ns"], s["depth"], strict=True):
        Image.fromarray(np.round(depth).astype(np.uint16)).save(folder / "depth" / f"{int(t)}.png")
    return session


def test_guide_runs_from_box_to_model(boomboxd: Path, config_file: Path, tmp_path: Path) -> None:
    work = tmp_path / "box"
    work.mkdir()
    seed, day = 0, 1
    drops = int(tomllib.loads(config_file.read_text())["capture"]["sim_drops"])
    env = {
        **os.environ,
        "SOURCE": f"sim:{seed}:{day}",
        "BOX": "box.toml",
        "DAY": "day_01",
        "RECORD_SECONDS": "120",
        "FRAMES": "frames/day_01",
        "EPOCHS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "RUST_LOG": "warn",
    }
    # boomboxd, boombox and python on the PATH, as the guide asks
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    venv_bin = Path(sys.executable).parent
    (bin_dir / "boomboxd").symlink_to(boomboxd.resolve())
    env["PATH"] = f"{bin_dir}{os.pathsep}{venv_bin}{os.pathsep}{env.get('PATH', '')}"
    assert shutil.which("boombox", path=env["PATH"]), f"no boombox command in {venv_bin}: run `make boombox`"
    # the skipped calibrate step's stand-in: the default box; the camera's: the simulator's frames
    (work / "box.toml").write_text(boombox_rs.BoxDescription().to_toml())
    camera = _camera_frames(seed, day, drops, work / "frames" / "day_01", tmp_path)

    blocks = [b for b in _guide_blocks() if not b.lstrip().startswith(SKIP_MARKER)]
    script = "set -euo pipefail\n" + "".join(
        f"echo '### guide block {i + 1} of {len(blocks)}' >&2\n{b}" for i, b in enumerate(blocks)
    )
    (tmp_path / "guide.sh").write_text(script)
    done = subprocess.run(
        ["bash", str(tmp_path / "guide.sh")], cwd=work, env=env, capture_output=True, text=True, timeout=900
    )
    steps = [line for line in done.stderr.splitlines() if line.startswith("### guide block")]
    if (work / "day_01.mcap").is_file():  # first, as frames of another session fail later steps obscurely
        recorded = boombox_rs.read_session(work / "day_01.mcap")
        assert np.array_equal(recorded["audio"], boombox_rs.read_session(camera)["audio"]), (
            "the stand-in camera's session (boombox_rs.simulate_session) is not the one boomboxd recorded from "
            f"{env['SOURCE']}: are the wheel and boomboxd built from the same tree? (make wheel)"
        )
    assert done.returncode == 0, f"failed in {steps[-1] if steps else 'the first block'}:\n{done.stderr[-6000:]}"
    assert len(steps) == len(blocks)

    # what each step left
    printed = (work / "dataset.txt").read_text()
    assert f"{drops} samples from {drops} drops in 1 sessions" in printed, printed
    assert "labels: from the camera's label frames in 1 of 1 sessions" in printed, printed
    manifest = json.loads((work / printed.splitlines()[0].removeprefix("data set: ") / "manifest.json").read_text())
    assert [i["labels_from"] for i in manifest["inputs"]] == ["camera"], manifest["inputs"]
    evaluated = json.loads((work / "eval.json").read_text())
    assert evaluated, "eval.json is empty"
    assert (work / "reliability.png").stat().st_size > 0
    assert sorted(p.name for p in (work / "model").iterdir()) == ["boombox_pose.onnx"]
    assert (work / "model" / "boombox_pose.onnx").stat().st_size > 100_000
    assert (work / "run.mcap").stat().st_size > 0
    lines = [json.loads(line) for line in done.stdout.splitlines() if line.startswith('{"version"')]
    assert len(lines) == drops, done.stdout[-3000:]
    assert all(line["predicted"] is not None for line in lines), lines[0]
    assert all(line["predicted"]["up"] in ("+x", "+y", "+z") for line in lines), lines[0]  # the pose network's
