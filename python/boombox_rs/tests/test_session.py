"""read_session on a simulated session, cross-checked with the reference Python readers (`mcap` and
`mcap-protobuf-support`, which decode foxglove.RawAudio / RawImage from the file's own descriptors)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import boombox_rs
from boombox_rs import FileError, McapError

DROPS = 3
SEED = 11
FACES = {"+x", "-x", "+y", "-y", "+z", "-z"}


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], dict[str, Any]]:
    path = tmp_path_factory.mktemp("session") / "session.mcap"
    summary = boombox_rs.simulate_session(path, seed=SEED, session_id=2, drops=DROPS)
    return path, summary, boombox_rs.read_session(path)


def stamp_ns(timestamp: Any) -> int:
    return int(timestamp.seconds) * 1_000_000_000 + int(timestamp.nanos)


def test_summary_and_layout(simulated: tuple[Path, dict[str, Any], dict[str, Any]]) -> None:
    path, summary, s = simulated
    assert summary["path"] == str(path) and summary["session_id"] == 2 and summary["drops"] == DROPS
    assert sum(summary["per_shape"].values()) == DROPS
    assert set(summary["per_shape"]) == {"cube", "small_cuboid", "large_cuboid"}
    rate = s["sample_rate"]
    assert rate == 44100 and s["channels"] == 4
    audio = s["audio"]
    assert audio.dtype == np.int16 and audio.shape[0] == 4
    assert audio.shape[1] == pytest.approx(summary["duration_s"] * rate, abs=1024)
    assert summary["duration_s"] >= DROPS * boombox_rs.BoxConfig().to_dict()["session"]["drop_s"]
    assert s["rgb"].shape == (DROPS, 128, 128, 3) and s["rgb"].dtype == np.uint8
    assert s["depth"].shape == (DROPS, 128, 128) and s["depth"].dtype == np.float32
    times = s["image_times_ns"]
    assert times.shape == (DROPS,) and np.all(np.diff(times.astype(np.int64)) > 0)
    assert np.array_equal(times, s["depth_times_ns"])
    assert len(s["gaps"]["frame"]) == 0
    assert s["other_topics"] == {}
    # The session stores the box config it was simulated with: the defaults with its drop count.
    toml = s["metadata"]["boombox.box_config"]["toml"]
    assert boombox_rs.BoxConfig.from_toml(toml) == boombox_rs.BoxConfig.from_dict({"session": {"drops": DROPS}})
    assert s["metadata"]["boombox.session"]["sample_rate"] == "44100"


def test_truth_is_consistent_with_the_images(simulated: tuple[Path, dict[str, Any], dict[str, Any]]) -> None:
    _, summary, s = simulated
    truth = s["truth"]
    assert [t["drop_id"] for t in truth] == sorted({t["drop_id"] for t in truth})
    shapes = [t["shape"] for t in truth]
    assert {n: shapes.count(n) for n in summary["per_shape"]} == summary["per_shape"]
    audio_end = s["audio_start_ns"] + s["audio"].shape[1] * 1e9 / s["sample_rate"]
    for t, image_time, depth in zip(truth, s["image_times_ns"], s["depth"], strict=True):
        assert t["face_up"] in FACES
        assert np.linalg.norm(t["rotation"]) == pytest.approx(1.0, abs=1e-6)  # rapier works in f32
        assert t["position"][:2].tolist() == pytest.approx([t["pose"]["x"], t["pose"]["y"]], abs=1e-9)
        # The image is taken when the block has settled, and the audio covers the impacts.
        assert image_time >= t["settle_time_ns"]
        imp = t["impacts"]
        assert len(imp["time_ns"]) > 0 and imp["point"].shape == (len(imp["time_ns"]), 3)
        assert np.all(np.diff(imp["time_ns"].astype(np.int64)) >= 0)
        assert s["audio_start_ns"] < imp["time_ns"][0] and imp["time_ns"][-1] < audio_end
        assert t["settle_time_ns"] >= imp["time_ns"][0]
        assert np.all(imp["impulse"] >= 0) and np.all(imp["normal_speed"] >= 0)
        # The depth image shows the block where the truth says it lies.
        pose = boombox_rs.pose_from_mask(depth < 415.0)
        assert pose is not None
        if not t["leaning"]:
            assert math.hypot(pose["x"] - t["pose"]["x"], pose["y"] - t["pose"]["y"]) < 0.006, (pose, t)


def test_python_mcap_readers_see_the_same_session(simulated: tuple[Path, dict[str, Any], dict[str, Any]]) -> None:
    path, _, s = simulated
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        schemas = {c.topic: (summary.schemas[c.schema_id].name, c.message_encoding) for c in summary.channels.values()}
        assert schemas == {
            "/boombox/audio": ("foxglove.RawAudio", "protobuf"),
            "/camera/rgb": ("foxglove.RawImage", "protobuf"),
            "/camera/depth": ("foxglove.RawImage", "protobuf"),
            "/boombox/truth/pose": ("boombox.PoseTruth", "json"),
            "/boombox/truth/impacts": ("boombox.ImpactsTruth", "json"),
        }

        blocks = []
        first_stamp = None
        for _, _, message, audio in reader.iter_decoded_messages(topics=["/boombox/audio"]):
            assert audio.format == "pcm-s16" and audio.number_of_channels == 4
            assert audio.sample_rate == s["sample_rate"]
            assert stamp_ns(audio.timestamp) == message.log_time
            first_stamp = stamp_ns(audio.timestamp) if first_stamp is None else first_stamp
            blocks.append(np.frombuffer(audio.data, dtype="<i2").reshape(-1, 4))
        assert all(len(b) == 1024 for b in blocks[:-1])
        assert first_stamp == s["audio_start_ns"]
        assert np.array_equal(np.concatenate(blocks).T, s["audio"])

        for topic, key, dtype, encoding in [
            ("/camera/rgb", "rgb", np.uint8, "rgb8"),
            ("/camera/depth", "depth", np.dtype("<f4"), "32FC1"),
        ]:
            images = [(m, img) for _, _, m, img in reader.iter_decoded_messages(topics=[topic])]
            assert len(images) == DROPS
            for i, (message, img) in enumerate(images):
                assert img.encoding == encoding and (img.width, img.height) == (128, 128)
                assert stamp_ns(img.timestamp) == message.log_time == s["image_times_ns"][i]
                assert np.frombuffer(img.data, dtype=dtype).tobytes() == s[key][i].tobytes()

        poses = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/boombox/truth/pose"])]
        impacts = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/boombox/truth/impacts"])]
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}

    assert metadata == s["metadata"]
    assert len(poses) == len(impacts) == DROPS
    for t, p, im in zip(s["truth"], poses, impacts, strict=True):
        for key in ("drop_id", "shape", "face_up", "leaning", "settle_time_ns"):
            assert t[key] == p[key], key
        assert t["pose"] == {k: p[k] for k in ("x", "y", "yaw")}
        assert t["position"].tolist() == [p["position"][k] for k in "xyz"]
        assert t["rotation"].tolist() == [p["orientation"][k] for k in "wxyz"]  # (w, x, y, z) in Python
        assert im["drop_id"] == t["drop_id"]
        ours = t["impacts"]
        assert ours["time_ns"].tolist() == [i["time_ns"] for i in im["impacts"]]
        assert ours["point"].tolist() == [[i["point"][k] for k in "xyz"] for i in im["impacts"]]
        assert ours["surface"] == [i["surface"] for i in im["impacts"]]
        assert ours["impulse"].tolist() == [i["impulse"] for i in im["impacts"]]
        assert ours["normal_speed"].tolist() == [i["normal_speed"] for i in im["impacts"]]


def test_read_errors(tmp_path: Path) -> None:
    missing = tmp_path / "missing.mcap"
    with pytest.raises(FileError, match="missing.mcap") as err:
        boombox_rs.read_session(missing)
    assert isinstance(err.value, OSError)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an MCAP file" * 10)
    with pytest.raises(McapError, match="MCAP container"):
        boombox_rs.read_session(junk)
    with pytest.raises(ValueError):
        boombox_rs.read_session(junk)


def test_simulating_into_an_impossible_path_is_an_os_error(tmp_path: Path) -> None:
    not_a_folder = tmp_path / "plain_file"
    not_a_folder.write_text("a file, not a folder")
    with pytest.raises(OSError, match="plain_file"):
        boombox_rs.simulate_session(not_a_folder / "s.mcap", drops=1)
