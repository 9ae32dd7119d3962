"""A session log whose writer was killed: ``boomboxd record`` killed with SIGKILL leaves a file that ends
after its last complete chunk, without summary or footer. The stock ``mcap`` reader streams it up to there,
``boombox_rs.read_session`` reads it and says what was lost, and ``recover_session`` writes a complete,
indexed copy. Files cut by hand cover each kind of cut without the service."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
import warnings
from pathlib import Path
from typing import Any

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader

import boombox_rs
from boombox_rs import McapError, TruncatedSessionWarning

ROOT = Path(__file__).resolve().parents[3]
# boomboxd flushes its log (ending the chunk it is writing) at most a second apart, checked at each 1024-frame
# block (23 ms at 44.1 kHz): a kill loses at most that much audio, plus scheduling on a busy machine.
FLUSH_S = 1.0
SLACK_S = 0.1
RECORD_S = 8.0


def _boomboxd() -> Path:
    """The boomboxd binary of this tree, built as python/boombox/tests/test_service.py builds it (the command
    of `make test-rust`, so nothing is built twice); ``BOOMBOXD`` names another. Skips when it cannot be
    built."""
    if "BOOMBOXD" in os.environ:
        return Path(os.environ["BOOMBOXD"])
    cmd = ["cargo", "test", "--workspace", "--exclude", "boombox_rs", "--no-run", "-q"]
    try:
        built = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=3600)
    except (OSError, subprocess.TimeoutExpired) as e:
        pytest.skip(f"boomboxd cannot be built ({' '.join(cmd)}): {e}")
    path = ROOT / "target" / "debug" / "boomboxd"
    if built.returncode != 0 or not path.exists():
        pytest.skip(f"boomboxd cannot be built ({' '.join(cmd)}): {built.stderr[-2000:]}")
    return path


def _stock_messages(path: Path) -> tuple[list[int], BaseException | None]:
    """The log times of the messages the stock reader streams from ``path``, and what ended the stream
    (None: the file's end magic)."""
    times: list[int] = []
    with path.open("rb") as f:
        try:
            for _schema, _channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                times.append(message.log_time)
        except EndOfFile as e:
            return times, e
    return times, None


def _read_quietly(path: Path) -> dict[str, Any]:
    """read_session, failing on any warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return boombox_rs.read_session(path)


@pytest.fixture(scope="module")
def killed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    """A log of ``boomboxd record`` of a simulated source at real time, killed with SIGKILL after about
    RECORD_S s; with the seconds from the log's creation to the kill."""
    boomboxd = _boomboxd()
    folder = tmp_path_factory.mktemp("killed")
    out = folder / "rec.mcap"
    stderr = (folder / "stderr.txt").open("w")
    cmd = [str(boomboxd), "record", "--source", "sim:0", "--realtime", "--out", str(out)]
    # A session of its own: a Ctrl-C at the terminal does not reach it, and it starts with SIGINT's default.
    child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    try:
        # The log is created just before the first block is written (the pacer's clock starts there).
        deadline = time.monotonic() + 120
        while not any(folder.glob("rec*.mcap")):
            assert child.poll() is None, f"boomboxd record exited with {child.returncode}"
            assert time.monotonic() < deadline, "boomboxd record made no log in 120 s"
            time.sleep(0.005)
        created = time.monotonic()
        time.sleep(RECORD_S)
        assert child.poll() is None, f"boomboxd record exited early with {child.returncode}"
        killed_after = time.monotonic() - created
        child.send_signal(signal.SIGKILL)
        assert child.wait(timeout=10) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        stderr.close()
    logs = sorted(folder.glob("rec*.mcap"))
    assert len(logs) == 1, logs
    return logs[0], killed_after


def test_the_stock_reader_streams_a_killed_log_up_to_its_last_flush(killed: tuple[Path, float]) -> None:
    path, killed_after = killed
    times, end = _stock_messages(path)
    assert isinstance(end, EndOfFile), "the stock reader ends at the cut, not at an end magic"
    assert len(times) > 100
    # Audio time on the log's clock runs with the wall clock from the first block on (--realtime).
    kill_ns = times[0] + killed_after * 1e9
    lag_s = (kill_ns - max(times)) / 1e9
    assert -SLACK_S < lag_s < FLUSH_S + SLACK_S, f"the last message is {lag_s:.3f} s before the kill"


def test_read_session_reads_a_killed_log_and_reports_the_loss(killed: tuple[Path, float]) -> None:
    path, _ = killed
    times, _ = _stock_messages(path)
    size = path.stat().st_size
    with pytest.warns(TruncatedSessionWarning) as warned:
        session = boombox_rs.read_session(path)
    assert len(warned) == 1
    t = session["truncation"]
    assert t is not None
    message = str(warned[0].message)
    assert message == f"{path}: {t['description']}"
    assert message.startswith(f"{path}: cut off after byte {t['complete_bytes']} of {size}: "), message
    assert t["file_bytes"] == size and t["complete_bytes"] + t["lost_bytes"] == size
    assert not t["data_complete"] and "no summary or footer" in message
    # Everything the stock reader streams, and nothing more: whole 1024-frame blocks of 4 channels.
    assert t["messages"] == len(times) and t["last_log_time_ns"] == max(times)
    assert session["audio"].shape == (4, 1024 * len(times))
    assert session["audio_start_ns"] == times[0]
    if t["lost_bytes"]:
        assert t["partial_record"] is not None, t
        assert re.search(f"{t['lost_bytes']} bytes lost in a partial {t['partial_record']} record", message)
    # The stream gives the same and says so at its end (known once the end is read).
    reader = boombox_rs.SessionReader(path)
    assert reader.truncation is None
    with pytest.warns(TruncatedSessionWarning, match=re.escape(message)):
        frames = sum(item["audio"].shape[1] for item in reader if item["kind"] == "audio")
    assert frames == session["audio"].shape[1] and reader.truncation == t


def test_recover_session_writes_a_copy_the_stock_reader_reads_with_its_summary(
    killed: tuple[Path, float], tmp_path: Path
) -> None:
    path, _ = killed
    times, _ = _stock_messages(path)
    with pytest.warns(TruncatedSessionWarning):
        cut = boombox_rs.read_session(path)
    out = tmp_path / "recovered.mcap"
    summary = boombox_rs.recover_session(path, out)
    assert summary["input"] == str(path) and summary["output"] == str(out)
    assert summary["messages"] == len(times) and summary["topics"] == {"/boombox/audio": len(times)}
    assert (summary["first_log_time_ns"], summary["last_log_time_ns"]) == (min(times), max(times))
    assert summary["metadata_records"] == 2  # the session record and the box
    assert summary["truncation"] == cut["truncation"]
    assert summary["lost_bytes"] == cut["truncation"]["lost_bytes"]
    assert summary["output_bytes"] == out.stat().st_size
    assert not (tmp_path / "recovered.partial.mcap").exists()
    with out.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        index = reader.get_summary()
        assert index is not None and index.statistics is not None
        assert index.statistics.message_count == len(times) and len(index.chunk_indexes) > 0
        assert [m.log_time for _, _, m in reader.iter_messages()] == sorted(times)
        assert set(reader.get_header().library.split()) >= {"boombox_mcap", "recover"}
    recovered = _read_quietly(out)
    assert recovered["truncation"] is None
    assert (recovered["audio"] == cut["audio"]).all() and recovered["metadata"] == cut["metadata"]
    assert _stock_messages(out) == (times, None)


def test_recover_session_refuses_to_write_over_its_input(killed: tuple[Path, float], tmp_path: Path) -> None:
    path, _ = killed
    size = path.stat().st_size
    link = tmp_path / "link.mcap"
    link.symlink_to(path)
    for output in (path, link, path.parent / ".." / path.parent.name / path.name):
        with pytest.raises(McapError, match=re.escape(f"the output {output} is the input (both are {path.resolve()})")):
            boombox_rs.recover_session(path, output)
    assert path.stat().st_size == size


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bytes]:
    path = tmp_path_factory.mktemp("cut") / "session.mcap"
    boombox_rs.simulate_session(path, seed=2, session_id=0, drops=2)
    return path, path.read_bytes()


def test_a_complete_session_reports_nothing_lost(simulated: tuple[Path, bytes]) -> None:
    path, _ = simulated
    assert _read_quietly(path)["truncation"] is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reader = boombox_rs.SessionReader(path)
        assert sum(1 for _ in reader) > 0
    assert reader.truncation is None


def test_a_session_cut_in_the_middle_reads_up_to_its_last_chunk(simulated: tuple[Path, bytes], tmp_path: Path) -> None:
    path, data = simulated
    whole = _read_quietly(path)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.warns(TruncatedSessionWarning, match=re.escape(f"{cut}: cut off after byte ")):
        session = boombox_rs.read_session(cut)
    t = session["truncation"]
    assert t["file_bytes"] == len(data) // 2 and t["lost_bytes"] > 0 and t["partial_record"] == "Chunk"
    assert t["partial_record_bytes"] > t["lost_bytes"]
    frames = session["audio"].shape[1]
    assert 0 < frames < whole["audio"].shape[1]
    assert (session["audio"] == whole["audio"][:, :frames]).all()


def test_a_session_cut_in_its_header_or_damaged_before_its_end_is_an_error(
    simulated: tuple[Path, bytes], tmp_path: Path
) -> None:
    path, data = simulated
    cut = tmp_path / "header.mcap"
    cut.write_bytes(data[:5])
    expected = f"MCAP container {cut} ends inside its header, after 5 bytes: expected the 8-byte MCAP magic"
    with pytest.raises(McapError, match=re.escape(expected)):
        boombox_rs.read_session(cut)
    with pytest.raises(McapError, match=re.escape(expected)):
        list(boombox_rs.SessionReader(cut))
    flipped = bytearray(data)
    flipped[len(data) // 3] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(flipped))
    with pytest.raises(McapError, match=re.escape(f"MCAP container {bad}: the Chunk record at byte ")) as err:
        boombox_rs.read_session(bad)
    assert "is damaged: Chunk CRC failed (expected " in str(err.value)
    with pytest.raises(McapError, match="MCAP container"):
        boombox_rs.recover_session(bad, tmp_path / "out.mcap")
    assert not (tmp_path / "out.mcap").exists() and not (tmp_path / "out.partial.mcap").exists()
