"""build_dataset on small simulated sessions, checked against the whole-session path (read_session and
detect_events on all of its audio), plus the cache and the counts of excluded drops."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import boombox_rs
from boombox.data import REASONS, BoomboxData, DatasetError, build_dataset

MARGIN = 2205
DROPS = 8  # drops per session of the sessions these tests simulate themselves


def reference(path: Path) -> tuple[dict[str, Any], list[boombox_rs.Event]]:
    session = boombox_rs.read_session(path)
    return session, boombox_rs.detect_events(session["audio"], session["sample_rate"])


def window(audio: np.ndarray, event: boombox_rs.Event, margin: int) -> np.ndarray:
    """audio[:, start - margin : stop + margin], zero outside the recording."""
    c, n = audio.shape
    out = np.zeros((c, event.length + 2 * margin), dtype=np.int16)
    a = event.start - margin
    lo, hi = max(a, 0), min(event.stop + margin, n)
    out[:, lo - a : hi - a] = audio[:, lo:hi]
    return out


def test_layout_and_counts(data_built: Path, data_sessions: list[Path], data_drops: int, data_box: int) -> None:
    data = BoomboxData(data_built)
    m = data.manifest
    assert m["format_version"] == 1 and m["key"] == m["data_fingerprint"] and data_built.name == m["key"][:16]
    assert m["feature_fingerprint"] == boombox_rs.FeatureConfig().fingerprint()
    assert m["detector_config"] == boombox_rs.DetectorConfig().to_dict()
    assert m["camera"] == boombox_rs.CameraModel().to_dict() and m["geometry"] == boombox_rs.BoxGeometry().to_dict()
    # The box the sessions were simulated in, as their box config stores it.
    assert m["box"] == boombox_rs.BoxDescription().to_dict() and data.box == boombox_rs.BoxDescription()
    assert (data.box.camera, data.box.geometry) == (data.camera, data.geometry)
    assert m["sample_rate"] == 44100 and m["audio_margin"] == MARGIN
    assert [i["path"] for i in m["inputs"]] == [str(p) for p in data_sessions]
    assert [i["labels_from"] for i in m["inputs"]] == ["truth"] * 3  # simulated: the truth topic labels them
    assert all(
        i["size"] == p.stat().st_size and len(i["sha256"]) == 64
        for i, p in zip(m["inputs"], data_sessions, strict=True)
    )
    c = m["counts"]
    assert c["sessions"] == 3 and c["drops"] == 3 * data_drops
    # Every drop is a sample or excluded with a reason, and the list says which.
    assert c["samples"] + sum(c[r] for r in REASONS) == c["drops"]
    assert len(m["excluded"]) == sum(c[r] for r in REASONS)
    assert c["samples"] >= 3 * data_drops - 2, c  # quiet, well-spaced default drops are found
    # The background is the empty floor as the camera records it.
    bg = boombox_rs.background()
    assert m["background"]["depth_mm"] == pytest.approx(float(np.median(bg["depth"])), abs=0.5)
    assert np.allclose(m["background"]["rgb"], np.median(bg["rgb"].reshape(-1, 3), axis=0), atol=1.0)
    n = len(data)
    cfg = boombox_rs.FeatureConfig()
    assert data.features.shape == (n, 4, 128, 128) and data.features.dtype == np.float32
    assert data.audio.shape == (n, 4, cfg.window_samples + 2 * MARGIN) and data.audio.dtype == np.int16
    assert data.rgb.shape == (n, 128, 128, 3) and data.rgb.dtype == np.uint8
    assert data.depth.shape == (n, 128, 128) and data.depth.dtype == np.float32
    assert data.mask.shape == (n, 128, 128) and data.mask.dtype == np.uint8
    for name in ("features", "audio", "rgb", "depth", "mask"):
        assert isinstance(np.load(data_built / f"{name}.npy", mmap_mode="r"), np.memmap)
    assert [s["index"] for s in data.samples] == list(range(n))
    keys = {"index", "session", "session_id", "box_seed", "drop_id", "onset_ns", "frame_time_ns", "shape", "truth"}
    assert all(keys <= set(s) for s in data.samples)
    assert {(s["box_seed"], s["session_id"]) for s in data.samples} == {(data_box, 0), (data_box, 1), (data_box + 1, 0)}


def test_samples_equal_the_whole_session_path(data_built: Path, data_sessions: list[Path], data_drops: int) -> None:
    """Streamed events, windows, features, labels and truth equal those of the session read whole."""
    data = BoomboxData(data_built)
    bg_depth = boombox_rs.background()["depth"]
    checked = 0
    for path in data_sessions:
        session, events = reference(path)
        rate, start_ns = session["sample_rate"], session["audio_start_ns"]
        by_onset = {start_ns + round(e.onset * 1e9 / rate): e for e in events}
        truth = {t["drop_id"]: t for t in session["truth"]}
        times = list(session["image_times_ns"])
        rows = [i for i, s in enumerate(data.samples) if s["session"] == path.stem]
        assert len(rows) >= data_drops - 1
        for i in rows:
            s = data.samples[i]
            e = by_onset[s["onset_ns"]]
            expected = window(session["audio"], e, MARGIN)
            assert np.array_equal(data.audio[i], expected)
            core = expected[:, MARGIN : MARGIN + e.length]
            assert np.allclose(data.features[i], boombox_rs.log_mel(core), atol=1e-6)
            k = times.index(s["frame_time_ns"])
            assert np.array_equal(data.rgb[i], session["rgb"][k])
            assert np.array_equal(data.depth[i], session["depth"][k])
            d = session["depth"][k]
            assert np.array_equal(data.mask[i], ((d > 0) & (bg_depth - d > 10.0)).astype(np.uint8))
            assert 40 < data.mask[i].sum() < 128 * 128 // 4
            t = truth[s["drop_id"]]
            assert s["shape"] == t["shape"]
            assert s["truth"] == {
                "x": t["pose"]["x"],
                "y": t["pose"]["y"],
                "yaw": t["pose"]["yaw"],
                "face_up": t["face_up"],
                "leaning": t["leaning"],
            }
            # The label frame is the one taken when this drop settled (to the sample), after its onset.
            assert s["frame_time_ns"] >= t["settle_time_ns"] - 1e9 / rate
            assert t["settle_time_ns"] > s["onset_ns"] - 50_000_000
            checked += 1
    assert checked == len(data)


def test_second_build_is_a_cache_hit_and_a_changed_config_a_miss(data_sessions: list[Path], tmp_path: Path) -> None:
    inputs = data_sessions[:1]
    first = build_dataset(inputs, tmp_path, progress=False)
    stamp = (first / "manifest.json").stat().st_mtime_ns
    began = time.perf_counter()
    again = build_dataset([str(inputs[0])], tmp_path, progress=False)
    assert again == first and (first / "manifest.json").stat().st_mtime_ns == stamp
    assert time.perf_counter() - began < 2.0  # hashes are remembered: nothing is read again
    other = build_dataset(inputs, tmp_path, progress=False, detector_config=boombox_rs.DetectorConfig(threshold_db=14))
    assert other != first and json.loads((other / "manifest.json").read_text())["detector_config"]["threshold_db"] == 14
    features = boombox_rs.FeatureConfig(pre_roll_ms=30.0)
    assert build_dataset(inputs, tmp_path, progress=False, feature_config=features) not in (first, other)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".building")) == []


def test_a_changed_input_is_a_miss(data_sessions: list[Path], tmp_path: Path) -> None:
    copy = tmp_path / "s.mcap"
    copy.write_bytes(data_sessions[0].read_bytes())
    first = build_dataset([copy], tmp_path / "cache", progress=False)
    copy.write_bytes(data_sessions[1].read_bytes())
    second = build_dataset([copy], tmp_path / "cache", progress=False)
    assert second != first
    assert (
        json.loads((second / "manifest.json").read_text())["inputs"][0]["sha256"]
        != json.loads((first / "manifest.json").read_text())["inputs"][0]["sha256"]
    )


def simulate(path: Path, toml: str, seed: int, drops: int = DROPS) -> Path:
    boombox_rs.simulate_session(path, seed=seed, drops=drops, config=boombox_rs.BoxConfig.from_toml(toml))
    return path


def test_overlapping_missing_and_clipped_drops_are_counted_and_listed(tmp_path: Path) -> None:
    # Each drop released 0.9 .. 1.2 s after the last: the next drop's impacts fall in this one's window.
    close = simulate(tmp_path / "close.mcap", "[session]\ndrop_s = 0.6\ngap_s = [0.3, 0.6]\n", seed=5)
    # Released as soon as the last one settled: no quiet gap between drops, so the detector hears one long
    # event, which holds every drop (overlapping); the drops after the first have no event (missing).
    crowded = simulate(tmp_path / "crowded.mcap", "[session]\ndrop_s = 0.05\ngap_s = [0.0, 0.05]\n", seed=5)
    # Every sensor clips on its loudest impact.
    loud = simulate(tmp_path / "loud.mcap", "[sensor]\nclip_probability = 1.0\n", seed=6)
    root = build_dataset([close, crowded, loud], tmp_path / "cache", progress=False)
    m = BoomboxData(root).manifest
    c = m["counts"]
    assert c["drops"] == 3 * DROPS and c["samples"] + sum(c[r] for r in REASONS) == c["drops"]
    reasons: dict[str, list[str]] = {}
    for e in m["excluded"]:
        reasons.setdefault(e["session"], []).append(e["reason"])
    assert reasons["close"] == ["overlapping"] * DROPS
    assert reasons["crowded"][0] == "overlapping" and reasons["crowded"].count("missing") >= DROPS // 2
    assert reasons["loud"].count("clipped") >= DROPS - 1 and set(reasons["loud"]) == {"clipped"}
    assert c["overlapping"] == DROPS + reasons["crowded"].count("overlapping")
    assert c["missing"] == reasons["crowded"].count("missing") and c["clipped"] == len(reasons["loud"])
    # What is excluded is not a sample.
    data = BoomboxData(root)
    samples = {(s["session"], s["drop_id"]) for s in data.samples}
    assert not samples & {(e["session"], e["drop_id"]) for e in m["excluded"]}


def test_the_manifest_box_is_the_sessions_box(tmp_path: Path) -> None:
    # Bigger cuboids than the data set's, in a box simulated with them: the manifest says so.
    toml = "[session]\ndrop_s = 0.6\n[box.blocks]\nsmall_cuboid = [0.06, 0.03, 0.025]\n"
    session = simulate(tmp_path / "bigger_blocks.mcap", toml, seed=7, drops=2)
    data = BoomboxData(build_dataset([session], tmp_path / "cache", progress=False))
    expected = boombox_rs.BoxConfig.from_toml(toml).box
    assert data.box == expected and data.box.blocks["small_cuboid"] == (0.06, 0.03, 0.025)
    assert data.manifest["box"] == expected.to_dict()
    # Sessions of two boxes are not one data set.
    other = simulate(tmp_path / "default_blocks.mcap", "[session]\ndrop_s = 0.6\n", seed=7, drops=2)
    with pytest.raises(DatasetError, match="box description"):
        build_dataset([session, other], tmp_path / "cache", progress=False)
    # A manifest without the box says how to get one.
    manifest = json.loads((data.root / "manifest.json").read_text())
    del manifest["box"]
    (data.root / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match='no box description: expected a manifest with "box"'):
        _ = BoomboxData(data.root).box


def test_a_session_cut_off_by_a_killed_writer_gives_its_drops_up_to_the_cut(tmp_path: Path) -> None:
    whole = simulate(tmp_path / "whole.mcap", "[session]\ndrop_s = 0.6\n", seed=8, drops=6)
    data = whole.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])  # mid-file: no summary or footer, a partial chunk
    with pytest.warns(boombox_rs.TruncatedSessionWarning, match="cut.mcap"):
        root = build_dataset([cut], tmp_path / "cache", progress=False)
    manifest = json.loads((root / "manifest.json").read_text())
    (entry,) = manifest["cut_off"]
    assert entry["session"] == "cut" and entry["lost_bytes"] > 0, entry
    assert entry["description"].startswith("cut off after byte "), entry
    whole_manifest = json.loads(
        (build_dataset([whole], tmp_path / "cache", progress=False) / "manifest.json").read_text()
    )
    assert whole_manifest["cut_off"] == []
    assert 0 < manifest["counts"]["samples"] < whole_manifest["counts"]["samples"], (
        manifest["counts"],
        whole_manifest["counts"],
    )


def test_bad_inputs_are_clear_errors(tmp_path: Path, data_sessions: list[Path]) -> None:
    with pytest.raises(FileNotFoundError, match="nope.mcap"):
        build_dataset([tmp_path / "nope.mcap"], tmp_path, progress=False)
    with pytest.raises(DatasetError, match="at least one"):
        build_dataset([], tmp_path, progress=False)
    with pytest.raises(DatasetError, match="audio_margin"):
        build_dataset(data_sessions[:1], tmp_path, progress=False, audio_margin=-1)
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 64)
    with pytest.raises(ValueError, match="garbage.mcap"):
        build_dataset([garbage], tmp_path / "c", progress=False)
    # A session at another rate than the feature config's.
    with pytest.raises(ValueError, match="48000 Hz"):
        build_dataset(
            data_sessions[:1], tmp_path, progress=False, feature_config=boombox_rs.FeatureConfig(sample_rate=48000)
        )
