"""The simulator from Python: BoxConfig, one drop, sessions and a data set, and the command line."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import boombox_rs
from boombox_rs import BoxConfig, ConfigError

SHAPES = ["cube", "small_cuboid", "large_cuboid"]
FACES = {"+x", "-x", "+y", "-y", "+z", "-z"}
# The one truth layout of a drop, in simulate_drop's result and in every read_session truth entry.
TRUTH_KEYS = {"drop_id", "shape", "pose", "position", "rotation", "face_up", "leaning", "settle_time_ns", "impacts"}
IMPACT_KEYS = {"time_ns", "point", "surface", "impulse", "normal_speed"}


def test_box_config_defaults_and_round_trips() -> None:
    c = BoxConfig()
    assert c == BoxConfig.from_toml("")
    assert BoxConfig.from_toml(c.to_toml()) == c
    assert BoxConfig.from_dict(c.to_dict()) == c
    d = c.to_dict()
    assert c.sample_rate == d["sample_rate"] == 44100
    assert c.drops == d["session"]["drops"] == 315
    assert d["session"]["lead_in_s"] == 0.25 and d["session"]["drop_s"] == 2.0
    assert d["box"]["geometry"] == {"length": 0.26, "width": 0.155, "height": 0.13}
    assert d["box"]["camera"]["width"] == 128 and d["box"]["camera"]["height"] == 0.42
    assert d["box"] == c.box.to_dict()
    # A partial, nested dict: the rest take the defaults.
    small = BoxConfig.from_dict({"session": {"drops": 12}})
    assert small.drops == 12 and small != c
    assert small.to_dict()["session"]["drop_s"] == 2.0
    assert BoxConfig.from_toml("[session]\ndrops = 12\n") == small
    assert "BoxConfig(" in repr(c)
    with pytest.raises(AttributeError):
        c.sample_rate = 48000  # type: ignore[misc]


def test_box_config_errors_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="TOML"):
        BoxConfig.from_toml("no_such_field = 1")
    with pytest.raises(ConfigError, match="cannot parse dict config: unknown field `no_such_field`"):
        BoxConfig.from_dict({"no_such_field": 1})
    with pytest.raises(ConfigError, match="sample_rate"):
        BoxConfig.from_dict({"sample_rate": 0})
    assert issubclass(ConfigError, ValueError)


@pytest.fixture(scope="module")
def drops() -> dict[str, dict]:
    return {shape: boombox_rs.simulate_drop(7, shape) for shape in SHAPES}


@pytest.mark.parametrize("shape", SHAPES)
def test_simulate_drop_layout(drops: dict[str, dict], shape: str) -> None:
    d = drops[shape]
    assert d["shape"] == shape and d["drop_id"] == 0 and d["sample_rate"] == 44100
    audio = d["audio"]
    rate = d["sample_rate"]
    assert audio.dtype == np.int16 and audio.shape == (4, round((0.25 + 2.0) * rate))
    assert d["release_sample"] == round(0.25 * rate)
    for key, shape_, dtype in [
        ("rgb", (128, 128, 3), np.uint8),
        ("depth", (128, 128), np.float32),
        ("mask", (128, 128), np.uint8),
        ("coverage", (128, 128), np.float32),
    ]:
        assert d[key].shape == shape_ and d[key].dtype == dtype, key
    assert d["size"].shape == (3,) and d["position"].shape == (3,) and d["rotation"].shape == (4,)
    assert np.linalg.norm(d["rotation"]) == pytest.approx(1.0, abs=1e-6)
    assert d["pose"]["x"] == pytest.approx(d["position"][0]) and d["pose"]["y"] == pytest.approx(d["position"][1])
    assert 0.0 <= d["pose"]["yaw"] < math.pi
    assert d["yaw_period"] in (pytest.approx(math.pi), pytest.approx(math.pi / 2))
    if shape == "cube":
        assert d["yaw_period"] == pytest.approx(math.pi / 2)
    assert d["face_up"] in FACES and isinstance(d["leaning"], bool)
    # At rest on the floor (or leaning, a little higher): the centre is inside the bin and above the floor.
    assert abs(d["position"][0]) < 0.13 and abs(d["position"][1]) < 0.0775 and 0.0 < d["position"][2] < 0.1
    assert TRUTH_KEYS <= d.keys() and set(d["pose"]) == {"x", "y", "yaw"}
    # How it slid and rolled while touching the bin: it touched it, and no part lasts longer than contact.
    motion = d["contact_motion"]
    assert set(motion) == {"before_last_impact", "after_last_impact"}
    for span in motion.values():
        assert span["contact_s"] >= max(span["floor_sliding_s"], span["wall_sliding_s"], span["rolling_s"]) >= 0.0
        assert span["floor_slip_m"] >= 0.0 and span["wall_slip_m"] >= 0.0
    assert motion["before_last_impact"]["contact_s"] > 0.0
    quiet = d["quiet_contacts"]
    assert set(quiet) == {"time_s", "normal_speed", "effective_mass", "surface"}
    assert np.all((quiet["normal_speed"] >= 0.002) & (quiet["normal_speed"] < 0.03))
    assert d["impact_effective_mass"].shape == d["impacts"]["normal_speed"].shape
    # The block's own modes: the cube is rigid, the stick bends (about 6-7 kHz) and twists (about 4-5 kHz).
    kinds = {m["kind"] for m in d["block_modes"]}
    shapes = d["impact_mode_shapes"]
    assert shapes.shape == (len(d["impact_effective_mass"]), 3)
    if shape == "cube":
        assert d["block_modes"] == [] and not shapes.any()
    elif shape == "large_cuboid":
        assert {"torsion", "bending_y", "bending_z"} <= kinds or {"torsion", "bending_x", "bending_z"} <= kinds, kinds
        assert all(2_000.0 < m["frequency_hz"] < 21_000.0 and 0.0 < m["loss_factor"] < 0.1 for m in d["block_modes"])
        assert sorted(m["slot"] for m in d["block_modes"]) == [0, 1, 2]
        # A blow lands somewhere on the stick: its bending shape lies between the nodes' 0 and the ends' 1.7.
        assert np.all(np.abs(shapes[:, :2]) < 1.8) and np.abs(shapes[:, :2]).max() > 0.1
    imp = d["impacts"]
    assert set(imp) == IMPACT_KEYS
    k = len(imp["time_ns"])
    assert k > 0 and imp["point"].shape == (k, 3) and len(imp["surface"]) == k
    # Times are ns from the first sample of the audio: the impacts follow the release.
    release_ns = d["release_sample"] * 1e9 / rate
    assert imp["time_ns"].dtype == np.uint64 and np.all(np.diff(imp["time_ns"].astype(np.int64)) >= 0)
    assert imp["time_ns"][0] > release_ns
    settle_s = (d["settle_time_ns"] - release_ns) / 1e9
    assert 0 < settle_s <= 2.0 and d["settle_time_ns"] >= imp["time_ns"][0]
    assert set(imp["surface"]) <= {"floor", "minus_x", "plus_y", "plus_x", "minus_y"}
    assert np.all(imp["impulse"] >= 0) and np.all(imp["normal_speed"] >= 0)


@pytest.mark.parametrize("shape", SHAPES)
def test_simulated_sound_starts_at_the_first_impact(drops: dict[str, dict], shape: str) -> None:
    d = drops[shape]
    x = d["audio"].astype(np.float64)
    first = round(int(d["impacts"]["time_ns"][0]) * d["sample_rate"] / 1e9)
    before = np.sqrt(np.mean(x[:, : d["release_sample"]] ** 2))
    # The first impact's peak against the RMS before the release (noise and mains hum, which may lie
    # only ~15 dB below a quiet drop's RMS).
    after = np.abs(x[:, first : first + 2205]).max()
    assert after > 10 * before, (before, after)
    # The detector finds the drop near the first impact.
    events = boombox_rs.detect_events(d["audio"], d["sample_rate"])
    assert len(events) >= 1
    assert abs(events[0].onset - first) < 0.01 * d["sample_rate"]


@pytest.mark.parametrize("shape", SHAPES)
def test_simulated_image_matches_the_truth(drops: dict[str, dict], shape: str) -> None:
    d = drops[shape]
    # The scene renderer, fed the resting pose, draws the same block outline.
    again = boombox_rs.render(d["position"], d["rotation"], size=d["size"], noise=False)
    assert boombox_rs.iou(again["mask"], d["mask"]) > 0.95
    pose = boombox_rs.pose_from_mask(d["mask"])
    assert pose is not None
    if not d["leaning"]:
        assert math.hypot(pose["x"] - d["pose"]["x"], pose["y"] - d["pose"]["y"]) < 0.004
        if d["face_up"] in ("+z", "-z", "+y", "-y") and shape != "cube":
            m = boombox_rs.evaluate(d["mask"], d["mask"], d["pose"], d["yaw_period"])
            assert m["yaw_error_deg"] < 5.0


def test_simulate_drop_and_read_session_share_one_truth_layout(tmp_path: Path) -> None:
    summary = boombox_rs.simulate_session(tmp_path / "one.mcap", seed=5, drops=1)
    (t,) = boombox_rs.read_session(summary["path"])["truth"]
    # The same drop (seed 5, session 0, drop 0) simulated standalone.
    d = boombox_rs.simulate_drop(5, t["shape"])
    assert set(t) == TRUTH_KEYS and TRUTH_KEYS <= d.keys()
    assert set(t["impacts"]) == set(d["impacts"]) == IMPACT_KEYS
    for key in ("drop_id", "shape", "pose", "face_up", "leaning"):
        assert d[key] == t[key], key
    for key in ("position", "rotation"):
        assert d[key].dtype == t[key].dtype == np.float64 and d[key].tolist() == t[key].tolist(), key
    ours, theirs = d["impacts"], t["impacts"]
    for key in ("point", "impulse", "normal_speed"):
        assert ours[key].dtype == theirs[key].dtype and ours[key].tolist() == theirs[key].tolist(), key
    assert ours["surface"] == theirs["surface"]
    # Times are ns on each recording's own clock: the same times after the release.
    assert type(d["settle_time_ns"]) is type(t["settle_time_ns"]) is int
    assert ours["time_ns"].dtype == theirs["time_ns"].dtype == np.uint64
    since = lambda x: (x["settle_time_ns"] - x["impacts"]["time_ns"].astype(np.int64)).tolist()  # noqa: E731
    assert since(d) == since(t)


def test_simulate_drop_is_deterministic() -> None:
    a = boombox_rs.simulate_drop(3, "small_cuboid", drop_id=4)
    b = boombox_rs.simulate_drop(3, "small_cuboid", BoxConfig(), drop_id=4)
    assert np.array_equal(a["audio"], b["audio"]) and np.array_equal(a["rgb"], b["rgb"])
    assert a["position"].tolist() == b["position"].tolist()
    c = boombox_rs.simulate_drop(3, "small_cuboid", drop_id=5)
    assert not np.array_equal(a["audio"], c["audio"])
    with pytest.raises(ValueError, match='unknown shape "ball"'):
        boombox_rs.simulate_drop(3, "ball")


def test_simulate_dataset_with_progress(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "data"
    summaries = boombox_rs.simulate_dataset(out, seed=1, sessions=2, drops=2)
    assert [s["session_id"] for s in summaries] == [0, 1]
    assert [Path(s["path"]).name for s in summaries] == ["session_000.mcap", "session_001.mcap"]
    for s in summaries:
        assert s["drops"] == 2 and Path(s["path"]).is_file()
        assert len(boombox_rs.read_session(s["path"])["truth"]) == 2
    err = capsys.readouterr().err
    # The shared indicatif bar (boombox_progress), drawn on Python's sys.stderr: 2 x 2 drops.
    assert "4/4 drops" in err and err.endswith("\n")

    quiet = boombox_rs.simulate_dataset(tmp_path / "quiet", seed=1, sessions=1, drops=1, progress=False)
    assert len(quiet) == 1
    assert capsys.readouterr().err == ""
    # The same seed gives the same first session.
    a = boombox_rs.read_session(summaries[0]["path"])
    b = boombox_rs.read_session(boombox_rs.simulate_session(tmp_path / "again.mcap", seed=1, drops=2)["path"])
    assert np.array_equal(a["audio"], b["audio"])


def test_sessions_of_one_seed_are_days_of_one_box(tmp_path: Path) -> None:
    """A seed is a box and a session id a day: the metadata says which, the box's draws are the same
    on both days, the day's draws and the audio are not; another seed is another box."""
    days = [
        boombox_rs.read_session(
            boombox_rs.simulate_session(tmp_path / f"day{d}.mcap", seed=4, session_id=d, drops=1)["path"]
        )
        for d in (0, 1)
    ]
    other = boombox_rs.read_session(boombox_rs.simulate_session(tmp_path / "other.mcap", seed=5, drops=1)["path"])
    records = [s["metadata"]["boombox.session"] for s in [*days, other]]
    assert [(r["box_seed"], r["session_id"]) for r in records] == [("4", "0"), ("4", "1"), ("5", "0")]
    built = [json.loads(r["box"]) for r in records]
    assert built[0] == built[1] and built[0]["box_seed"] == 4
    assert built[0]["acoustics"]["mics"] != built[2]["acoustics"]["mics"]
    assert built[0]["materials"] != built[2]["materials"]
    day = [json.loads(r["day"]) for r in records[:2]]
    assert [d["session_id"] for d in day] == [0, 1]
    assert day[0]["acoustics"]["temperature_c"] != day[1]["acoustics"]["temperature_c"]
    assert all(18.0 <= d["acoustics"]["temperature_c"] <= 28.0 for d in day)
    assert all(abs(c["gain_drift_db"]) <= 0.5 for d in day for c in d["acoustics"]["channels"])
    a, b = days[0]["audio"], days[1]["audio"]
    assert a.shape[0] == b.shape[0] == 4
    n = min(a.shape[1], b.shape[1])
    assert not np.array_equal(a[:, :n], b[:, :n])


def test_command_line(tmp_path: Path) -> None:
    out = tmp_path / "cli"
    cli = [sys.executable, "-m", "boombox_rs.simulate", "--out", str(out)]
    run = subprocess.run(
        [*cli, "--seed", "2", "--sessions", "1", "--drops", "1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert (out / "session_000.mcap").is_file()
    assert "session_000.mcap" in run.stdout
    bad = subprocess.run(
        [*cli, "--sessions", "-1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode != 0
