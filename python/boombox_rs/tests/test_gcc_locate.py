"""GCC-PHAT against a direct numpy reference; TDoA location and the wave-speed fit."""

from __future__ import annotations

import numpy as np
import pytest

import boombox_rs

from reference import gcc_phat_numpy

SR = 44100
MICS = np.array([[-0.17, 0.0], [0.0, 0.1175], [0.17, 0.0], [0.0, -0.1175]])


def delayed_noise(delays: list[float], n: int, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    """Band-limited noise delayed per channel by fractional samples (frequency-domain shift)."""
    base = rng.standard_normal(2 * n)
    spec = np.fft.rfft(base)
    f = np.fft.rfftfreq(2 * n)
    spec[f > 0.4] = 0.0
    out = []
    for d in delays:
        shifted = np.fft.irfft(spec * np.exp(-2j * np.pi * f * d), 2 * n)[:n]
        noise = rng.standard_normal(n) * np.std(shifted) * 10 ** (-snr_db / 20)
        out.append(shifted + noise)
    x = np.array(out)
    return (0.5 * x / np.abs(x).max()).astype(np.float32)


@pytest.mark.parametrize("delays", [[0.0, 3.0, 17.25, -40.6], [0.0, -7.5, 0.3, 12.0]])
def test_recovers_integer_and_fractional_delays_at_20_db(delays: list[float], rng: np.random.Generator) -> None:
    x = delayed_noise(delays, 4096, 20.0, rng)
    out = boombox_rs.gcc_phat(x, SR, max_lag=64.0)
    assert out["pairs"].tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    for (i, j), d in zip(out["pairs"], out["delay"], strict=True):
        assert abs(d - (delays[j] - delays[i])) < 0.1


def test_agrees_with_numpy_reference(rng: np.random.Generator) -> None:
    x = delayed_noise([0.0, 5.0, -12.0, 30.0], 2048, 10.0, rng).astype(np.float64)
    out = boombox_rs.gcc_phat(x.astype(np.float32), SR)
    for (i, j), d in zip(out["pairs"], out["delay"], strict=True):
        r = gcc_phat_numpy(x[i], x[j])
        k = int(np.argmax(r))
        y0, y1, y2 = r[k - 1], r[k], r[k + 1]
        ref = k - (len(x[i]) - 1) + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
        assert abs(d - ref) < 0.02


def test_locator_recovers_a_point_and_speed_fit_recovers_the_speed(rng: np.random.Generator) -> None:
    speed = 180.0
    truth = (0.052, -0.031)
    exact = boombox_rs.tdoa_predict(truth, MICS, speed, SR)
    assert exact.shape == (6,)
    loc = boombox_rs.tdoa_locate(exact, MICS, speed, SR)
    assert abs(loc["x"] - truth[0]) <= 0.001 and abs(loc["y"] - truth[1]) <= 0.001
    assert loc["rms_error"] < 0.25  # the truth lies off the 1 mm grid by up to half a step (~0.12 samples)
    points = rng.uniform([-0.12, -0.07], [0.12, 0.07], size=(20, 2))
    delays = np.stack([boombox_rs.tdoa_predict(tuple(p), MICS, speed, SR) for p in points])
    delays += rng.normal(0.0, 0.3, delays.shape)
    fitted = boombox_rs.fit_wave_speed(MICS, points, delays, SR)
    assert abs(fitted - speed) / speed < 0.03


def test_location_from_real_gcc_delays(rng: np.random.Generator) -> None:
    speed = 150.0
    truth = (-0.08, 0.04)
    delays = boombox_rs.tdoa_predict(truth, MICS, speed, SR)
    # Channel delays relative to channel 0, recovered from pair (0, j).
    per_channel = [0.0, delays[0], delays[1], delays[2]]
    x = delayed_noise([d + 50.0 for d in per_channel], 4096, 20.0, rng)
    measured = boombox_rs.gcc_phat(x, SR, max_lag=100.0)["delay"]
    loc = boombox_rs.tdoa_locate(measured, MICS, speed, SR)
    assert np.hypot(loc["x"] - truth[0], loc["y"] - truth[1]) < 0.005


def test_locator_errors() -> None:
    with pytest.raises(boombox_rs.BoomboxError, match="expected 6 pair delays for 4 mics, got 3"):
        boombox_rs.tdoa_locate(np.zeros(3), MICS, 150.0, SR)
    with pytest.raises(boombox_rs.BoomboxError, match=r"\[M, 2\]"):
        boombox_rs.tdoa_locate(np.zeros(6), np.zeros((4, 3)), 150.0, SR)
