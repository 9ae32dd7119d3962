"""The shared resampler keeps frequency, level and timing."""

from __future__ import annotations

import numpy as np
import pytest

import boombox_rs


@pytest.mark.parametrize(("src", "dst"), [(48000, 44100), (44100, 48000)])
def test_sine_keeps_frequency_level_and_alignment(src: int, dst: int) -> None:
    n = src  # one second
    t = np.arange(n) / src
    x = np.stack([0.5 * np.sin(2 * np.pi * 1000.0 * t + c) for c in range(4)]).astype(np.float32)
    y = boombox_rs.resample(x, src, dst)
    assert y.shape == (4, round(n * dst / src))
    ty = np.arange(y.shape[1]) / dst
    inner = slice(dst // 10, -dst // 10)  # away from the ends
    for c in range(4):
        expected = 0.5 * np.sin(2 * np.pi * 1000.0 * ty + c)
        assert np.abs(y[c, inner] - expected[inner]).max() < 5e-3


def test_int16_input_and_identity_rate() -> None:
    pcm = (np.random.default_rng(0).standard_normal((2, 4410)) * 3000).astype(np.int16)
    y = boombox_rs.resample(pcm, 44100, 44100)
    np.testing.assert_allclose(y, pcm / 32768.0, atol=1e-6)
