"""The Boombox Rust core for Python.

The same Rust code the ``boomboxd`` service runs — log-mel features, the streaming event detector,
GCC-PHAT and TDoA location, resampling — so training sees exactly the features the service computes;
and the same scene code (rendering, mask -> pose, metrics), session MCAP reader and simulator.
Arrays in and out are numpy: audio ``[channels, samples]`` int16 or float32, features
``[channels, n_mels, frames]`` float32.
"""

from ._native import (
    AudioError,
    BoomboxError,
    ConfigError,
    DetectorConfig,
    Event,
    FeatureConfig,
    FileError,
    McapError,
    SceneError,
    SimError,
    __version__,
    background,
    detect_events,
    evaluate,
    fit_wave_speed,
    gcc_phat,
    iou,
    log_mel,
    log_mel_batch,
    mel_filters,
    pose_from_mask,
    read_session,
    render,
    resample,
    tdoa_locate,
    tdoa_predict,
)

__all__ = [
    "AudioError",
    "BoomboxError",
    "ConfigError",
    "DetectorConfig",
    "Event",
    "FeatureConfig",
    "FileError",
    "McapError",
    "SceneError",
    "SimError",
    "__version__",
    "background",
    "detect_events",
    "evaluate",
    "fit_wave_speed",
    "gcc_phat",
    "iou",
    "log_mel",
    "log_mel_batch",
    "mel_filters",
    "pose_from_mask",
    "read_session",
    "render",
    "resample",
    "tdoa_locate",
    "tdoa_predict",
]
