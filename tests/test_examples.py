"""The Rust and Python examples run on a real 4-channel WAV and agree with each other."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile

ROOT = Path(__file__).resolve().parents[1]
SR = 44100


def lowpass(x: np.ndarray, cutoff: float) -> np.ndarray:
    """Zeroes the spectrum above `cutoff` (cycles per sample): plate vibration has little energy near Nyquist."""
    spec = np.fft.rfft(x)
    spec[np.fft.rfftfreq(len(x)) > cutoff] = 0.0
    return np.fft.irfft(spec, len(x)) / np.std(np.fft.irfft(spec, len(x)))


def write_drops(path: Path, rate: int = SR) -> list[float]:
    """A 4-channel int16 WAV with noise and three drops; returns the drop times in seconds."""
    rng = np.random.default_rng(7)
    n = int(6.0 * rate)
    x = rng.standard_normal((n, 4)) * 10 ** (-68 / 20)
    times = [0.8, 2.6, 4.3]
    for t in times:
        for c, delay in enumerate([0, 9, 21, 30]):
            start = int(t * rate) + delay
            m = int(0.06 * rate)
            env = np.exp(-np.arange(m) / (0.008 * rate))
            x[start : start + m, c] += 0.25 * env * lowpass(rng.standard_normal(m), 8000.0 / rate)
    soundfile.write(path, np.clip(x, -1, 1), rate, subtype="PCM_16")
    return times


@pytest.fixture(scope="module")
def rust_binary() -> Path:
    subprocess.run(
        ["cargo", "build", "--release", "-q", "-p", "boombox_examples", "--bin", "wav_events"], cwd=ROOT, check=True
    )
    return ROOT / "target" / "release" / "wav_events"


def run_both(rust_binary: Path, wav: Path, tmp: Path) -> tuple[list[dict], list[dict]]:
    rust = subprocess.run([rust_binary, wav, tmp / "rust"], check=True, capture_output=True, text=True)
    py = subprocess.run(
        [sys.executable, ROOT / "examples" / "python" / "wav_events.py", wav, tmp / "py"],
        check=True,
        capture_output=True,
        text=True,
    )
    parse = lambda out: [json.loads(line) for line in out.splitlines() if line.strip()]  # noqa: E731
    return parse(rust.stdout), parse(py.stdout)


def test_examples_find_the_drops_and_agree(rust_binary: Path, tmp_path: Path) -> None:
    wav = tmp_path / "drops.wav"
    times = write_drops(wav)
    rust, py = run_both(rust_binary, wav, tmp_path)
    assert len(rust) == len(py) == len(times)
    for r, p, t in zip(rust, py, times, strict=True):
        assert abs(r["onset_s"] - t) < 0.001
        for key in ("onset", "start", "channel_onsets", "clipped", "overlapping", "truncated", "features"):
            assert r[key] == p[key], key
        np.testing.assert_allclose(r["peak_dbfs"], p["peak_dbfs"], atol=1e-4)
        a = np.load(tmp_path / "rust" / r["features"])
        b = np.load(tmp_path / "py" / p["features"])
        assert a.shape == (4, 128, 128) and a.dtype == np.float32
        np.testing.assert_array_equal(a, b)


def test_examples_resample_a_48k_recording(rust_binary: Path, tmp_path: Path) -> None:
    wav = tmp_path / "drops48.wav"
    times = write_drops(wav, rate=48000)
    rust, py = run_both(rust_binary, wav, tmp_path)
    assert [round(r["onset_s"], 3) for r in rust] == pytest.approx(times, abs=0.002)
    assert [r["onset"] for r in rust] == [p["onset"] for p in py]
