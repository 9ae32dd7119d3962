"""Writes gcc_phat_reference.json: GCC-PHAT correlations computed with numpy for
crates/boombox_dsp/tests/gcc.rs (`correlation_matches_numpy`).

Definition (as documented in crates/boombox_dsp/src/gcc.rs): zero-pad both signals to
nfft = next power of two >= 2 * len; X = conj(A) * B on the one-sided spectrum, zero outside
the band; G = X / max(|X|, epsilon * max|X|); r = irfft(G, nfft) * nfft / S with S the two-sided
sum of |G|; lags -(len-1) ..= len-1. Run: /work/main/.venv/bin/python gcc_phat_reference.py
"""

import json
from pathlib import Path

import numpy as np

FS = 44100
LEN = 64


def gcc_phat(a, b, band=None, epsilon=1e-6):
    n = len(a)
    nfft = 1 << (2 * n - 1).bit_length()
    fa = np.fft.rfft(np.asarray(a, np.float64), nfft)
    fb = np.fft.rfft(np.asarray(b, np.float64), nfft)
    x = np.conj(fa) * fb
    if band is not None:
        f = np.arange(len(x)) * FS / nfft
        x[(f < band[0]) | (f > band[1])] = 0
    mag = np.abs(x)
    g = x / np.maximum(mag, epsilon * mag.max())
    two_sided = np.full(len(g), 2.0)
    two_sided[0] = two_sided[-1] = 1.0
    total = np.sum(two_sided * np.abs(g))
    r = np.fft.irfft(g, nfft) * nfft / total
    return np.concatenate([r[nfft - (n - 1) :], r[:n]])


def main():
    rng = np.random.default_rng(20240607)
    a = rng.standard_normal(LEN).astype(np.float32)
    b = (np.roll(np.concatenate([a, np.zeros(8, np.float32)]), 5)[:LEN] + 0.2 * rng.standard_normal(LEN)).astype(
        np.float32
    )
    cases = []
    for band, epsilon in [(None, 1e-6), ((2000.0, 12000.0), 1e-6), (None, 0.1)]:
        cases.append(
            {
                "band_hz": band,
                "epsilon": epsilon,
                "correlation": gcc_phat(a, b, band, epsilon).tolist(),
            }
        )
    out = {"sample_rate": FS, "a": a.tolist(), "b": b.tolist(), "cases": cases}
    path = Path(__file__).with_name("gcc_phat_reference.json")
    path.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
