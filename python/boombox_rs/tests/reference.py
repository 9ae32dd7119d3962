"""Independent references the Rust code is checked against: librosa, torchaudio and numpy."""

from __future__ import annotations

import librosa
import numpy as np

import boombox_rs


def to_db_unit(S: np.ndarray, config: boombox_rs.FeatureConfig) -> np.ndarray:
    """The contract's dB mapping on stacked power mels [C, mels, frames]."""
    db = librosa.power_to_db(S, ref=S.max(), amin=config.amin, top_db=config.top_db)
    return (db + config.top_db) / config.top_db


def librosa_log_mel(x: np.ndarray, config: boombox_rs.FeatureConfig) -> np.ndarray:
    """librosa's log-mel of float64 audio [C, N] under `config`."""
    S = np.stack(
        [
            librosa.feature.melspectrogram(
                y=ch,
                sr=config.sample_rate,
                n_fft=config.n_fft,
                hop_length=config.hop,
                win_length=config.win_length,
                window=config.window,
                center=config.center,
                pad_mode=config.pad_mode,
                power=config.power,
                n_mels=config.n_mels,
                fmin=config.fmin,
                fmax=config.fmax if config.fmax is not None else config.sample_rate / 2,
                htk=config.mel_scale == "htk",
                norm="slaney" if config.mel_norm == "slaney" else None,
            )
            for ch in x
        ]
    )
    return to_db_unit(S, config)


def torchaudio_log_mel(x: np.ndarray, config: boombox_rs.FeatureConfig) -> np.ndarray:
    """torchaudio's MelSpectrogram (float64) under `config`, then the contract's dB mapping."""
    import torch
    import torchaudio

    window_fn = torch.hann_window if config.window == "hann" else torch.hamming_window
    transform = torchaudio.transforms.MelSpectrogram(
        sample_rate=config.sample_rate,
        n_fft=config.n_fft,
        win_length=config.win_length,
        hop_length=config.hop,
        f_min=config.fmin,
        f_max=config.fmax,
        n_mels=config.n_mels,
        window_fn=window_fn,
        power=config.power,
        center=config.center,
        pad_mode=config.pad_mode,
        norm="slaney" if config.mel_norm == "slaney" else None,
        mel_scale=config.mel_scale,
    ).to(torch.float64)
    with torch.no_grad():
        S = transform(torch.from_numpy(x)).numpy()
    return to_db_unit(S, config)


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
