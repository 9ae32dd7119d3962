"""AudioRing: the ring of recent audio event windows are cut from (the service's, from Rust).

A cut across pushes and gaps is numpy slicing of the concatenated stream with zeros for the gaps and
outside the stream, however the stream was split into blocks; trimming drops exactly the frames before
the trim, and a cut into them is an AudioError that states the range asked for and the range kept.
"""

from __future__ import annotations

import numpy as np
import pytest

import boombox_rs


def random_stream(rng: np.random.Generator, channels: int) -> list[np.ndarray | int]:
    """Pieces of a stream: int16 blocks [channels, n] and gaps (a frame count)."""
    pieces: list[np.ndarray | int] = []
    for _ in range(int(rng.integers(0, 12))):
        n = int(rng.integers(1, 300))
        if rng.random() < 0.3:
            pieces.append(n)
        else:
            pieces.append(rng.integers(-32768, 32768, (channels, n)).astype(np.int16))
    return pieces


def concatenated(pieces: list[np.ndarray | int], channels: int) -> np.ndarray:
    """The whole stream [channels, frames], zeros for the gaps."""
    parts = [np.zeros((channels, p), np.int16) if isinstance(p, int) else p for p in pieces]
    return np.concatenate(parts, axis=1) if parts else np.zeros((channels, 0), np.int16)


def expected_cut(stream: np.ndarray, a: int, b: int) -> np.ndarray:
    """Frames [a, b) of the stream, zeros before 0 and past its end."""
    channels, n = stream.shape
    pad = max(0, -a) + max(0, b - n) + 1
    padded = np.concatenate([np.zeros((channels, pad), np.int16), stream, np.zeros((channels, pad), np.int16)], axis=1)
    return padded[:, a + pad : b + pad]


def push_pieces(ring: boombox_rs.AudioRing, pieces: list[np.ndarray | int], rng: np.random.Generator) -> None:
    """Pushes the pieces, each split at random into blocks (audio and gaps alike)."""
    for p in pieces:
        n = p if isinstance(p, int) else p.shape[1]
        bounds = sorted({0, n, *rng.integers(0, n + 1, int(rng.integers(0, 4))).tolist()})
        for lo, hi in zip(bounds, bounds[1:], strict=False):
            if isinstance(p, int):
                ring.push_silence(hi - lo)
            else:
                ring.push(p[:, lo:hi])


@pytest.mark.parametrize("seed", range(40))
def test_a_cut_across_pushes_and_gaps_is_the_slice_of_the_whole_stream(seed: int) -> None:
    rng = np.random.default_rng(seed)
    channels = int(rng.integers(1, 5))
    pieces = random_stream(rng, channels)
    stream = concatenated(pieces, channels)
    whole = boombox_rs.AudioRing(channels)
    for p in pieces:
        whole.push_silence(p) if isinstance(p, int) else whole.push(p)
    split = boombox_rs.AudioRing(channels)
    push_pieces(split, pieces, rng)
    assert whole.end == split.end == stream.shape[1]
    assert whole.start == split.start == 0
    for _ in range(30):
        a = int(rng.integers(-100, stream.shape[1] + 100))
        b = a + int(rng.integers(0, 400))
        want = expected_cut(stream, a, b)
        got = split.cut(a, b)
        assert got.dtype == np.int16 and got.shape == (channels, b - a) and got.flags.c_contiguous
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(whole.cut(a, b), want)


def test_trim_drops_exactly_and_a_cut_into_dropped_audio_is_an_audio_error() -> None:
    rng = np.random.default_rng(7)
    block = rng.integers(-1000, 1000, (4, 100)).astype(np.int16)
    ring = boombox_rs.AudioRing(4)
    ring.push(block)
    ring.push_silence(50)
    ring.push(block)
    stream = concatenated([block, 50, block], 4)
    ring.trim(-10)  # before the start: nothing happens
    assert ring.start == 0
    ring.trim(120)
    assert (ring.start, ring.end) == (120, 250)
    np.testing.assert_array_equal(ring.cut(120, 300), expected_cut(stream, 120, 300))
    with pytest.raises(boombox_rs.AudioError) as e:
        ring.cut(119, 130)
    assert str(e.value) == (
        "frames 119..130 were asked for, but the audio kept is frames 120..250: expected a range from frame 120 on "
        "(frames 0..120 were already dropped; frames before 0 and from 250 on read as zeros)"
    )
    assert isinstance(e.value, boombox_rs.BoomboxError) and isinstance(e.value, ValueError)
    # Before frame 0 there never was audio: zeros, not an error, as long as no dropped frame is asked for.
    np.testing.assert_array_equal(ring.cut(-5, 0), np.zeros((4, 5), np.int16))
    with pytest.raises(boombox_rs.AudioError):
        ring.cut(-5, 1)
    # Trimming beyond the end keeps the clock going: the next block lands at the end.
    ring.trim(10_000)
    assert (ring.start, ring.end) == (250, 250)
    ring.push(block)
    np.testing.assert_array_equal(ring.cut(250, 360), expected_cut(concatenated([block], 4), 0, 110))


def test_keep_bounds_the_audio_kept() -> None:
    ring = boombox_rs.AudioRing(2, keep=1000)
    assert ring.keep == 1000 and boombox_rs.AudioRing(2).keep is None
    block = np.arange(2 * 96, dtype=np.int16).reshape(2, 96)
    for _ in range(50):
        ring.push(block)
        assert ring.end - ring.start == min(ring.end, 1000)
    ring.cut(ring.end - 1000, ring.end)
    with pytest.raises(boombox_rs.AudioError, match="already dropped"):
        ring.cut(ring.end - 1001, ring.end)
    ring.reset(7)
    assert (ring.start, ring.end) == (7, 7)
    assert repr(ring) == "AudioRing(channels=2, keep=1000, start=7, end=7)"


def test_cut_into_out_writes_in_place() -> None:
    ring = boombox_rs.AudioRing(3)
    block = np.arange(30, dtype=np.int16).reshape(3, 10)
    ring.push(block)
    batch = np.full((2, 3, 14), 99, np.int16)
    returned = ring.cut(-2, 12, out=batch[1])
    assert returned is not None and np.shares_memory(returned, batch)
    np.testing.assert_array_equal(batch[1], expected_cut(block, -2, 12))
    assert (batch[0] == 99).all()
    # Rows that are contiguous are enough: a column slice of a wider array works.
    wide = np.full((3, 20), 99, np.int16)
    ring.cut(0, 10, out=wide[:, 5:15])
    np.testing.assert_array_equal(wide[:, 5:15], block)
    assert (wide[:, :5] == 99).all() and (wide[:, 15:] == 99).all()
    with pytest.raises(boombox_rs.AudioError, match=r"out has shape \[3, 13\], expected \[3, 14\]"):
        ring.cut(-2, 12, out=np.zeros((3, 13), np.int16))
    with pytest.raises(boombox_rs.AudioError, match="int16"):
        ring.cut(0, 10, out=np.zeros((3, 10), np.float32))
    with pytest.raises(boombox_rs.AudioError, match="not contiguous"):
        ring.cut(0, 10, out=np.zeros((3, 20), np.int16)[:, ::2])
    frozen = np.zeros((3, 10), np.int16)
    frozen.flags.writeable = False
    with pytest.raises(boombox_rs.AudioError, match="cannot be written"):
        ring.cut(0, 10, out=frozen)


def test_bad_input_says_what_is_wrong_and_changes_nothing() -> None:
    ring = boombox_rs.AudioRing(4)
    with pytest.raises(boombox_rs.AudioError, match="expected 4 channels, got 3"):
        ring.push(np.zeros((3, 10), np.int16))
    with pytest.raises(boombox_rs.AudioError, match="must be int16, got float32"):
        ring.push(np.zeros((4, 10), np.float32))
    with pytest.raises(boombox_rs.AudioError, match="must have 2 dimensions"):
        ring.push(np.zeros(10, np.int16))
    with pytest.raises(boombox_rs.AudioError, match="numpy array of int16, got list"):
        ring.push([[0] * 4] * 4)  # type: ignore[arg-type]
    assert ring.end == 0
    with pytest.raises(boombox_rs.BoomboxError, match="expected a <= b, got b 3 before a 5"):
        ring.cut(5, 3)
    with pytest.raises(boombox_rs.BoomboxError, match=r"frames is -1, expected an integer in 0 \.\.="):
        ring.push_silence(-1)
    with pytest.raises(boombox_rs.BoomboxError, match="an audio ring needs at least 1 channels, got 0"):
        boombox_rs.AudioRing(0)
    ring.push_silence(2**64 - 2)
    with pytest.raises(boombox_rs.BoomboxError, match="overflow the frame counter"):
        ring.push_silence(2)
    # Non-contiguous input is copied: a Fortran-ordered or strided block pushes the same frames.
    ring = boombox_rs.AudioRing(2)
    block = np.arange(20, dtype=np.int16).reshape(2, 10)
    ring.push(np.asfortranarray(block))
    ring.push(np.repeat(block, 2, axis=1)[:, ::2])
    np.testing.assert_array_equal(ring.cut(0, 20), np.concatenate([block, block], axis=1))
    assert ring.cut(3, 3).shape == (2, 0)
