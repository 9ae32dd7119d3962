"""detect_events finds each drop once, with its window and per-channel measurements."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import boombox_rs
from boombox_rs import FeatureConfig

SR = 44100


def session(onsets_s: list[float], seconds: float, rng: np.random.Generator, peak: float = 0.2) -> np.ndarray:
    """Noise at -70 dBFS with drops: three bounces each, channel delays of 0, 11, 23 and 37 samples."""
    n = int(seconds * SR)
    x = rng.standard_normal((4, n)) * 10 ** (-70 / 20)
    delays = [0, 11, 23, 37]
    for onset in onsets_s:
        for bounce, (dt, level) in enumerate([(0.0, 1.0), (0.12, 0.5), (0.21, 0.25)]):
            for c in range(4):
                start = int((onset + dt) * SR) + delays[c]
                m = int(0.05 * SR)
                env = np.exp(-np.arange(m) / (0.006 * SR))
                burst = env * np.sin(2 * np.pi * (1500 + 300 * c + 100 * bounce) * np.arange(m) / SR)
                x[c, start : start + m] += peak * level * (1.0 - 0.1 * c) * burst
    return x.astype(np.float32)


def test_one_event_per_drop_with_window_and_channel_onsets(rng: np.random.Generator) -> None:
    config = FeatureConfig()
    x = session([1.0, 3.5, 6.0], 8.0, rng)
    events = boombox_rs.detect_events(x, SR, config)
    assert len(events) == 3
    for e, t in zip(events, [1.0, 3.5, 6.0], strict=True):
        true_onset = int(t * SR)
        assert abs(e.onset - true_onset) <= 3
        assert e.start == e.onset - config.pre_roll_samples
        assert e.length == config.window_samples == e.stop - e.start
        assert not e.overlapping and not e.clipped and not e.truncated
        onsets = e.channel_onsets
        assert all(o is not None for o in onsets)
        rel = [o - e.onset for o in onsets if o is not None]
        assert np.allclose(rel, [0, 11, 23, 37], atol=3)
        assert len(e.peak_dbfs) == 4 and max(e.peak_dbfs) < 0.0
        window = x[:, e.start : e.stop]
        assert boombox_rs.log_mel(window, config).shape == (4, 128, 128)


def test_int16_and_float32_agree(rng: np.random.Generator) -> None:
    x = session([0.5], 2.5, rng)
    pcm = np.round(x * 32767).astype(np.int16)
    a = boombox_rs.detect_events(x, SR)
    b = boombox_rs.detect_events(pcm, SR)
    assert [e.onset for e in a] == [e.onset for e in b]


def test_close_drops_are_flagged_overlapping(rng: np.random.Generator) -> None:
    events = boombox_rs.detect_events(session([1.0, 1.9], 4.0, rng), SR)
    assert len(events) == 2
    assert all(e.overlapping for e in events)


def test_clipping_and_silence(rng: np.random.Generator) -> None:
    x = np.clip(session([0.5], 2.5, rng, peak=3.0), -1.0, 1.0)
    events = boombox_rs.detect_events(x, SR)
    assert len(events) == 1 and events[0].clipped
    assert boombox_rs.detect_events(np.zeros((4, 3 * SR), np.int16), SR) == []


def test_detector_config_round_trip() -> None:
    assert boombox_rs.DetectorConfig() == boombox_rs.DetectorConfig.from_toml("")  # Python defaults = Rust's
    d = boombox_rs.DetectorConfig(threshold_db=25.0, min_gap_ms=300.0)
    assert d.to_dict()["threshold_db"] == 25.0 and d.min_gap_ms == 300.0
    assert boombox_rs.DetectorConfig.from_dict(d.to_dict()) == d
    assert boombox_rs.DetectorConfig.from_toml("threshold_db = 25.0\nmin_gap_ms = 300.0") == d


def test_detector_config_new_fields() -> None:
    d = boombox_rs.DetectorConfig()
    assert d.mains_hz == [50.0, 60.0] and d.hum_periods == 7
    assert d.band_edges_hz == [250.0, 750.0, 1500.0, 4000.0]
    assert (d.threshold_db, d.min_gap_ms, d.floor_segments) == (12.0, 500.0, 10)
    e = boombox_rs.DetectorConfig(mains_hz=[60.0], band_edges_hz=[500.0, 2000.0])
    assert boombox_rs.DetectorConfig.from_dict(e.to_dict()) == e
    with pytest.raises(boombox_rs.ConfigError, match=r"band_edges_hz\[1\] is 400 Hz, expected more than"):
        boombox_rs.DetectorConfig(band_edges_hz=[500.0, 400.0])
    with pytest.raises(boombox_rs.ConfigError, match=r"clip_level 2 must be in \[0.1, 1\]"):
        boombox_rs.DetectorConfig(clip_level=2.0)
    with pytest.raises(boombox_rs.ConfigError, match="hum_periods is -1"):
        boombox_rs.DetectorConfig(hum_periods=-1)


def blocks_of(audio: np.ndarray, sizes: list[int]) -> list[np.ndarray]:
    out, at, k = [], 0, 0
    while at < audio.shape[1]:
        n = sizes[k % len(sizes)]
        out.append(audio[:, at : at + n])
        at += n
        k += 1
    return out


def test_streaming_detector_gives_the_events_of_the_whole_recording(tmp_path: Path) -> None:
    # A simulated session (hum and noise on), pushed as a live stream would arrive: 1024-frame blocks,
    # and ragged ones (a sound card's odd periods, a resampler's uneven output).
    boombox_rs.simulate_session(tmp_path / "s.mcap", seed=4242, drops=4)
    session = boombox_rs.read_session(tmp_path / "s.mcap")
    audio, sr = session["audio"], session["sample_rate"]
    whole = boombox_rs.detect_events(audio, sr)
    firsts = [(int(t["impacts"]["time_ns"][0]) - session["audio_start_ns"]) * sr / 1e9 for t in session["truth"]]
    assert len(whole) == 4
    for e, first in zip(whole, firsts, strict=True):
        assert abs(e.onset - first) <= 0.005 * sr, (e, first)

    def summary(events: list[boombox_rs.Event]) -> list[tuple[object, ...]]:
        return [
            (e.onset, e.start, e.channel_onsets, e.peak_dbfs, e.clipped, e.overlapping, e.truncated) for e in events
        ]

    key = summary(whole)
    for sizes in ([1024], [1, 999, 4096, 17, 0, 30000], [audio.shape[1]]):
        for pcm in (audio, audio.astype(np.float32) / 32768):
            det = boombox_rs.EventDetector(sr)
            events = []
            for block in blocks_of(pcm, sizes):
                events += det.push(block)
            assert det.samples_seen == audio.shape[1]
            events += det.finish()
            assert det.samples_seen == 0  # finish() made it ready for a new stream
            got = summary(events)
            if pcm.dtype == np.int16:
                assert got == key, sizes
            else:  # the same samples as float32: the same timing
                assert [g[:3] for g in got] == [k[:3] for k in key], sizes


def test_streaming_detector_refuses_bad_blocks_and_says_what_it_listens_to(rng: np.random.Generator) -> None:
    det = boombox_rs.EventDetector(SR)
    assert det.bands == [(250.0, 750.0), (750.0, 1500.0), (1500.0, 4000.0), (4000.0, None)]
    assert det.detector == boombox_rs.DetectorConfig() and det.config == FeatureConfig()
    noise = (rng.standard_normal((4, SR)) * 10 ** (-70 / 20)).astype(np.float32)
    assert det.push(noise) == []
    floors = det.noise_floor_dbfs(0)
    # White noise at -70 dBFS, spread over the bands as their widths are.
    widths = np.array([500.0, 750.0, 2500.0, 18050.0])
    assert np.allclose(floors, -70 + 10 * np.log10(widths / 22050), atol=2.5), floors
    with pytest.raises(boombox_rs.AudioError, match="expected 4 channels, got 3"):
        det.push(noise[:3])
    bad = noise.copy()
    bad[1, 5] = np.nan
    with pytest.raises(boombox_rs.AudioError, match="sample 5 of channel 1"):
        det.push(bad)
    assert det.samples_seen == SR  # the refused blocks changed nothing
    with pytest.raises(boombox_rs.AudioError, match="channel 4 does not exist, expected 0 ..= 3"):
        det.noise_floor_dbfs(4)
    with pytest.raises(boombox_rs.AudioError, match="audio is at 48000 Hz but the feature config expects 44100 Hz"):
        boombox_rs.EventDetector(48000)
    det.reset()
    assert det.samples_seen == 0 and det.noise_floor_dbfs(0) == [-100.0] * 4
