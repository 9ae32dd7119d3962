"""Real-recording paths: a session's audio alone in an MCAP (as a box records it), its camera frames as a
ROS 2 bag or a PNG folder; the data set equals the one built from the session itself, less the truth."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.writer import Writer as Ros2Writer
from PIL import Image

import boombox_rs
from boombox.data import BoomboxData, DatasetError, Recording, build_dataset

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
    for a, b in zip(built.samples, ref.samples, strict=True):
        assert a["session"] == "recorded" and a["truth"] is None and a["shape"] is None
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
