"""Bad input gets a clear error naming what was expected and what was given."""

from __future__ import annotations

import numpy as np
import pytest

import boombox_rs
from boombox_rs import AudioError, FeatureConfig

N = FeatureConfig().window_samples


def test_wrong_dtype() -> None:
    with pytest.raises(AudioError, match="int16 or float32, got float64"):
        boombox_rs.log_mel(np.zeros((4, N)))
    with pytest.raises(AudioError, match="int16 or float32, got int32"):
        boombox_rs.detect_events(np.zeros((4, N), np.int32), 44100)


def test_not_an_array_or_wrong_shape() -> None:
    with pytest.raises(AudioError, match="numpy array"):
        boombox_rs.log_mel([[0.0] * N] * 4)  # type: ignore[arg-type]
    with pytest.raises(AudioError, match=r"2 dimensions, got shape \[65024\]"):
        boombox_rs.log_mel(np.zeros(N, np.float32))
    with pytest.raises(AudioError, match="3 dimensions"):
        boombox_rs.log_mel_batch(np.zeros((4, N), np.float32))


def test_wrong_channel_count() -> None:
    with pytest.raises(AudioError, match="expected 4 channels, got 3"):
        boombox_rs.log_mel(np.zeros((3, N), np.float32))
    with pytest.raises(AudioError, match="expected 4 channels, got 2"):
        boombox_rs.detect_events(np.zeros((2, 1000), np.int16), 44100)


def test_non_finite_names_channel_and_sample() -> None:
    x = np.zeros((4, N), np.float32)
    x[2, 1234] = np.nan
    with pytest.raises(AudioError, match="sample 1234 of channel 2 is NaN"):
        boombox_rs.log_mel(x)
    x[2, 1234] = 0.0
    x[1, 77] = np.inf
    with pytest.raises(AudioError, match="sample 77 of channel 1 is inf"):
        boombox_rs.log_mel(x)
    with pytest.raises(AudioError, match="sample 77 of channel 1"):
        boombox_rs.detect_events(x, 44100)
    with pytest.raises(AudioError, match="sample 77 of channel 1"):
        boombox_rs.gcc_phat(x[:, :4096], 44100)
    with pytest.raises(AudioError, match="sample 77 of channel 1"):
        boombox_rs.resample(x, 48000, 44100)


def test_empty_or_short_audio() -> None:
    with pytest.raises(AudioError, match=f"expected {N} samples per channel, got 0"):
        boombox_rs.log_mel(np.zeros((4, 0), np.int16))
    with pytest.raises(AudioError, match=f"expected {N} samples per channel, got 1000"):
        boombox_rs.log_mel(np.zeros((4, 1000), np.int16))
    with pytest.raises(AudioError, match=f"expected {N} samples per channel, got {N + 1}"):
        boombox_rs.log_mel(np.zeros((4, N + 1), np.int16))
    assert boombox_rs.detect_events(np.zeros((4, 0), np.int16), 44100) == []
    with pytest.raises(ValueError):
        boombox_rs.gcc_phat(np.zeros((4, 0), np.float32), 44100)


def test_sample_rate_mismatch_and_bad_config() -> None:
    with pytest.raises(AudioError, match="48000 Hz but the feature config expects 44100 Hz"):
        boombox_rs.detect_events(np.zeros((4, 100), np.int16), 48000)
    with pytest.raises(boombox_rs.ConfigError, match="n_mels 0"):
        FeatureConfig(n_mels=0)
    with pytest.raises(boombox_rs.ConfigError):
        boombox_rs.DetectorConfig.from_dict({"no_such_field": 1.0})
    with pytest.raises(boombox_rs.BoomboxError, match="rate"):
        boombox_rs.resample(np.zeros((4, 100), np.float32), 0, 44100)
