"""Fuzz: no call in the Python API panics, or returns non-finite numbers, on finite input.

Every public function and constructor of ``boombox_rs`` is called with adversarial finite input:
magnitudes from denormals to +-3.4e38 (and +-1e300 for float64 scalars), zeros, negative and huge
integers, empty and 1-sample arrays, odd shapes, dtypes and strides. The only exceptions allowed
are boombox_rs's own error classes (``BoomboxError``, a ``ValueError``, and ``FileError``, an
``OSError``) and ``TypeError`` for a wrong type; pyo3's ``PanicException`` derives from
``BaseException``, so every exception is caught and checked. Outputs must be finite.

Examples are bounded (a few seconds in all); the simulator runs with a short drop.
"""

from __future__ import annotations

import collections
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import boombox_rs

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

ALLOWED = (boombox_rs.BoomboxError, boombox_rs.FileError, TypeError)
F32_MAX = float(np.finfo(np.float32).max)
# BOOMBOX_FUZZ_EXAMPLES=2000 runs a deeper, random search (the default is fast and repeatable).
_DEEP = int(os.environ.get("BOOMBOX_FUZZ_EXAMPLES", "0"))
FUZZ = settings(
    max_examples=_DEEP or 40,
    deadline=None,
    derandomize=not _DEEP,
    suppress_health_check=list(HealthCheck),
    database=None,
)
OUTCOMES: collections.Counter[tuple[str, str]] = collections.Counter()

# --- values -------------------------------------------------------------------------------------

SPECIAL_F32 = [0.0, -0.0, 1e-45, -1e-45, 1.2e-38, 1e-30, 1e-10, 1e-3, 0.5, 1.0, -1.0, 2.0, 1e3, 44100.0]
SPECIAL_F32 += [1e10, 1e15, 1e18, 1e20, 1e30, 1e37, 3.4e38, -3.4e38, F32_MAX, -F32_MAX]
SPECIAL_F64 = SPECIAL_F32 + [1e-300, 5e-324, 1e100, -1e100, 1e300, -1e300, 1.7e308, -1.7e308]
SPECIAL_INT = [0, 1, -1, 2, 3, 4, 7, 16, 128, 1024, 2048, 8000, 44100, 48000, 65536, 768000, 768001]
SPECIAL_INT += [2**31 - 1, 2**31, 2**32 - 1, 2**32, 2**53, 2**63 - 1, 2**63, 2**64 - 1, 2**64, -(2**63), 10**30]

f32s = st.one_of(st.sampled_from(SPECIAL_F32), st.floats(allow_nan=False, allow_infinity=False, width=32))
f64s = st.one_of(st.sampled_from(SPECIAL_F64), st.floats(allow_nan=False, allow_infinity=False))
ints = st.one_of(st.sampled_from(SPECIAL_INT), st.integers(-(2**66), 2**66))
small_ints = st.one_of(st.sampled_from([-1, 0, 1, 2, 3, 4]), st.integers(-3, 20))
# Scalars as Python and numpy types.
scalar_f64 = st.one_of(f64s, f64s.map(np.float64), f32s.map(np.float32))
scalar_int = st.one_of(ints, st.integers(-(2**63), 2**63 - 1).map(np.int64), st.integers(0, 2**32 - 1).map(np.uint32))


@st.composite
def planar(draw: st.DrawFn, channels: Any = None, samples: Any = None, dtypes: tuple[str, ...] = ("f4", "i2")):
    """A [channels, samples] audio array: constant, noise, a spike, alternating or denormal, at
    any finite level, int16 or float32, sometimes not C-contiguous."""
    c = draw(channels if channels is not None else st.sampled_from([0, 1, 2, 3, 4, 5]))
    n = draw(samples if samples is not None else st.sampled_from([0, 1, 2, 3, 17, 64, 257, 1000, 4096]))
    dtype = draw(st.sampled_from(dtypes))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kind = draw(st.sampled_from(["zeros", "const", "noise", "spike", "alternating", "denormal"]))
    if dtype == "i2":
        level = draw(st.sampled_from([1, 100, 32767, -32768]))
        shape = (c, n)
        if kind == "zeros":
            x = np.zeros(shape, np.int16)
        elif kind == "const":
            x = np.full(shape, level, np.int16)
        elif kind == "spike":
            x = np.zeros(shape, np.int16)
            if x.size:
                x.flat[int(rng.integers(x.size))] = level
        elif kind == "alternating":
            x = np.where(np.indices(shape).sum(axis=0) % 2 == 0, 32767, -32768).astype(np.int16)
        else:
            x = rng.integers(-32768, 32768, shape).astype(np.int16)
    else:
        level = draw(f32s)
        if kind == "zeros":
            x = np.zeros((c, n), np.float32)
        elif kind == "const":
            x = np.full((c, n), level, np.float32)
        elif kind == "spike":
            x = np.zeros((c, n), np.float32)
            if x.size:
                x.flat[int(rng.integers(x.size))] = level
        elif kind == "alternating":
            x = np.where(np.indices((c, n)).sum(axis=0) % 2 == 0, level, -level).astype(np.float32)
        elif kind == "denormal":
            x = (rng.integers(-20, 20, (c, n)) * 1e-45).astype(np.float32)
        else:
            x = (rng.uniform(-1, 1, (c, n)) * level).astype(np.float32)
    layout = draw(st.sampled_from(["c", "fortran", "strided"]))
    if layout == "fortran":
        x = np.asfortranarray(x)
    elif layout == "strided":
        wide = np.zeros((c, 2 * n), x.dtype)
        wide[:, ::2] = x
        x = wide[:, ::2]
    assert np.isfinite(x.astype(np.float64)).all()
    return x


def floats_array(shape: Any) -> st.SearchStrategy[np.ndarray]:
    return st.builds(
        lambda s, vals: np.resize(np.array(vals or [0.0], np.float64), s), shape, st.lists(f64s, max_size=12)
    )


# --- the check ----------------------------------------------------------------------------------


def assert_finite(value: Any, where: str) -> None:
    """Every number in `value` (nested dicts, lists, tuples, arrays, scalars) is finite."""
    if value is None or isinstance(value, (bool, int, str, bytes, np.integer, np.bool_)):
        return
    if isinstance(value, (float, np.floating)):
        assert math.isfinite(value), f"{where}: non-finite {value!r}"
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            bad = ~np.isfinite(value)
            assert not bad.any(), f"{where}: {int(bad.sum())} non-finite values, e.g. {value[bad][:4]}"
    elif isinstance(value, dict):
        for k, v in value.items():
            assert_finite(v, f"{where}[{k!r}]")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            assert_finite(v, f"{where}[{i}]")
    elif isinstance(value, (boombox_rs.FeatureConfig, boombox_rs.DetectorConfig, boombox_rs.BoxConfig)):
        assert_finite(value.to_dict(), f"{where}.to_dict()")
    elif isinstance(value, boombox_rs.Event):
        for name in ("onset", "start", "length", "stop", "channel_onsets", "peak_dbfs"):
            assert_finite(getattr(value, name), f"{where}.{name}")
    elif isinstance(value, boombox_rs.EventDetector):
        assert_finite([value.samples_seen, value.bands, value.detector], f"{where}.state")
    elif isinstance(value, boombox_rs.AudioRing):
        assert_finite([value.channels, value.start, value.end, value.keep], f"{where}.state")
    else:
        raise AssertionError(f"{where}: unexpected output type {type(value).__name__}")


def call(f: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """`f(*args, **kwargs)`, or None when it raised one of the allowed errors; fails on anything
    else (a panic, another exception) and on non-finite output."""
    name = getattr(f, "__qualname__", repr(f))
    try:
        out = f(*args, **kwargs)
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:  # noqa: BLE001 - PanicException is a BaseException
        if isinstance(e, ALLOWED):
            OUTCOMES[(name, type(e).__name__)] += 1
            return None
        shown = ", ".join([_short(a) for a in args] + [f"{k}={_short(v)}" for k, v in kwargs.items()])
        raise AssertionError(f"{name}({shown}) raised {type(e).__module__}.{type(e).__name__}: {e}") from e
    assert_finite(out, name)
    OUTCOMES[(name, "ok")] += 1
    return out


def _short(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"array(shape={value.shape}, dtype={value.dtype}, max|x|={np.abs(value).max() if value.size else None})"
    text = repr(value)
    return text if len(text) < 120 else text[:117] + "..."


# --- configs ------------------------------------------------------------------------------------

FEATURE_INTS = ["sample_rate", "channels", "n_fft", "win_length", "hop", "n_mels", "frames"]
FEATURE_FLOATS = ["power", "fmin", "amin", "top_db", "pre_roll_ms"]
ENUMS = {
    "window": ["hann", "hamming", "boxcar", "nope", ""],
    "pad_mode": ["constant", "reflect", "wrap"],
    "mel_scale": ["slaney", "htk", "mel"],
    "mel_norm": ["slaney", "none", "l2"],
}
_feature_fields = st.fixed_dictionaries(
    {},
    optional={
        **dict.fromkeys(FEATURE_INTS, scalar_int),
        **dict.fromkeys(FEATURE_FLOATS, scalar_f64),
        **{k: st.sampled_from(v) for k, v in ENUMS.items()},
        "fmax": st.one_of(st.none(), scalar_f64),
        "center": st.booleans(),
    },
)
# Small valid configs, so that features can be computed fast.
SMALL = dict(sample_rate=8000, channels=2, n_fft=64, win_length=64, hop=16, n_mels=8, frames=4, pre_roll_ms=0.0)
# Mostly one or two fields changed from a valid config, so that the checks are passed often.
_one_field = st.one_of(
    *[st.fixed_dictionaries({k: scalar_int}) for k in FEATURE_INTS],
    *[st.fixed_dictionaries({k: scalar_f64}) for k in FEATURE_FLOATS + ["fmax"]],
    *[st.fixed_dictionaries({k: st.sampled_from(v)}) for k, v in ENUMS.items()],
)
feature_kwargs = st.one_of(
    _feature_fields,
    st.tuples(st.sampled_from([{}, SMALL]), _one_field, _one_field).map(lambda t: {**t[0], **t[1], **t[2]}),
    st.tuples(st.sampled_from([{}, SMALL]), _one_field).map(lambda t: {**t[0], **t[1]}),
)
small_configs = st.one_of(
    st.just(boombox_rs.FeatureConfig(**SMALL)),
    st.just(boombox_rs.FeatureConfig(**{**SMALL, "center": False, "power": 1.0, "mel_norm": "none"})),
    st.just(boombox_rs.FeatureConfig(**{**SMALL, "pad_mode": "reflect", "mel_scale": "htk", "channels": 1})),
    st.just(boombox_rs.FeatureConfig(**{**SMALL, "amin": 1e-30, "top_db": 1000.0, "power": 3.0})),
)


def exercise_config(c: Any, cls: type) -> None:
    """Round trips of a config that was accepted: dict, TOML, repr, equality."""
    assert_finite(c.to_dict(), f"{cls.__name__}.to_dict()")
    assert call(cls.from_dict, c.to_dict()) == c
    if hasattr(c, "to_toml"):
        assert call(cls.from_toml, c.to_toml()) == c
    repr(c)


@FUZZ
@given(feature_kwargs)
def test_feature_config(kwargs: dict[str, Any]) -> None:
    c = call(boombox_rs.FeatureConfig, **kwargs)
    if c is not None:
        exercise_config(c, boombox_rs.FeatureConfig)
        assert_finite([c.window_samples, c.pre_roll_samples, c.feature_shape, c.fingerprint()], "FeatureConfig")
    call(boombox_rs.FeatureConfig.from_dict, kwargs)


DETECTOR_FIELDS = [
    "frame_ms",
    "hum_periods",
    "min_time_bandwidth",
    "threshold_db",
    "hysteresis_db",
    "floor_segment_ms",
    "floor_segments",
    "floor_min_dbfs",
    "association_ms",
    "min_gap_ms",
    "clip_level",
    "max_active_ms",
]
DETECTOR_LIST_FIELDS = ["mains_hz", "band_edges_hz"]
detector_kwargs = st.one_of(
    st.fixed_dictionaries(
        {},
        optional={
            **dict.fromkeys(DETECTOR_FIELDS, scalar_f64),
            **dict.fromkeys(DETECTOR_LIST_FIELDS, st.lists(scalar_f64, max_size=5)),
        },
    ),
    st.one_of(*[st.fixed_dictionaries({k: scalar_f64}) for k in DETECTOR_FIELDS]),
    st.one_of(*[st.fixed_dictionaries({k: st.lists(scalar_f64, max_size=5)}) for k in DETECTOR_LIST_FIELDS]),
)


@FUZZ
@given(detector_kwargs)
def test_detector_config(kwargs: dict[str, Any]) -> None:
    c = call(boombox_rs.DetectorConfig, **kwargs)
    if c is not None:
        exercise_config(c, boombox_rs.DetectorConfig)
    call(boombox_rs.DetectorConfig.from_dict, kwargs)


def _leaves(d: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _leaves(v, (*prefix, k))
        else:
            out.append((*prefix, k))
    return out


BOX_DEFAULT = boombox_rs.BoxConfig().to_dict()
BOX_LEAVES = _leaves(BOX_DEFAULT)
leaf_values = st.one_of(
    scalar_f64, scalar_int, st.booleans(), st.none(), st.sampled_from(["", "minus_x", "plus_y", "x"]), st.lists(f64s)
)


def _partial(paths: list[tuple[str, ...]], values: list[Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for path, value in zip(paths, values, strict=True):
        node = out
        for key in path[:-1]:
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                break
        else:
            node[path[-1]] = value
    return out


box_dicts = st.lists(st.tuples(st.sampled_from(BOX_LEAVES), leaf_values), max_size=4).map(
    lambda items: _partial([p for p, _ in items], [v for _, v in items])
)
SHORT = {
    "session": {"drop_s": 0.05, "lead_in_s": 0.0, "gap_s": [0.0, 0.01], "drops": 1},
    "dynamics": {"max_time": 0.05},
}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return '""'


@FUZZ
@given(box_dicts)
def test_box_config(values: dict[str, Any]) -> None:
    c = call(boombox_rs.BoxConfig.from_dict, values)
    if c is not None:
        exercise_config(c, boombox_rs.BoxConfig)
        assert_finite([c.sample_rate, c.drops], "BoxConfig")
    # The same values as TOML tables.
    lines = []
    for path in _leaves(values):
        node: Any = values
        for key in path:
            node = node[key]
        if node is None:
            continue
        table, key = ".".join(path[:-1]), path[-1]
        lines.append((f"[{table}]\n" if table else "") + f"{key} = {_toml_value(node)}\n")
    for line in lines:
        call(boombox_rs.BoxConfig.from_toml, line)


# --- features -----------------------------------------------------------------------------------


@st.composite
def event_audio(draw: st.DrawFn) -> tuple[np.ndarray, Any]:
    config = draw(small_configs)
    c, n = config.channels, config.window_samples
    audio = draw(planar(st.sampled_from([c, c, c, c + 1, 0]), st.sampled_from([n, n, n, n - 1, n + 1, 0, 1])))
    return audio, config


@FUZZ
@given(event_audio())
def test_log_mel(args: tuple[np.ndarray, Any]) -> None:
    audio, config = args
    out = call(boombox_rs.log_mel, audio, config)
    if out is not None:
        assert out.shape == config.feature_shape and out.min() >= 0.0 and out.max() <= 1.0
    events = np.stack([audio, audio[:, ::-1]]) if audio.size else audio[None]
    out = call(boombox_rs.log_mel_batch, events, config)
    if out is not None:
        assert out.shape == (events.shape[0], *config.feature_shape) and out.min() >= 0.0 and out.max() <= 1.0


@settings(FUZZ, max_examples=min(FUZZ.max_examples, 10))
@given(st.sampled_from([1.0, 1e-30, 1e-45, 1e20, 3.4e38]), st.integers(0, 2**32 - 1))
def test_log_mel_default_config_at_any_level(level: float, seed: int) -> None:
    n = boombox_rs.FeatureConfig().window_samples
    x = (np.random.default_rng(seed).uniform(-1, 1, (4, n)) * level).astype(np.float32)
    out = call(boombox_rs.log_mel, x)
    assert out is not None and out.min() >= 0.0 and out.max() <= 1.0


@FUZZ
@given(feature_kwargs)
def test_mel_filters(kwargs: dict[str, Any]) -> None:
    # Bound the FFT so that a valid config's dense filterbank stays small.
    if not isinstance(kwargs.get("n_fft", 0), (int, np.integer)) or kwargs.get("n_fft", 0) > 4096:
        kwargs.pop("n_fft", None)
    c = call(boombox_rs.FeatureConfig, **kwargs)
    out = call(boombox_rs.mel_filters, c) if c is not None else None
    if out is not None:
        assert out.shape == (c.n_mels, c.n_fft // 2 + 1)


# --- events -------------------------------------------------------------------------------------


def test_detect_events_names_a_negative_sample_rate() -> None:
    with pytest.raises(boombox_rs.BoomboxError, match="sample_rate is -1"):
        boombox_rs.detect_events(np.zeros((4, 100), np.int16), -1)
    with pytest.raises(boombox_rs.BoomboxError, match="sample_rate is 4294967296"):
        boombox_rs.EventDetector(2**32)


@FUZZ
@given(
    planar(samples=st.sampled_from([0, 1, 100, 4096])), st.integers(0, 2**32 - 1), st.one_of(st.none(), detector_kwargs)
)
def test_detect_events(audio: np.ndarray, sample_rate: Any, detector: Any) -> None:
    d = call(boombox_rs.DetectorConfig, **detector) if detector is not None else None
    for rate in (sample_rate, 44100):
        call(boombox_rs.detect_events, audio, rate, None, d)


@FUZZ
@given(
    st.lists(planar(samples=st.sampled_from([0, 1, 7, 100, 4096])), min_size=1, max_size=4),
    st.one_of(st.none(), detector_kwargs),
    scalar_int,
)
def test_event_detector(blocks: list[np.ndarray], detector: Any, channel: Any) -> None:
    d = call(boombox_rs.DetectorConfig, **detector) if detector is not None else None
    det = call(boombox_rs.EventDetector, 44100, None, d)
    if det is None:
        return
    for block in blocks:
        call(det.push, block)
    call(det.noise_floor_dbfs, channel)
    call(det.finish)


@FUZZ
@given(
    small_ints,
    st.one_of(st.none(), scalar_int),
    st.lists(st.one_of(planar(samples=st.sampled_from([0, 1, 7, 100])), scalar_int), min_size=1, max_size=5),
    st.lists(st.tuples(scalar_int, st.integers(-2, 300)), max_size=4),
    scalar_int,
)
def test_audio_ring(channels: Any, keep: Any, pieces: list[Any], ranges: list[tuple[Any, int]], keep_from: Any) -> None:
    ring = call(boombox_rs.AudioRing, channels, keep=keep)
    if ring is None:
        return
    for piece in pieces:
        call(ring.push if isinstance(piece, np.ndarray) else ring.push_silence, piece)
    call(ring.trim, keep_from)
    for a, length in ranges:
        # b - a stays small (a cut of more frames than memory holds is numpy's MemoryError).
        b = int(a) + length if isinstance(a, (int, np.integer)) else a
        call(ring.cut, a, b)
        call(ring.cut, a, b, np.zeros((max(int(channels), 0), max(length, 0)), np.int16))
    call(ring.cut, -(2**63), 2**63 - 1)
    call(ring.reset, keep_from)


# --- location -----------------------------------------------------------------------------------

bands = st.one_of(st.none(), st.tuples(f64s, f64s), st.tuples(st.floats(0, 22050), st.floats(0, 22050)))


@FUZZ
@given(planar(), scalar_int, bands, st.one_of(st.none(), f64s))
def test_gcc_phat(audio: np.ndarray, sample_rate: Any, band: Any, max_lag: Any) -> None:
    out = call(boombox_rs.gcc_phat, audio, sample_rate, band_hz=band, max_lag=max_lag)
    if out is not None:
        assert np.all(np.abs(out["peak"]) <= 1.0)
    call(boombox_rs.gcc_phat, audio, 44100)


MICS = np.array([[-0.17, 0.0], [0.0, 0.1175], [0.17, 0.0], [0.0, -0.1175]])
mic_arrays = st.one_of(
    st.just(MICS),
    st.just(MICS[:2]),
    floats_array(st.sampled_from([(0, 2), (1, 2), (2, 2), (3, 2), (4, 2), (4, 3), (4,)])),
    st.builds(lambda k, v: MICS * k + v, f64s, f64s),
)
small_f64 = st.one_of(st.floats(-50, 50), f64s)


@FUZZ
@given(
    st.one_of(
        floats_array(st.sampled_from([(0,), (1,), (3,), (6,), (7,)])), st.lists(small_f64, min_size=6, max_size=6)
    ),
    mic_arrays,
    st.one_of(st.sampled_from([100.0, 300.0, 3000.0]), scalar_f64),
    st.one_of(st.just(44100), scalar_int),
    st.one_of(st.just(0.26), scalar_f64),
    st.one_of(st.just(0.155), scalar_f64),
    st.one_of(st.sampled_from([0.001, 0.005, 0.01, 0.1]), scalar_f64),
)
def test_tdoa(delays: Any, mics: Any, speed: Any, sample_rate: Any, length: Any, width: Any, grid: Any) -> None:
    delays = np.asarray(delays, np.float64)
    pairs = len(mics) * (len(mics) - 1) // 2 if mics.ndim == 2 else 0
    # The floor's size is a BoxGeometry, which refuses an impossible one itself.
    try:
        geometry: boombox_rs.BoxGeometry | None = boombox_rs.BoxGeometry(length=length, width=width)
    except boombox_rs.ConfigError:
        geometry = None
    for s, fs in ((speed, sample_rate), (300.0, 44100)):
        if geometry is not None:
            call(boombox_rs.tdoa_locate, delays, mics, s, fs, geometry=geometry, grid_m=grid)
        call(boombox_rs.tdoa_locate, np.resize(delays, max(pairs, 1)), mics, s, fs, grid_m=max(abs(grid), 0.002))
        call(boombox_rs.tdoa_predict, (length, width), mics, s, fs)
        predicted = call(boombox_rs.tdoa_predict, (0.01, -0.02), mics, s, fs, geometry=geometry)
        points = np.resize(np.array([length, width, 0.01, 0.02]), (2, 2))
        call(boombox_rs.fit_wave_speed, mics, points, np.resize(delays, (2, max(delays.size, 1))), fs)
        if predicted is not None and predicted.size:
            call(boombox_rs.fit_wave_speed, mics, np.array([[0.01, -0.02]]), predicted[None, :], fs)


# --- resampling ---------------------------------------------------------------------------------

rates = st.one_of(
    st.sampled_from([8000, 16000, 44100, 48000, 96000, 1000, 768000, 44101, 0, -1, 999, 768001, 2**32]), scalar_int
)


@FUZZ
@given(planar(), rates, rates)
def test_resample(audio: np.ndarray, from_hz: Any, to_hz: Any) -> None:
    out = call(boombox_rs.resample, audio, from_hz, to_hz)
    if out is not None:
        assert out.shape[0] == audio.shape[0]
    call(boombox_rs.resample, audio, 48000, 44100)


# --- scenes -------------------------------------------------------------------------------------

numbers3 = st.one_of(st.tuples(f64s, f64s, f64s), st.lists(f64s, max_size=5), st.just(np.zeros(3)))
quats = st.one_of(st.none(), st.tuples(f64s, f64s, f64s, f64s), st.lists(f64s, max_size=5))
shapes = st.one_of(st.none(), st.sampled_from(["cube", "small_cuboid", "large_cuboid", "stick", ""]))
near = st.tuples(st.floats(-0.2, 0.2), st.floats(-0.1, 0.1), st.floats(-0.1, 0.5))


@FUZZ
@given(st.one_of(numbers3, near), quats, shapes, st.one_of(st.none(), numbers3), scalar_int, st.booleans())
def test_render(position: Any, rotation: Any, shape: Any, size: Any, seed: Any, noise: bool) -> None:
    out = call(boombox_rs.render, position, rotation, shape, size=size, seed=seed, noise=noise)
    if out is not None:
        assert out["mask"].any()
    call(boombox_rs.render, position, rotation, shape, seed=seed)


def test_background() -> None:
    out = call(boombox_rs.background)
    assert out is not None and out["rgb"].shape == (128, 128, 3)


@st.composite
def masks(draw: st.DrawFn) -> np.ndarray:
    shape = draw(st.sampled_from([(128, 128), (128, 128), (128, 128), (0, 0), (1, 1), (128, 127), (128 * 128,)]))
    dtype = draw(st.sampled_from([np.uint8, np.bool_, np.float32, np.int64]))
    m = np.zeros(shape, dtype)
    kind = draw(st.sampled_from(["empty", "full", "rect", "pixel", "noise", "edge"]))
    if m.ndim == 2 and m.size:
        h, w = m.shape
        if kind == "full":
            m[:] = 1
        elif kind == "rect":
            r0, c0 = draw(st.integers(0, h - 1)), draw(st.integers(0, w - 1))
            m[r0 : r0 + draw(st.integers(1, h)), c0 : c0 + draw(st.integers(1, w))] = 1
        elif kind == "pixel":
            m[draw(st.integers(0, h - 1)), draw(st.integers(0, w - 1))] = 1
        elif kind == "noise":
            m[:] = np.random.default_rng(draw(st.integers(0, 99))).random(m.shape) < 0.3
        elif kind == "edge":
            m[:, 0] = 1
    return m


@FUZZ
@given(masks(), masks(), scalar_f64)
def test_masks_and_metrics(a: np.ndarray, b: np.ndarray, height: Any) -> None:
    for h in (height, 0.0125):
        call(boombox_rs.pose_from_mask, a, height=h)
    call(boombox_rs.iou, a, b)
    call(boombox_rs.iou, a, a)


@FUZZ
@given(masks(), masks(), st.one_of(numbers3, st.fixed_dictionaries({"x": f64s, "y": f64s, "yaw": f64s})), f64s, f64s)
def test_evaluate(pred: np.ndarray, truth: np.ndarray, pose: Any, period: float, height: float) -> None:
    call(boombox_rs.evaluate, pred, truth, pose, period, height=height)
    call(boombox_rs.evaluate, pred, truth, pose)
    out = call(boombox_rs.evaluate, truth, truth, (0.0, 0.0, 0.0))
    if out is not None:
        assert out["iou"] == 1.0 and out["detected"]


def test_event_is_not_constructible() -> None:
    with pytest.raises(TypeError):
        boombox_rs.Event()  # type: ignore[call-arg]


# --- sessions and the simulator -----------------------------------------------------------------


@pytest.fixture(scope="module")
def short_config() -> boombox_rs.BoxConfig:
    return boombox_rs.BoxConfig.from_dict(SHORT)


@pytest.fixture(scope="module")
def session_file(tmp_path_factory: pytest.TempPathFactory, short_config: boombox_rs.BoxConfig) -> Path:
    path = tmp_path_factory.mktemp("fuzz") / "session.mcap"
    boombox_rs.simulate_session(path, seed=3, config=short_config)
    return path


@settings(FUZZ, max_examples=min(FUZZ.max_examples, 15))
@given(scalar_int, st.sampled_from(["cube", "small_cuboid", "large_cuboid", "stick"]), scalar_int, box_dicts)
def test_simulate_drop(seed: Any, shape: str, drop_id: Any, values: dict[str, Any]) -> None:
    config = boombox_rs.BoxConfig.from_dict(SHORT)
    out = call(boombox_rs.simulate_drop, seed, shape, config, drop_id=drop_id)
    if out is not None:
        assert out["audio"].dtype == np.int16 and out["mask"].any()
    # A fuzzed box (kept short) simulates or is refused.
    for table, fields in SHORT.items():
        values.setdefault(table, {})
        if isinstance(values[table], dict):
            values[table].update(fields)
    fuzzed = call(boombox_rs.BoxConfig.from_dict, values)
    if fuzzed is not None:
        call(boombox_rs.simulate_drop, 1, shape, fuzzed)


@settings(FUZZ, max_examples=min(FUZZ.max_examples, 8))
@given(scalar_int, scalar_int, st.sampled_from([None, -1, 0, 1, 2, 10**7, 2**64, np.int64(1)]), st.booleans())
def test_simulate_session_and_dataset(
    tmp_path_factory: pytest.TempPathFactory, seed: Any, session_id: Any, drops: Any, progress: bool
) -> None:
    config = boombox_rs.BoxConfig.from_dict(SHORT)
    folder = tmp_path_factory.mktemp("sim")
    if drops is None or 0 < drops <= 2:
        call(
            boombox_rs.simulate_session, folder / "a.mcap", seed=seed, session_id=session_id, drops=drops, config=config
        )
    else:  # refused before any simulation
        call(boombox_rs.simulate_session, folder / "b.mcap", seed=seed, drops=drops, config=config)
    for sessions in (-1, 0, 2**64, 10**9, 1):
        call(boombox_rs.simulate_dataset, folder / "ds", seed=seed, sessions=sessions, drops=1, config=config)
    call(boombox_rs.simulate_session, folder / "no" / "such" / "dir" / "c.mcap", config=config)


@settings(FUZZ, max_examples=min(FUZZ.max_examples, 20))
@given(st.integers(0, 10**6), st.integers(0, 255), st.sampled_from(["truncate", "flip", "garbage", "empty"]))
def test_read_session(
    session_file: Path, tmp_path_factory: pytest.TempPathFactory, at: int, byte: int, how: str
) -> None:
    data = session_file.read_bytes()
    at %= len(data)
    if how == "truncate":
        data = data[:at]
    elif how == "flip":
        data = data[:at] + bytes([byte ^ data[at]]) + data[at + 1 :]
    elif how == "garbage":
        data = bytes(np.random.default_rng(at).integers(0, 256, at % 5000, dtype=np.uint8))
    else:
        data = b""
    path = tmp_path_factory.mktemp("read") / "s.mcap"
    path.write_bytes(data)
    call(boombox_rs.read_session, path)
    call(boombox_rs.read_session, path.parent / "missing.mcap")
    call(boombox_rs.read_session, path.parent)


def test_zz_outcomes_cover_success_and_errors() -> None:
    """The fuzz reached both outcomes of the main calls (run after the others in this module)."""
    if not OUTCOMES:
        pytest.skip("run with the rest of the module")
    if os.environ.get("BOOMBOX_FUZZ_REPORT"):
        for (name, outcome), n in sorted(OUTCOMES.items()):
            print(f"{name:32s} {outcome:16s} {n}")
    main = ["log_mel", "gcc_phat", "resample", "render", "tdoa_locate", "pose_from_mask", "evaluate"]
    for name in [*main, "AudioRing.cut"]:
        assert OUTCOMES[(name, "ok")] > 0, f"{name} never succeeded: the fuzz does not reach its core"
