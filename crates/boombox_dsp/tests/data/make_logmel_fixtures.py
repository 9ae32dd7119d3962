#!/usr/bin/env python3
"""Generates the log-mel and mel-filterbank reference fixtures used by tests/logmel.rs.

Run from anywhere with the project's venv (numpy, librosa; torch and torchaudio for the
torchaudio cases, which are skipped without them):

    .venv/bin/python crates/boombox_dsp/tests/data/make_logmel_fixtures.py [--out DIR]

The references are those of python/boombox_rs/tests/reference.py, the module the Python parity
tests use too (the log-mel contract is written down there). They are computed in float64: the
audio given to librosa / torchaudio is the stored int16 divided by 32768, or the stored float32
upcast.

File format (little endian), one case per `.bin` file:
    b"BBXF", u32 header length, header (UTF-8 JSON), then the arrays listed in header["arrays"]
    ({"name", "dtype": "i16" | "i32" | "f32", "shape"}), each C-order, back to back.
"""

import argparse
import importlib.util
import json
import struct
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "python" / "boombox_rs" / "tests"))
import reference  # noqa: E402  (the shared librosa / torchaudio references)

OUT = Path(__file__).resolve().parent
HAVE_TORCH = importlib.util.find_spec("torch") is not None and importlib.util.find_spec("torchaudio") is not None

DEFAULT = dict(
    sample_rate=44100,
    channels=4,
    n_fft=2048,
    win_length=2048,
    hop=512,
    window="hann",
    center=True,
    pad_mode="constant",
    power=2.0,
    n_mels=128,
    fmin=0.0,
    fmax=None,
    mel_scale="slaney",
    mel_norm="slaney",
    amin=1e-10,
    top_db=80.0,
    frames=128,
    pre_roll_ms=20.0,
)

DTYPES = {"i16": "<i2", "i32": "<i4", "f32": "<f4"}


def config(**overrides):
    c = dict(DEFAULT)
    c.update(overrides)
    assert set(c) == set(DEFAULT), set(c) ^ set(DEFAULT)
    return c


def window_samples(c):
    span = (c["frames"] - 1) * c["hop"]
    return span if c["center"] else span + c["n_fft"]


def write(name, header, arrays):
    header = dict(header, name=name, arrays=[])
    blobs = []
    for key, dtype, value in arrays:
        a = np.ascontiguousarray(value, dtype=DTYPES[dtype])
        header["arrays"].append({"name": key, "dtype": dtype, "shape": list(a.shape)})
        blobs.append(a.tobytes())
    text = json.dumps(header, sort_keys=True).encode()
    path = OUT / f"{name}.bin"
    with open(path, "wb") as f:
        f.write(b"BBXF" + struct.pack("<I", len(text)) + text + b"".join(blobs))
    print(f"{path.name}: {path.stat().st_size} bytes")


def skipped(name, source):
    """Whether a torchaudio case must be skipped (no torch here); its audio is drawn all the same,
    so that the random stream of the later cases does not change."""
    if source == "torchaudio" and not HAVE_TORCH:
        print(f"{name}.bin: skipped (needs torch and torchaudio)")
        return True
    return False


def logmel_case(name, c, audio, source, description):
    assert audio.shape == (c["channels"], window_samples(c)), (audio.shape, c)
    if skipped(name, source):
        return
    if source == "librosa":
        S = reference.librosa_mel_power(audio, c)
    else:
        assert c["window"] == "hann"
        S = reference.torchaudio_mel_power(audio, c)
    assert S.shape == (c["channels"], c["n_mels"], c["frames"]), S.shape
    expected = reference.to_db_unit(S, c)
    dtype = "i16" if audio.dtype == np.int16 else "f32"
    header = {"kind": "logmel", "reference": source, "description": description, "config": c}
    write(name, header, [("audio", dtype, audio), ("expected", "f32", expected)])


def mel_case(name, c, source, description):
    if skipped(name, source):
        return
    if source == "librosa":
        dense = reference.librosa_mel_filters(c)
    else:
        dense = reference.torchaudio_mel_filters(c)
    dense = np.asarray(dense, dtype=np.float32)
    first, length, weights = [], [], []
    for row in dense:
        nz = np.flatnonzero(row)
        if len(nz) == 0:
            first.append(0)
            length.append(0)
            continue
        first.append(nz[0])
        length.append(nz[-1] + 1 - nz[0])
        weights.append(row[nz[0] : nz[-1] + 1])
    weights = np.concatenate(weights) if weights else np.zeros(0, np.float32)
    header = {"kind": "mel", "reference": source, "description": description, "config": c}
    write(name, header, [("first", "i32", first), ("len", "i32", length), ("weights", "f32", weights)])


def chirp(n, sr, f0, f1):
    t = np.arange(n) / sr
    k = (f1 - f0) / (n / sr)
    return np.sin(2 * np.pi * (f0 * t + 0.5 * k * t * t))


def to_i16(x):
    return np.clip(np.round(x * 32768.0), -32768, 32767).astype(np.int16)


def main():
    global OUT
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT, help="folder to write to (default: beside this script)")
    OUT = parser.parse_args().out
    OUT.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20240611)

    # ---- mel filterbanks -------------------------------------------------------------------
    mel_case("mel_default_44k", config(), "librosa", "the default: Slaney scale, Slaney norm")
    mel_case(
        "mel_htk_none_48k",
        config(
            sample_rate=48000,
            n_fft=1024,
            win_length=1024,
            n_mels=64,
            fmin=50.0,
            fmax=16000.0,
            mel_scale="htk",
            mel_norm="none",
        ),
        "librosa",
        "HTK scale, no norm, fmin/fmax",
    )
    mel_case(
        "mel_htk_slaney_16k",
        config(
            sample_rate=16000, n_fft=512, win_length=512, hop=160, n_mels=40, fmin=20.0, fmax=7600.0, mel_scale="htk"
        ),
        "librosa",
        "HTK scale, Slaney norm",
    )
    mel_case(
        "mel_slaney_none_22k",
        config(sample_rate=22050, n_mels=96, mel_norm="none"),
        "librosa",
        "Slaney scale, no norm, odd Nyquist",
    )
    mel_case(
        "mel_slaney_96k",
        config(sample_rate=96000, n_fft=4096, win_length=4096, fmin=100.0, fmax=40000.0),
        "librosa",
        "96 kHz, n_fft 4096, band-limited",
    )
    mel_case(
        "mel_torchaudio_htk_none_48k",
        config(sample_rate=48000, mel_scale="htk", mel_norm="none"),
        "torchaudio",
        "torchaudio melscale_fbanks defaults (HTK, no norm), transposed",
    )
    mel_case(
        "mel_torchaudio_slaney_16k",
        config(sample_rate=16000, n_fft=512, win_length=512, hop=160, n_mels=40, fmin=20.0, fmax=7600.0),
        "torchaudio",
        "torchaudio melscale_fbanks with Slaney scale and norm, transposed",
    )

    # ---- log-mel events --------------------------------------------------------------------
    c = config(channels=2, frames=6)
    n = window_samples(c)
    noise = rng.standard_normal((2, n)) * np.array([[0.25], [0.025]])
    logmel_case(
        "logmel_noise_44k_i16",
        c,
        to_i16(noise),
        "librosa",
        "white noise, channel 1 20 dB quieter (the reference is the max over both channels)",
    )

    c = config(sample_rate=48000, channels=1, frames=8)
    n = window_samples(c)
    x = (0.5 * chirp(n, 48000, 50.0, 20000.0))[None, :].astype(np.float32)
    logmel_case("logmel_chirp_48k_f32", c, x, "librosa", "linear chirp 50 Hz -> 20 kHz, float32 input")

    c = config(channels=2, frames=6)
    n = window_samples(c)
    x = np.zeros((2, n), np.int16)
    x[0, 1000] = 32767
    x[1, 1700] = -8000
    logmel_case(
        "logmel_impulse_44k_i16",
        c,
        x,
        "librosa",
        "one impulse per channel: exact zeros far from it, the window's tails near the -80 dB floor",
    )

    c = config(channels=2, frames=6)
    n = window_samples(c)
    t = np.arange(n) / 44100
    x = 4.0 * np.sin(2 * np.pi * 440 * t) + 0.3 * rng.standard_normal(n)
    x = np.stack([x, -0.5 * x[::-1]])
    logmel_case("logmel_clipped_44k_i16", c, to_i16(x), "librosa", "a 440 Hz tone clipped hard at full scale")

    c = config(channels=2, frames=4)
    logmel_case(
        "logmel_silence_44k_i16", c, np.zeros((2, window_samples(c)), np.int16), "librosa", "all zeros: 1.0 everywhere"
    )

    c = config(channels=1, frames=5, win_length=1024, window="hamming", center=False, power=1.0)
    n = window_samples(c)
    t = np.arange(n) / 44100
    x = (0.3 * np.sin(2 * np.pi * 3000 * t) + 0.01 * rng.standard_normal(n))[None, :].astype(np.float32)
    logmel_case(
        "logmel_hamming_short_window_nocenter_power1_44k_f32",
        c,
        x,
        "librosa",
        "win_length 1024 < n_fft 2048, Hamming, center false, magnitude (power 1)",
    )

    c = config(
        sample_rate=16000,
        channels=2,
        frames=10,
        n_fft=512,
        win_length=400,
        hop=160,
        n_mels=40,
        fmin=20.0,
        fmax=7600.0,
        mel_scale="htk",
        mel_norm="none",
        pad_mode="reflect",
    )
    n = window_samples(c)
    x = np.stack([0.4 * chirp(n, 16000, 100.0, 7000.0), 0.05 * rng.standard_normal(n)]).astype(np.float32)
    logmel_case(
        "logmel_reflect_htk_nonorm_16k_f32",
        c,
        x,
        "librosa",
        "reflect padding, HTK scale, no norm, fmin 20 / fmax 7600, win_length 400 of 512",
    )

    c = config(
        sample_rate=48000,
        channels=2,
        frames=8,
        n_fft=1024,
        win_length=1024,
        hop=256,
        n_mels=64,
        mel_scale="htk",
        mel_norm="none",
        pad_mode="reflect",
    )
    n = window_samples(c)
    x = np.stack([0.3 * chirp(n, 48000, 200.0, 23000.0), 0.1 * rng.standard_normal(n)]).astype(np.float32)
    logmel_case(
        "logmel_torchaudio_htk_48k_f32",
        c,
        x,
        "torchaudio",
        "torchaudio.transforms.MelSpectrogram defaults (HTK, no norm, reflect), power 2",
    )

    c = config(
        sample_rate=22050,
        channels=1,
        frames=8,
        n_fft=1024,
        win_length=800,
        hop=256,
        n_mels=64,
        mel_scale="htk",
        power=1.0,
    )
    n = window_samples(c)
    t = np.arange(n) / 22050
    x = 0.2 * np.sin(2 * np.pi * 1234 * t) + 0.02 * rng.standard_normal(n)
    logmel_case(
        "logmel_torchaudio_htk_slaney_power1_22k_i16",
        c,
        to_i16(x)[None, :],
        "torchaudio",
        "torchaudio MelSpectrogram: HTK scale, Slaney norm, magnitude, constant padding, win 800 of 1024",
    )

    c = config(sample_rate=8000, channels=8, frames=6, n_fft=256, win_length=256, hop=64, n_mels=32)
    n = window_samples(c)
    levels = 10.0 ** (-np.arange(8)[:, None] / 2.0) * 0.5
    logmel_case(
        "logmel_eight_channels_8k_i16",
        c,
        to_i16(levels * rng.standard_normal((8, n))),
        "librosa",
        "8 channels, 10 dB apart each, 8 kHz",
    )

    c = config(channels=2, frames=6)
    n = window_samples(c)
    t = np.arange(n) / 44100
    tone = 0.9 * np.sin(2 * np.pi * 1000 * t)
    x = np.stack([tone + 2e-4 * rng.standard_normal(n), 1e-2 * tone + 1e-5 * rng.standard_normal(n)])
    logmel_case(
        "logmel_near_floor_44k_f32",
        c,
        x.astype(np.float32),
        "librosa",
        "a loud tone over noise at about -70 dB: many bands sit just above the -80 dB floor",
    )

    c = config(sample_rate=96000, channels=1, frames=6, n_fft=4096, win_length=4096, hop=1024, fmin=100.0, fmax=40000.0)
    n = window_samples(c)
    x = (0.5 * chirp(n, 96000, 100.0, 45000.0) + 0.001 * rng.standard_normal(n))[None, :].astype(np.float32)
    logmel_case("logmel_96k_f32", c, x, "librosa", "96 kHz, n_fft 4096, fmin 100 / fmax 40000")


if __name__ == "__main__":
    main()
