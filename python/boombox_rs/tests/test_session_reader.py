"""SessionReader: a session streamed item by item gives what read_session reads whole."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import boombox_rs
from boombox_rs import McapError, NoSuchFileError, TruncatedSessionWarning


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    path = tmp_path_factory.mktemp("reader") / "session.mcap"
    boombox_rs.simulate_session(path, seed=4, session_id=1, drops=3)
    return path, boombox_rs.read_session(path)


def items(path: Path, **kwargs: Any) -> list[dict[str, Any]]:
    return list(boombox_rs.SessionReader(path, **kwargs))


@pytest.mark.parametrize("audio_frames", [0, 5000, 1 << 20])
def test_streamed_items_equal_the_whole_session(simulated: tuple[Path, dict[str, Any]], audio_frames: int) -> None:
    path, whole = simulated
    reader = boombox_rs.SessionReader(path, audio_frames=audio_frames)
    assert reader.metadata == whole["metadata"]  # the leading records, read on open
    assert reader.path == path
    got = list(reader)
    kinds = [it["kind"] for it in got]
    assert set(kinds) <= {"metadata", "audio", "gap", "rgb", "depth", "truth"}
    assert reader.audio_format == (whole["sample_rate"], whole["channels"], whole["audio_start_ns"])
    audio = [it for it in got if it["kind"] == "audio"]
    # Blocks follow one another on the sample clock and join into the whole session's audio.
    frame = 0
    for it in audio:
        assert it["first_frame"] == frame and it["audio"].dtype == np.int16 and it["audio"].shape[0] == 4
        assert it["audio"].flags.c_contiguous
        assert it["time_ns"] == whole["audio_start_ns"] + round(frame * 1e9 / whole["sample_rate"])
        frame += it["audio"].shape[1]
    assert np.array_equal(np.concatenate([it["audio"] for it in audio], axis=1), whole["audio"])
    if audio_frames == 0:
        assert max(it["audio"].shape[1] for it in audio) == 1024  # the blocks as stored
    else:
        # Merged up to the chunk size; only images (one per drop) and the end cut a chunk short.
        short = [it for it in audio[:-1] if it["audio"].shape[1] < audio_frames]
        assert len(short) <= len(whole["truth"])
    rgb = [it for it in got if it["kind"] == "rgb"]
    depth = [it for it in got if it["kind"] == "depth"]
    assert np.array_equal(np.stack([it["rgb"] for it in rgb]), whole["rgb"])
    assert np.array_equal(np.stack([it["depth"] for it in depth]), whole["depth"])
    assert [it["time_ns"] for it in rgb] == whole["image_times_ns"].tolist()
    truth = [it for it in got if it["kind"] == "truth"]
    assert len(truth) == len(whole["truth"])
    for t, w in zip(truth, whole["truth"], strict=True):
        assert {k for k in t if k != "kind"} == set(w)
        assert (t["drop_id"], t["shape"], t["pose"], t["face_up"]) == (
            w["drop_id"],
            w["shape"],
            w["pose"],
            w["face_up"],
        )
        assert np.array_equal(t["impacts"]["time_ns"], w["impacts"]["time_ns"])
        assert np.array_equal(t["rotation"], w["rotation"])
    # Each drop's images and truth come after the audio up to its settle time (file order).
    first_image = kinds.index("rgb")
    assert kinds[:2] == ["metadata", "metadata"] and "audio" in kinds[:first_image]


def test_errors_are_clear(simulated: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    path, _ = simulated
    with pytest.raises(NoSuchFileError, match="nope.mcap"):
        boombox_rs.SessionReader(tmp_path / "nope.mcap")
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    # A cut file (its writer killed) is read up to its last complete chunk, and says so at its end.
    reader = boombox_rs.SessionReader(cut)
    with pytest.warns(TruncatedSessionWarning, match=re.escape(f"{cut}: cut off after byte ")):
        kinds = [it["kind"] for it in reader]
    assert "audio" in kinds
    assert reader.truncation is not None and reader.truncation["file_bytes"] == len(data) // 2
    flipped = bytearray(data)
    flipped[len(data) // 3] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(flipped))
    with pytest.raises(McapError):
        items(bad)
    with pytest.raises(OverflowError):
        boombox_rs.SessionReader(path, audio_frames=-1)
