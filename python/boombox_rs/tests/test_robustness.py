"""Finite input that used to panic, give silent garbage or a message that does not say what is wrong."""

from __future__ import annotations

import math

import numpy as np
import pytest

import boombox_rs
from boombox_rs import AudioError, BoomboxError, BoxConfig, ConfigError, FeatureConfig, SceneError

MICS = np.array([[-0.17, 0.0], [0.0, 0.1175], [0.17, 0.0], [0.0, -0.1175]])


def noise(shape: tuple[int, ...], seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, shape).astype(np.float32)


# --- resample: large finite input ---------------------------------------------------------------


def test_resample_of_large_finite_input_is_the_scaled_resampling() -> None:
    # Was: PanicException "Imaginary part of first value was non-zero".
    out = boombox_rs.resample(np.full((4, 4800), 1e37, np.float32), 48000, 44100)
    unit = boombox_rs.resample(np.ones((4, 4800), np.float32), 48000, 44100)
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out.astype(np.float64), unit.astype(np.float64) * 1e37, rtol=1e-5, atol=1e31)
    # Was: non-finite output, silently.
    x = np.zeros((1, 4800), np.float32)
    x[0, 2000] = 3.4e38
    out = boombox_rs.resample(x, 48000, 44100)
    x[0, 2000] = 1.0
    np.testing.assert_allclose(out, boombox_rs.resample(x, 48000, 44100) * np.float32(3.4e38), rtol=1e-5, atol=1e32)
    # Tiny input keeps its precision.
    y = noise((2, 1000)) * np.float32(1e-42)
    assert np.abs(boombox_rs.resample(y, 44100, 48000)).max() > 0


def test_resample_says_when_the_result_is_beyond_float32() -> None:
    square = np.where(np.arange(4800) // 100 % 2 == 0, np.float32(3.4e38), np.float32(-3.4e38))[None, :]
    with pytest.raises(AudioError, match="resampled audio: sample .* of channel 0 would be .*largest f32"):
        boombox_rs.resample(square, 48000, 44100)


# --- BoxConfig: partial nested tables -----------------------------------------------------------


def test_partial_geometry_camera_and_mic_tables_take_the_defaults() -> None:
    d = BoxConfig().to_dict()["box"]
    # Was: "missing field `width`".
    c = BoxConfig.from_toml("[box.geometry]\nlength = 0.3\n").to_dict()["box"]
    assert c["geometry"] == {**d["geometry"], "length": 0.3}
    assert BoxConfig.from_dict({"box": {"geometry": {"length": 0.3}}}).to_dict()["box"] == c
    c = BoxConfig.from_dict({"box": {"camera": {"cx": 60.0}}}).to_dict()["box"]
    assert c["camera"] == {**d["camera"], "cx": 60.0}
    assert BoxConfig.from_toml("[box.camera]\ncx = 60.0\n").to_dict()["box"] == c
    # A partial mic entry is the default mic of its channel with those fields changed.
    mics = [{"along": 0.01}, {}, {"wall": "plus_x"}, {"height": 0.05}]
    c = BoxConfig.from_dict({"box": {"mics": {"mics": mics}}}).to_dict()["box"]
    default = d["mics"]["mics"]
    assert c["mics"]["mics"] == [{**default[i], **m} for i, m in enumerate(mics)]
    toml = "".join(
        f"[[box.mics.mics]]\n{line}" for line in ("along = 0.01\n", "", "wall = 'plus_x'\n", "height = 0.05\n")
    )
    assert BoxConfig.from_toml(toml).to_dict()["box"] == c
    assert BoxConfig.from_dict({"box": {"mics": {}}}) == BoxConfig()


def test_partial_tables_still_refuse_unknown_fields_and_undefined_mics() -> None:
    with pytest.raises(ConfigError, match="unknown field `lenght`"):
        BoxConfig.from_dict({"box": {"geometry": {"lenght": 0.3}}})
    with pytest.raises(ConfigError, match="unknown field `focal`"):
        BoxConfig.from_toml("[box.camera]\nfocal = 1.0\n")
    with pytest.raises(ConfigError, match="unknown field `hieght`"):
        BoxConfig.from_dict({"box": {"mics": {"mics": [{"hieght": 0.02}]}}})
    five = [{}, {}, {}, {}, {"wall": "plus_x"}]
    with pytest.raises(ConfigError, match="mic 4 has no default .* missing along, height"):
        BoxConfig.from_dict({"box": {"mics": {"mics": five}}})
    # The box's tables live under [box] now: the old top-level ones are unknown fields.
    with pytest.raises(ConfigError, match="unknown field `geometry`"):
        BoxConfig.from_toml("[geometry]\nlength = 0.3\n")


# --- silent garbage and accepted nonsense -------------------------------------------------------


def test_log_mel_of_a_loud_event_equals_that_of_the_quiet_event() -> None:
    a = noise((4, FeatureConfig().window_samples))
    quiet = boombox_rs.log_mel(a)
    # Was: all 1.0 at 3e38, and an error at 1e20.
    for gain in (1e20, 3e38):
        np.testing.assert_allclose(boombox_rs.log_mel(a * np.float32(gain)), quiet, atol=1e-5)
    np.testing.assert_allclose(boombox_rs.log_mel_batch((a * np.float32(3e38))[None]), quiet[None], atol=1e-5)


def test_gcc_phat_does_not_depend_on_the_level() -> None:
    s = noise((4096,), 3)
    x = np.stack([s, np.roll(s, 7)])
    ref = boombox_rs.gcc_phat(x, 44100)
    assert abs(ref["delay"][0] - 7) < 0.05 and ref["peak"][0] > 0.9
    # Was: delay 0, peak 0 from 1e18 on.
    for gain in (1e18, 3e38, 1e-25, 1e-40):
        out = boombox_rs.gcc_phat(x * np.float32(gain), 44100)
        np.testing.assert_allclose(out["delay"], ref["delay"], atol=1e-3)
        np.testing.assert_allclose(out["peak"], ref["peak"], atol=1e-3)


def test_gcc_phat_refuses_a_band_too_narrow_to_resolve_a_delay() -> None:
    x = np.stack([noise((4096,), 1), noise((4096,), 2)])
    # Was: the max lag with peak 1.0.
    with pytest.raises(ConfigError, match=r"band_hz \(1000, 1010\) Hz holds 2 FFT bins .*expected at least 4 bins"):
        boombox_rs.gcc_phat(x, 44100, band_hz=(1000.0, 1010.0))
    with pytest.raises(ConfigError, match=r"at least 441.0 Hz \(sample rate / largest lag 100"):
        boombox_rs.gcc_phat(x, 44100, band_hz=(1000.0, 1200.0), max_lag=100.0)
    assert boombox_rs.gcc_phat(x, 44100, band_hz=(300.0, 6000.0), max_lag=100.0)["delay"].shape == (1,)


def test_evaluate_refuses_a_non_finite_true_pose() -> None:
    m = np.zeros((128, 128), np.uint8)
    m[50:60, 50:70] = 1
    # Was: localized True with centre_error_cm nan.
    with pytest.raises(SceneError, match="true x NaN is out of range: expected a finite position"):
        boombox_rs.evaluate(m, m, (math.nan, 0.0, 0.0))
    with pytest.raises(SceneError, match="true y inf"):
        boombox_rs.evaluate(m, m, {"x": 0.0, "y": math.inf, "yaw": 0.0})
    assert boombox_rs.evaluate(m, m, (0.0, 0.0, 0.0))["localized"]


def test_tdoa_refuses_nan_points_and_degenerate_mics() -> None:
    # Was: NaN delays.
    with pytest.raises(BoomboxError, match=r"point \[NaN, 0.0\] m is out of range: expected finite metres"):
        boombox_rs.tdoa_predict((math.nan, 0.0), MICS, 300.0, 44100)
    # Was: a corner of the floor with rms_error 0.
    with pytest.raises(BoomboxError, match="mics are 0 m apart at most.*expected a largest pair delay"):
        boombox_rs.tdoa_locate(np.zeros(6), np.zeros((4, 2)), 300.0, 44100)
    with pytest.raises(BoomboxError, match="delay of pair .* within"):
        boombox_rs.tdoa_locate(np.full(6, 1e300), MICS, 300.0, 44100)
    with pytest.raises(ConfigError, match="length"):
        boombox_rs.tdoa_predict((0.0, 0.0), MICS, 300.0, 44100, geometry=boombox_rs.BoxGeometry(length=-1.0))
    loc = boombox_rs.tdoa_locate(boombox_rs.tdoa_predict((0.05, -0.02), MICS, 300.0, 44100), MICS, 300.0, 44100)
    assert abs(loc["x"] - 0.05) < 1e-3 and abs(loc["y"] + 0.02) < 1e-3


def test_pose_from_mask_refuses_heights_off_the_floor() -> None:
    m = np.zeros((128, 128), np.uint8)
    m[50:60, 50:70] = 1
    for h in (-1.0, 0.42, 10.0):
        with pytest.raises(SceneError, match=r"unproject height .* expected a height .* 0 <= height < 0.42"):
            boombox_rs.pose_from_mask(m, height=h)
    assert boombox_rs.pose_from_mask(m, height=0.0) is not None


def test_render_refuses_blocks_the_camera_cannot_see_and_draws_partly_visible_ones() -> None:
    # Each was an empty image.
    with pytest.raises(SceneError, match="block top .* above the floor"):
        boombox_rs.render((0.0, 0.0, -0.1))
    with pytest.raises(SceneError, match="camera .* is inside the block"):
        boombox_rs.render((0.0, 0.0, 0.42))
    with pytest.raises(SceneError, match="block bottom .* below the camera at 0.42 m"):
        boombox_rs.render((0.0, 0.0, 0.6))
    with pytest.raises(SceneError, match="meets none of the camera's 16 rays per pixel"):
        boombox_rs.render((1.0, 0.0, 0.0125))
    # Partly visible: sunk into the floor, or across the +x wall.
    lying = boombox_rs.render((0.0, 0.0, 0.0125), noise=False)["coverage"].sum()
    sunk = boombox_rs.render((0.0, 0.0, 0.0), noise=False)["coverage"].sum()
    across = boombox_rs.render((0.13, 0.0, 0.0125), noise=False)["coverage"].sum()
    assert 0.8 * lying < sunk < lying and 0.3 * lying < across < 0.7 * lying


# --- messages that say what is wrong ------------------------------------------------------------


def test_negative_and_huge_integers_name_the_argument() -> None:
    x = noise((2, 256))
    # Were: "can't convert negative int to unsigned".
    cases = [
        (
            lambda: boombox_rs.render((0.0, 0.0, 0.0125), seed=-1),
            "seed is -1, expected an integer in 0 ..= 18446744073709551615",
        ),
        (lambda: boombox_rs.gcc_phat(x, -44100), "sample_rate is -44100, expected an integer in 0 ..= 4294967295"),
        (lambda: boombox_rs.resample(x, 48000, 2**32), "to_hz is 4294967296, expected an integer in 0 ..= 4294967295"),
        (lambda: boombox_rs.resample(x, -1, 44100), "from_hz is -1"),
        (lambda: boombox_rs.tdoa_predict((0.0, 0.0), MICS, 300.0, -1), "sample_rate is -1"),
        (lambda: boombox_rs.simulate_drop(-5, "cube"), "seed is -5"),
        (lambda: boombox_rs.simulate_drop(0, "cube", drop_id=-1), "drop_id is -1"),
        (lambda: boombox_rs.simulate_dataset("unused", sessions=-2), "sessions is -2"),
        (lambda: boombox_rs.simulate_session("unused.mcap", drops=-3), "drops is -3"),
        (lambda: boombox_rs.simulate_session("unused.mcap", session_id=-1), "session_id is -1"),
    ]
    for f, message in cases:
        with pytest.raises(BoomboxError, match=message.replace("(", r"\(").replace(")", r"\)")):
            f()
    with pytest.raises(ConfigError, match="n_fft is -2048, expected an integer in 0"):
        FeatureConfig(n_fft=-2048)
    with pytest.raises(ConfigError, match="hop is 1267650600228229401496703205376"):
        FeatureConfig(hop=2**100)
    with pytest.raises(TypeError, match="seed must be an integer, got float 1.5"):
        boombox_rs.render((0.0, 0.0, 0.0125), seed=1.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="sessions: 0 is out of range: expected 1 ..= 100000"):
        boombox_rs.simulate_dataset("unused", sessions=0)


def test_numpy_scalars_just_work() -> None:
    c = FeatureConfig.from_dict({"n_fft": np.int64(1024), "win_length": np.int32(1024), "power": np.float32(1.0)})
    assert (c.n_fft, c.win_length, c.power) == (1024, 1024, 1.0)
    assert FeatureConfig(n_fft=np.int64(1024), win_length=np.uint16(512), hop=np.int8(64)).hop == 64
    b = BoxConfig.from_dict(
        {"box": {"geometry": {"length": np.float64(0.3)}}, "session": {"gap_s": np.array([0.1, 0.2])}}
    )
    assert b.to_dict()["session"]["gap_s"] == [0.1, 0.2]
    assert boombox_rs.render((0.0, 0.0, 0.0125), seed=np.uint64(3))["mask"].any()
    assert boombox_rs.resample(noise((1, 100)), np.int64(48000), np.int32(44100)).shape == (1, 92)


def test_non_finite_config_values_name_the_field() -> None:
    # Was: "expected value at line 1 column 12".
    with pytest.raises(ConfigError, match="power is NaN, expected a finite number .*NaN and infinity are not allowed"):
        FeatureConfig.from_dict({"power": math.nan})
    with pytest.raises(ConfigError, match="box.geometry.length is inf, expected a finite number"):
        BoxConfig.from_dict({"box": {"geometry": {"length": math.inf}}})
    with pytest.raises(ConfigError, match=r"box.mics.mics\[1\].along is NaN"):
        BoxConfig.from_dict({"box": {"mics": {"mics": [{}, {"along": np.float32("nan")}]}}})
    with pytest.raises(ConfigError, match="frame_ms is NaN"):
        boombox_rs.DetectorConfig.from_dict({"frame_ms": math.nan})
    # A wrong type quotes the field instead of a position in text the caller never saw.
    with pytest.raises(ConfigError, match=r'invalid type: string "abc", expected usize \(at `"n_fft": "abc"`\)'):
        FeatureConfig.from_dict({"n_fft": "abc"})
    with pytest.raises(ConfigError, match="power is a object: expected a number, a string"):
        FeatureConfig.from_dict({"power": object()})
    looped: dict[str, object] = {}
    looped["box"] = looped
    with pytest.raises(ConfigError, match="nested more than 32 levels deep"):
        BoxConfig.from_dict(looped)


def test_endless_iterables_are_refused_not_collected() -> None:
    import itertools

    with pytest.raises(BoomboxError, match=r"position \(x, y, z, m\) must be 3 numbers, got more"):
        boombox_rs.render(itertools.count())  # type: ignore[arg-type]


def test_gcc_phat_of_no_samples_says_at_least_one() -> None:
    with pytest.raises(AudioError, match="GCC-PHAT: expected at least 1 samples per channel, got 0"):
        boombox_rs.gcc_phat(np.zeros((4, 0), np.float32), 44100)
