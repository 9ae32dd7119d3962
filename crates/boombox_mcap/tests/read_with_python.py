"""Cross-check: read a Boombox session MCAP with the Python `mcap` + `mcap-protobuf-support` readers.

Usage: read_with_python.py SESSION.mcap EXPECTED_DIR

EXPECTED_DIR holds what the Rust test (tests/python.rs) wrote: expected.json (sizes, times, truth,
metadata), audio.bin (planar int16 little-endian, [channels, frames]), rgb_<i>.bin (uint8 rows of
R, G, B) and depth_<i>.bin (float32 little-endian, millimetres). Exits non-zero with a message
naming the first mismatch.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

BLOCK_FRAMES = 1024
EXPECTED_SCHEMAS = {
    "/boombox/audio": ("foxglove.RawAudio", "protobuf", "protobuf"),
    "/camera/rgb": ("foxglove.RawImage", "protobuf", "protobuf"),
    "/camera/depth": ("foxglove.RawImage", "protobuf", "protobuf"),
    "/boombox/truth/pose": ("boombox.PoseTruth", "jsonschema", "json"),
    "/boombox/truth/impacts": ("boombox.ImpactsTruth", "jsonschema", "json"),
}


def check(condition: bool, what: str) -> None:
    if not condition:
        raise SystemExit(f"read_with_python: mismatch: {what}")


def stamp_ns(timestamp) -> int:
    # foxglove.Timestamp is google.protobuf.Timestamp on the wire: seconds and nanos.
    return timestamp.seconds * 1_000_000_000 + timestamp.nanos


def frame_time(start: int, frame: int, rate: int) -> int:
    return start + (frame * 1_000_000_000 + rate // 2) // rate


def main(mcap_path: Path, expected_dir: Path) -> None:
    exp = json.loads((expected_dir / "expected.json").read_text())
    rate, channels, start = exp["sample_rate"], exp["channels"], exp["audio_start_ns"]
    with open(mcap_path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        check(summary is not None, "the file has a summary section")
        for channel in summary.channels.values():
            if channel.topic in EXPECTED_SCHEMAS:
                schema = summary.schemas[channel.schema_id]
                found = (schema.name, schema.encoding, channel.message_encoding)
                check(found == EXPECTED_SCHEMAS[channel.topic], f"{channel.topic} schema {found}")
        topics = {c.topic for c in summary.channels.values()}
        check(topics == set(EXPECTED_SCHEMAS), f"topics {sorted(topics)}")

        # Audio: RawAudio decoded by the protobuf decoder built from the file's own descriptors.
        blocks = []
        for k, (_, _, message, audio) in enumerate(reader.iter_decoded_messages(topics=["/boombox/audio"])):
            check(audio.format == "pcm-s16", f"block {k} format {audio.format!r}")
            check(audio.sample_rate == rate, f"block {k} sample_rate {audio.sample_rate}")
            check(audio.number_of_channels == channels, f"block {k} channels {audio.number_of_channels}")
            t = frame_time(start, k * BLOCK_FRAMES, rate)
            check(stamp_ns(audio.timestamp) == t, f"block {k} timestamp {stamp_ns(audio.timestamp)} != {t}")
            check(message.log_time == t, f"block {k} log time {message.log_time} != {t}")
            blocks.append(np.frombuffer(audio.data, dtype="<i2").reshape(-1, channels))
        sizes = [len(b) for b in blocks]
        check(
            all(s == BLOCK_FRAMES for s in sizes[:-1]) and 0 < sizes[-1] <= BLOCK_FRAMES,
            f"block sizes {sizes}",
        )
        audio = np.concatenate(blocks).T
        want = np.fromfile(expected_dir / "audio.bin", dtype="<i2").reshape(channels, -1)
        check(audio.shape == want.shape, f"audio shape {audio.shape} != {want.shape}")
        check(np.array_equal(audio, want), "audio samples")

        # Images.
        for topic, key, dtype, encoding, per_pixel in [
            ("/camera/rgb", "rgb", np.uint8, "rgb8", 3),
            ("/camera/depth", "depth", np.dtype("<f4"), "32FC1", 4),
        ]:
            images = [(m, img) for _, _, m, img in reader.iter_decoded_messages(topics=[topic])]
            check(len(images) == len(exp[key]), f"{topic} count {len(images)}")
            for i, ((message, img), e) in enumerate(zip(images, exp[key], strict=True)):
                check(img.encoding == encoding, f"{topic} {i} encoding {img.encoding!r}")
                check((img.width, img.height) == (e["width"], e["height"]), f"{topic} {i} size")
                check(img.step == img.width * per_pixel, f"{topic} {i} step {img.step}")
                check(stamp_ns(img.timestamp) == e["time_ns"] == message.log_time, f"{topic} {i} time")
                got = np.frombuffer(img.data, dtype=dtype)
                want = np.fromfile(expected_dir / f"{key}_{i}.bin", dtype=dtype)
                # Compare bits, so NaN payloads and -0.0 count.
                check(got.tobytes() == want.tobytes(), f"{topic} {i} pixels")
                if key == "depth":
                    check(float(np.nanmax(got[np.isfinite(got)])) > 100.0, "depth is in millimetres")

        # Ground truth: plain JSON.
        poses = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/boombox/truth/pose"])]
        impacts = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/boombox/truth/impacts"])]
        check(poses == [t["pose"] for t in exp["truth"]], "truth poses")
        want_impacts = [{"drop_id": t["pose"]["drop_id"], "impacts": t["impacts"]} for t in exp["truth"]]
        check(impacts == want_impacts, "truth impacts")

        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        check(metadata == exp["metadata"], f"metadata {metadata}")
    frames = audio.shape[1]
    print(
        f"read_with_python: ok: {len(blocks)} audio blocks ({frames} frames x {channels} ch), "
        f"{len(exp['rgb'])} rgb, {len(exp['depth'])} depth, {len(poses)} truths, {len(metadata)} metadata"
    )


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]))
