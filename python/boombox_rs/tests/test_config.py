"""FeatureConfig: defaults, fingerprint, TOML and dict round trips, validation errors."""

from __future__ import annotations

import pytest

import boombox_rs
from boombox_rs import ConfigError, FeatureConfig

# The same golden value the Rust test pins: the contract of every exported model.
GOLDEN_DEFAULT_FINGERPRINT = "4d7ff1f2b90913ee6870185a2eb671895397d7f2ca297f3c338a48f0557c64bc"


def test_python_defaults_are_the_rust_defaults() -> None:
    assert FeatureConfig() == FeatureConfig.from_toml("")
    assert FeatureConfig().fingerprint() == GOLDEN_DEFAULT_FINGERPRINT


def test_default_values_match_the_design() -> None:
    c = FeatureConfig()
    assert (c.sample_rate, c.channels, c.n_fft, c.hop, c.n_mels, c.frames) == (44100, 4, 2048, 512, 128, 128)
    assert (c.window, c.mel_scale, c.mel_norm, c.pad_mode, c.center) == ("hann", "slaney", "slaney", "constant", True)
    assert c.window_samples == 65024
    assert c.pre_roll_samples == 882
    assert c.feature_shape == (4, 128, 128)
    assert c.fmax is None


def test_round_trips() -> None:
    c = FeatureConfig(n_mels=64, fmax=16000.0, mel_scale="htk", mel_norm="none", channels=2)
    assert FeatureConfig.from_toml(c.to_toml()) == c
    assert FeatureConfig.from_dict(c.to_dict()) == c
    assert c.to_dict()["mel_scale"] == "htk"
    assert c.fingerprint() != FeatureConfig().fingerprint()
    assert FeatureConfig(fmax=22050.0).fingerprint() == GOLDEN_DEFAULT_FINGERPRINT


def test_validation_errors_are_value_errors_with_the_rust_message() -> None:
    with pytest.raises(ConfigError, match="fmax 30000 Hz exceeds Nyquist 22050 Hz"):
        FeatureConfig(fmax=30000.0)
    with pytest.raises(ValueError, match="win_length 4096 must be between 1 and n_fft 2048"):
        FeatureConfig(win_length=4096)
    with pytest.raises(ConfigError, match="window"):
        FeatureConfig(window="blackman")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="n_mel"):
        FeatureConfig.from_toml("n_mel = 3")
    with pytest.raises(ConfigError, match="hop 0"):
        FeatureConfig.from_dict({"hop": 0})
    assert issubclass(boombox_rs.ConfigError, boombox_rs.BoomboxError)
    assert issubclass(boombox_rs.BoomboxError, ValueError)


def test_configs_are_immutable() -> None:
    c = FeatureConfig()
    with pytest.raises(AttributeError):
        c.n_mels = 64  # type: ignore[misc]
