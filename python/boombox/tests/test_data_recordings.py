"""Real-recording paths: a session's audio alone in an MCAP (as a box records it), its camera frames as a
ROS 2 bag or a PNG folder; the data set equals the one built from the session itself, its truth read
from the camera instead; and those camera labels agree with the simulator's truth."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.writer import Writer as Ros2Writer
from PIL import Image

import boombox_rs
from boombox.data import REASONS, BoomboxData, DatasetError, Recording, build_dataset, load_box_config
from boombox.model.pose import PoseTargets

IMAGE_MSGDEF = """std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def audio_only(session: Path, out: Path) -> Path:
    """Copies the /boombox/audio messages and the metadata records of a session, nothing else."""
    with open(session, "rb") as f, open(out, "wb") as g:
        reader = make_reader(f)
        writer = Writer(g)
        writer.start(profile="", library="test")
        channel_id = None
        for schema, channel, message in reader.iter_messages(topics=["/boombox/audio"]):
            if channel_id is None:
                assert schema is not None
                schema_id = writer.register_schema(schema.name, schema.encoding, schema.data)
                channel_id = writer.register_channel(channel.topic, channel.message_encoding, schema_id)
            writer.add_message(channel_id, message.log_time, message.data, message.publish_time)
        for record in reader.iter_metadata():
            if record.name == "boombox.session":
                # A recording knows its rate and channels, not the simulator's seeds.
                keep = {k: v for k, v in record.metadata.items() if k in ("sample_rate", "channels", "format")}
                writer.add_metadata(record.name, keep)
        writer.finish()
    return out


def frames_of(session: Path) -> list[tuple[str, int, np.ndarray]]:
    s = boombox_rs.read_session(session)
    frames = [("rgb", int(t), im) for t, im in zip(s["image_times_ns"], s["rgb"], strict=True)]
    frames += [("depth", int(t), d) for t, d in zip(s["depth_times_ns"], s["depth"], strict=True)]
    return frames


def write_bag(path: Path, frames: list[tuple[str, int, np.ndarray]], rgb_encoding: str, depth_encoding: str) -> Path:
    with open(path, "wb") as f:
        writer = Ros2Writer(f)
        schema = writer.register_msgdef("sensor_msgs/msg/Image", IMAGE_MSGDEF)
        for kind, t, image in sorted(frames, key=lambda fr: fr[1]):
            h, w = image.shape[:2]
            if kind == "rgb":
                pixels = image[:, :, ::-1] if rgb_encoding == "bgr8" else image
                data, encoding, step, topic = np.ascontiguousarray(pixels).tobytes(), rgb_encoding, 3 * w, "/cam/color"
            elif depth_encoding == "16UC1":
                mm = np.clip(np.rint(image), 0, 65535).astype("<u2")
                data, encoding, step, topic = mm.tobytes(), "16UC1", 2 * w, "/cam/depth"
            else:
                metres = (image.astype(np.float32) / np.float32(1000.0)).astype("<f4")
                data, encoding, step, topic = metres.tobytes(), "32FC1", 4 * w, "/cam/depth"
            msg = {
                "header": {"stamp": {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}, "frame_id": "cam"},
                "height": h,
                "width": w,
                "encoding": encoding,
                "is_bigendian": 0,
                "step": step,
                "data": data,
            }
            writer.write_message(topic, schema, msg, log_time=t + 5_000_000)  # logged a little after capture
        writer.finish()
    return path


def write_pngs(folder: Path, frames: list[tuple[str, int, np.ndarray]]) -> Path:
    for kind in ("rgb", "depth"):
        (folder / kind).mkdir(parents=True)
    for kind, t, image in frames:
        if kind == "rgb":
            Image.fromarray(np.ascontiguousarray(image)).save(folder / "rgb" / f"{t}.png")
        else:
            Image.fromarray(np.clip(np.rint(image), 0, 65535).astype(np.uint16)).save(folder / "depth" / f"{t}.png")
    return folder


@pytest.fixture(scope="module")
def data_reference(data_sessions: list[Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    session = data_sessions[0]
    folder = tmp_path_factory.mktemp("recording")
    box = boombox_rs.BoxConfig.from_toml(boombox_rs.read_session(session)["metadata"]["boombox.box_config"]["toml"])
    return {
        "session": session,
        "audio": audio_only(session, folder / "recorded.mcap"),
        "frames": frames_of(session),
        "box": box,
        "folder": folder,
        "from_session": BoomboxData(build_dataset([session], folder / "cache", progress=False)),
    }


def check_equal(built: BoomboxData, ref: BoomboxData, depth_atol: float, mask_pixels: int) -> None:
    assert len(built) == len(ref) > 0
    assert built.manifest["counts"]["drops"] == len(built)  # a recording's drops are its events
    assert built.manifest["counts"]["unmatched_events"] == 0
    assert [i["labels_from"] for i in built.manifest["inputs"]] == ["camera"]
    assert [i["labels_from"] for i in ref.manifest["inputs"]] == ["truth"]
    for a, b in zip(built.samples, ref.samples, strict=True):
        # labelled from the camera (test_camera_labels_agree_with_the_truth checks how well)
        assert a["session"] == "recorded" and a["shape"] in built.box.blocks
        assert set(a["truth"]) == {"x", "y", "yaw", "face_up", "leaning"}
        assert a["session_id"] is None and a["box_seed"] is None
        assert (a["onset_ns"], a["frame_time_ns"]) == (b["onset_ns"], b["frame_time_ns"])
    assert np.array_equal(built.audio, ref.audio)
    assert np.array_equal(built.features, ref.features)
    assert np.array_equal(built.rgb, ref.rgb)
    assert np.abs(built.depth - ref.depth).max() <= depth_atol
    assert int((built.mask != ref.mask).sum(axis=(1, 2)).max()) <= mask_pixels  # per sample
    assert built.manifest["camera"] == ref.manifest["camera"]
    assert built.manifest["box"] == ref.manifest["box"] and built.box == ref.box


@pytest.mark.parametrize(("rgb_encoding", "depth_encoding"), [("bgr8", "32FC1"), ("rgb8", "16UC1")])
def test_ros2_bag_frames(data_reference: dict[str, Any], rgb_encoding: str, depth_encoding: str) -> None:
    ref = data_reference
    bag = write_bag(ref["folder"] / f"frames_{depth_encoding}.mcap", ref["frames"], rgb_encoding, depth_encoding)
    rec = Recording(audio=ref["audio"], frames_bag=bag)
    built = BoomboxData(build_dataset([rec], ref["folder"] / "cache", progress=False, box_config=ref["box"]))
    atol = 1e-3 if depth_encoding == "32FC1" else 0.5
    check_equal(built, ref["from_session"], depth_atol=atol, mask_pixels=0 if atol < 0.01 else 8)
    assert built.manifest["inputs"][0]["frames"]["kind"] == "ros2_bag"


def test_png_folder_frames(data_reference: dict[str, Any]) -> None:
    ref = data_reference
    folder = write_pngs(ref["folder"] / "pngs", ref["frames"])
    rec = Recording(audio=ref["audio"], frames_dir=folder)
    built = BoomboxData(build_dataset([rec], ref["folder"] / "cache", progress=False, box_config=ref["box"]))
    check_equal(built, ref["from_session"], depth_atol=0.5, mask_pixels=8)
    # Without a box config the empty bin is the median of the label frames: the same masks, nearly.
    estimated = BoomboxData(build_dataset([rec], ref["folder"] / "cache", progress=False))
    inter = np.logical_and(estimated.mask, ref["from_session"].mask).sum()
    union = np.logical_or(estimated.mask, ref["from_session"].mask).sum()
    assert inter / union > 0.98
    assert estimated.manifest["background"]["depth_mm"] == pytest.approx(420.0, abs=2.0)
    assert estimated.box == boombox_rs.BoxDescription(), "without a box config: the default box"


def test_recording_errors(data_reference: dict[str, Any], tmp_path: Path) -> None:
    ref = data_reference
    with pytest.raises(DatasetError, match="exactly one of frames_bag and frames_dir"):
        Recording(audio=ref["audio"])
    with pytest.raises(DatasetError, match="no camera frames"):
        build_dataset([ref["audio"]], tmp_path, progress=False)
    bad = tmp_path / "bad"
    (bad / "rgb").mkdir(parents=True)
    (bad / "rgb" / "frame1.png").write_bytes(b"")
    with pytest.raises(DatasetError, match="<time_ns>.png"):
        build_dataset([Recording(audio=ref["audio"], frames_dir=bad)], tmp_path, progress=False)
    with pytest.raises(FileNotFoundError, match="missing.mcap"):
        Recording(audio=ref["audio"], frames_bag=tmp_path / "missing.mcap")  # checked when building
        build_dataset([Recording(audio=ref["audio"], frames_bag=tmp_path / "missing.mcap")], tmp_path, progress=False)


# --- labels from the camera, against the simulator's truth ---

AGREEMENT_DROPS = 60


def agreement(truth: BoomboxData, camera: BoomboxData) -> dict[str, float]:
    """How the camera's labels of the drops both data sets hold (matched by onset) agree with the truth:
    the fraction of the truth's samples labelled, the median and 90th percentile of the centre error (mm)
    and of the yaw error (degrees, modulo the true shape's ``yaw_period``), and the fraction with the right
    shape, the right face up (the same block axis up, or one of equal extent: ``PoseTargets.up_alike``; the
    camera cannot tell a face from its opposite) and the right leaning."""
    by_onset = {(s["input"], s["onset_ns"]): s for s in camera.samples}
    pairs = [
        (t, by_onset[(t["input"], t["onset_ns"])]) for t in truth.samples if (t["input"], t["onset_ns"]) in by_onset
    ]
    assert pairs, "no drop in both data sets"
    want, got = PoseTargets.of([t for t, _ in pairs], truth.box), PoseTargets.of([c for _, c in pairs], camera.box)
    centre_mm = 1000.0 * np.hypot(*(want.xy - got.xy).T)
    yaw_deg = []
    for t, c in pairs:
        period = boombox_rs.yaw_period(t["shape"], t["truth"]["face_up"], blocks=truth.box.blocks)
        d = (c["truth"]["yaw"] - t["truth"]["yaw"]) % period
        yaw_deg.append(math.degrees(min(d, period - d)))
    shape = want.shape == got.shape
    return {
        "labelled": len(pairs) / len(truth),
        "centre_mm": float(np.median(centre_mm)),
        "centre_mm_p90": float(np.percentile(centre_mm, 90)),
        "yaw_deg": float(np.median(yaw_deg)),
        "yaw_deg_p90": float(np.percentile(yaw_deg, 90)),
        "shape": float(shape.mean()),
        "face_up": float((shape & want.up_alike[np.arange(len(pairs)), got.up]).mean()),
        "leaning": float(np.mean([t["truth"]["leaning"] == c["truth"]["leaning"] for t, c in pairs])),
    }


def test_camera_labels_agree_with_the_truth(tmp_path: Path) -> None:
    """One simulated session built twice: as it is (the simulator's truth) and as a recording (its audio,
    its camera frames as a PNG folder, its box as the description calibrate writes, no truth topic)."""
    session = tmp_path / "session.mcap"
    boombox_rs.simulate_session(session, seed=0, session_id=2, drops=AGREEMENT_DROPS)
    config = boombox_rs.BoxConfig.from_toml(boombox_rs.read_session(session)["metadata"]["boombox.box_config"]["toml"])
    description = tmp_path / "box.toml"
    description.write_text(config.box.to_toml())
    recording = Recording(
        audio=audio_only(session, tmp_path / "recorded.mcap"),
        frames_dir=write_pngs(tmp_path / "frames", frames_of(session)),
    )
    truth = BoomboxData(build_dataset([session], tmp_path / "cache", progress=False))
    camera = BoomboxData(build_dataset([recording], tmp_path / "cache", progress=False, box_config=description))
    assert [i["labels_from"] for i in truth.manifest["inputs"]] == ["truth"]
    assert [i["labels_from"] for i in camera.manifest["inputs"]] == ["camera"]
    c = camera.manifest["counts"]
    assert c["samples"] + sum(c[r] for r in REASONS) == c["drops"]
    assert {e["reason"] for e in camera.manifest["excluded"]} <= set(REASONS)
    assert camera.box == config.box
    found = agreement(truth, camera)
    print("camera labels against the simulator's truth:", json.dumps({k: round(v, 3) for k, v in found.items()}))
    assert found["labelled"] > 0.9, found
    assert found["centre_mm"] < 5.0, found
    assert found["shape"] > 0.9, found
    assert found["face_up"] > 0.9, found
    assert found["yaw_deg"] < 5.0, found


def test_box_config_is_a_box_config_or_a_box_description(tmp_path: Path) -> None:
    """``build_dataset(box_config=)`` and ``--box-config`` read the simulator's BoxConfig TOML or the box
    description ``boomboxd --box`` reads; both give one box config (one cache key)."""
    description = boombox_rs.BoxDescription.from_dict({"geometry": {"length": 0.3}, "blocks": {"cube": [0.03] * 3}})
    wrapped = boombox_rs.BoxConfig.from_dict({"box": description.to_dict()})
    assert wrapped.box == description
    as_description, as_config = tmp_path / "box.toml", tmp_path / "box_config.toml"
    as_description.write_text(description.to_toml())
    as_config.write_text(wrapped.to_toml())
    for source in (as_description, str(as_config), description, wrapped):
        assert load_box_config(source) == wrapped, source
    # The description's tables under [box] are a BoxConfig too.
    nested = re.sub(r"^(\[+)", r"\1box.", description.to_toml(), flags=re.M)
    assert "[box.geometry]" in nested and "[[box.mics.mics]]" in nested
    assert boombox_rs.BoxConfig.from_toml(nested) == wrapped
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry]\nlength = 0.3\n[dynamics]\ndt = 0.001\n")
    with pytest.raises(DatasetError, match=r"(?s)as a BoxConfig: .*`geometry`.*as a box description: .*`dynamics`"):
        load_box_config(bad)
    with pytest.raises(FileNotFoundError):
        load_box_config(tmp_path / "missing.toml")
