"""Independent references the Rust code is checked against: librosa, torchaudio and numpy.

This is the one implementation of the feature contract's references: the parity tests here and the
fixture generator `crates/boombox_dsp/tests/data/make_logmel_fixtures.py` both import it. A config
is a `boombox_rs.FeatureConfig` or a dict of its fields (what `FeatureConfig.to_dict` returns), so
the fixture generator needs neither the wheel nor torch (torch only for the torchaudio references).

The log-mel contract (`boombox_dsp::LogMel`), computed in float64:

    S   = librosa.feature.melspectrogram(y, sr, n_fft, hop, win_length, window, center, pad_mode,
                                         power, n_mels, fmin, fmax, htk, norm)      # [C, mels, T]
    dB  = librosa.power_to_db(S, ref=np.max, amin=amin, top_db=top_db)            # over all of S
    out = (dB + top_db) / top_db
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import librosa
import numpy as np

if TYPE_CHECKING:
    import boombox_rs

    ConfigLike = boombox_rs.FeatureConfig | Mapping[str, Any]


def params(config: ConfigLike) -> dict[str, Any]:
    """The config's fields as a dict."""
    return dict(config) if isinstance(config, Mapping) else dict(config.to_dict())


def as_float64(audio: np.ndarray) -> np.ndarray:
    """Audio as the contract reads it: int16 divided by 32768, floats upcast."""
    if audio.dtype == np.int16:
        return audio.astype(np.float64) / 32768.0
    return audio.astype(np.float64)


def to_db_unit(S: np.ndarray, config: ConfigLike) -> np.ndarray:
    """The contract's dB mapping on stacked power mels [C, mels, frames]: referenced to the
    maximum over all channels, floored top_db below it, mapped to [0, 1]."""
    c = params(config)
    db = librosa.power_to_db(S, ref=np.max, amin=c["amin"], top_db=c["top_db"])
    return (db + c["top_db"]) / c["top_db"]


def _norm(c: Mapping[str, Any]) -> str | None:
    return "slaney" if c["mel_norm"] == "slaney" else None


def librosa_mel_power(audio: np.ndarray, config: ConfigLike) -> np.ndarray:
    """librosa's mel spectrogram [C, mels, frames] of audio [C, N] (see `as_float64`)."""
    c = params(config)
    return librosa.feature.melspectrogram(
        y=as_float64(audio),
        sr=c["sample_rate"],
        n_fft=c["n_fft"],
        hop_length=c["hop"],
        win_length=c["win_length"],
        window=c["window"],
        center=c["center"],
        pad_mode=c["pad_mode"],
        power=c["power"],
        n_mels=c["n_mels"],
        fmin=c["fmin"],
        fmax=c["fmax"],
        htk=c["mel_scale"] == "htk",
        norm=_norm(c),
    )


def librosa_log_mel(audio: np.ndarray, config: ConfigLike) -> np.ndarray:
    """librosa's log-mel features [C, mels, frames] of audio [C, N] under `config`."""
    return to_db_unit(librosa_mel_power(audio, config), config)


def librosa_mel_filters(config: ConfigLike, dtype: type = np.float32) -> np.ndarray:
    """`librosa.filters.mel` [n_mels, n_fft // 2 + 1] for `config`."""
    c = params(config)
    return librosa.filters.mel(
        sr=c["sample_rate"],
        n_fft=c["n_fft"],
        n_mels=c["n_mels"],
        fmin=c["fmin"],
        fmax=c["fmax"],
        htk=c["mel_scale"] == "htk",
        norm=_norm(c),
        dtype=dtype,
    )


def torchaudio_mel_power(audio: np.ndarray, config: ConfigLike) -> np.ndarray:
    """torchaudio's MelSpectrogram [C, mels, frames] in float64 of audio [C, N]."""
    import torch
    import torchaudio

    c = params(config)
    window_fn = torch.hann_window if c["window"] == "hann" else torch.hamming_window
    transform = torchaudio.transforms.MelSpectrogram(
        sample_rate=c["sample_rate"],
        n_fft=c["n_fft"],
        win_length=c["win_length"],
        hop_length=c["hop"],
        f_min=c["fmin"],
        f_max=c["fmax"],
        n_mels=c["n_mels"],
        window_fn=window_fn,
        power=c["power"],
        center=c["center"],
        pad_mode=c["pad_mode"],
        norm=_norm(c),
        mel_scale=c["mel_scale"],
    ).to(torch.float64)
    with torch.no_grad():
        return transform(torch.from_numpy(as_float64(audio))).numpy()


def torchaudio_log_mel(audio: np.ndarray, config: ConfigLike) -> np.ndarray:
    """torchaudio's MelSpectrogram (float64) under `config`, then the contract's dB mapping."""
    return to_db_unit(torchaudio_mel_power(audio, config), config)


def torchaudio_mel_filters(config: ConfigLike) -> np.ndarray:
    """`torchaudio.functional.melscale_fbanks` for `config`, transposed to [n_mels, n_fft // 2 + 1]."""
    import torchaudio

    c = params(config)
    fmax = c["fmax"] if c["fmax"] is not None else c["sample_rate"] / 2
    fbanks = torchaudio.functional.melscale_fbanks(
        c["n_fft"] // 2 + 1, c["fmin"], fmax, c["n_mels"], c["sample_rate"], norm=_norm(c), mel_scale=c["mel_scale"]
    )
    return fbanks.numpy().T


def gcc_phat_numpy(a: np.ndarray, b: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Direct PHAT-weighted cross-correlation of b against a, lags -(n-1) ..= n-1."""
    n = len(a)
    nfft = 1 << (2 * n - 1).bit_length()
    A = np.fft.rfft(a, nfft)
    B = np.fft.rfft(b, nfft)
    R = np.conj(A) * B
    R /= np.maximum(np.abs(R), eps)
    r = np.fft.irfft(R, nfft)
    return np.concatenate([r[nfft - (n - 1) :], r[:n]])


def assert_features_close(ours: np.ndarray, ref: np.ndarray, tol: float = 1e-4) -> None:
    """Max abs difference <= tol, reported with where it happened."""
    assert ours.shape == ref.shape, f"shape {ours.shape} != reference {ref.shape}"
    diff = np.abs(ours.astype(np.float64) - ref)
    worst = np.unravel_index(int(np.argmax(diff)), diff.shape)
    assert diff.max() <= tol, (
        f"max abs difference {diff.max():.3g} > {tol} at {worst}: ours {ours[worst]:.6f}, reference {ref[worst]:.6f}"
    )
