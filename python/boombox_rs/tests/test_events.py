"""detect_events finds each drop once, with its window and per-channel measurements."""

from __future__ import annotations

import numpy as np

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
