"""Stubs of the native module; the public API is re-exported by ``boombox_rs``."""

import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any, Literal, final

import numpy as np
import numpy.typing as npt

from .types import (
    BackgroundDict,
    BackgroundImages,
    BoxDescriptionDict,
    BoxGeometryDict,
    CameraModelDict,
    DecodedPose,
    GccPhatResult,
    MaskPose,
    Metrics,
    MicDict,
    MicLayoutDict,
    RecoverySummary,
    RenderedImages,
    RenderedPose,
    SessionItem,
    SessionSummary,
    ShapeGuess,
    TdoaLocation,
    Truncation,
)

__version__: str
BUNDLE_METADATA_KEY: str
"""The ONNX ``metadata_props`` key of a model bundle's metadata: ``"boombox.bundle"``."""
BUNDLE_FORMAT_VERSION: int
"""The bundle metadata format this build writes and reads."""
POSE_ENTRIES: list[str]
"""The entries of a pose bundle's output, in order (what ``decode_pose`` reads)."""

_Audio = npt.NDArray[np.int16] | npt.NDArray[np.float32]

class BoomboxError(ValueError):
    """Base class of every bad-input error raised by boombox_rs (file problems raise FileError, an OSError)."""

class ConfigError(BoomboxError):
    """A configuration value is impossible or cannot be parsed."""

class AudioError(BoomboxError):
    """Audio of the wrong shape, length, dtype or with non-finite samples."""

class SceneError(BoomboxError):
    """Bad input to rendering, mask -> pose or the metrics (image sizes, poses, block sizes, periods)."""

class SimError(BoomboxError):
    """The simulator refused its input (a block that does not fit, a diverged simulation, bad acoustics)."""

class McapError(BoomboxError):
    """A session MCAP is malformed or does not hold what a Boombox session must (schemas, fields, truth)."""

class TruncatedSessionWarning(UserWarning):
    """A session MCAP was cut off (its writer killed): it was read up to its last complete record; the message
    names the file and what was lost."""

class FileError(OSError):
    """A file or folder could not be created, read or written; the message names it and the OS error."""

class NoSuchFileError(FileError, FileNotFoundError):
    """A file or folder that must exist does not (a FileError and a FileNotFoundError)."""

class FilePermissionError(FileError, PermissionError):
    """The OS refused access to a file or folder (a FileError and a PermissionError)."""

class FileAlreadyExistsError(FileError, FileExistsError):
    """A file or folder is in the way of one to be created (a FileError and a FileExistsError)."""

# --- the box: geometry, microphones, camera (the defaults are the paper's bin) ---

@final
class BoxGeometry:
    """Inner dimensions of the bin, metres; ``BoxGeometry()`` is the paper's bin (26 x 15.5 x 13 cm)."""

    def __new__(cls, *, length: float = 0.26, width: float = 0.155, height: float = 0.13) -> BoxGeometry: ...
    @classmethod
    def from_toml(cls, text: str) -> BoxGeometry:
        """Parses TOML; missing fields take the defaults, unknown fields are an error."""
    def to_toml(self) -> str:
        """The geometry as a TOML document."""
    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> BoxGeometry:
        """Builds a geometry from a (possibly partial) dict of field values."""
    def to_dict(self) -> BoxGeometryDict:
        """Every field as a plain dict."""
    def contains(self, x: float, y: float) -> bool:
        """Whether the floor point (x, y) lies on the floor (edges included)."""
    @property
    def length(self) -> float:
        """Inner length along x, metres."""
    @property
    def width(self) -> float:
        """Inner width along y, metres."""
    @property
    def height(self) -> float:
        """Inner height of the walls, metres."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class MicLayout:
    """The contact microphones in channel order; ``MicLayout()`` is one at the centre of each wall, 4 cm up."""

    def __new__(cls, *, mics: Sequence[dict[str, Any]] | None = None) -> MicLayout: ...
    @classmethod
    def from_toml(cls, text: str) -> MicLayout:
        """Parses TOML ([[mics]] tables; a partial entry takes the rest from its channel's default)."""
    def to_toml(self) -> str:
        """The layout as a TOML document."""
    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> MicLayout:
        """Builds a layout from a dict {"mics": [...]}."""
    def to_dict(self) -> MicLayoutDict:
        """The layout as {"mics": [{"wall", "along", "height"}, ...]}."""
    @property
    def mics(self) -> list[MicDict]:
        """One dict per channel: wall, along (m), height (m)."""
    @property
    def channels(self) -> int:
        """Number of channels."""
    def positions(self, geometry: BoxGeometry | None = None) -> npt.NDArray[np.float64]:
        """Box-frame positions [M, 3] of the mics on the walls of ``geometry`` (default: the paper's bin)."""
    def unfolded(self, geometry: BoxGeometry | None = None) -> npt.NDArray[np.float64]:
        """Floor-plane positions [M, 2] with the walls unfolded flat around the floor (what TDoA works with)."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class CameraModel:
    """The top-down pinhole camera; ``CameraModel()`` is a 128 x 128 crop of the paper's floor from 0.42 m."""

    def __new__(
        cls,
        *,
        height: float = 0.42,
        fx: float = 206.76923076923075,
        fy: float = 346.83870967741933,
        cx: float = 64.0,
        cy: float = 64.0,
        width: int = 128,
        height_px: int = 128,
    ) -> CameraModel: ...
    @classmethod
    def cropped_to_floor(
        cls, geometry: BoxGeometry | None = None, *, height: float = 0.42, size: int = 128
    ) -> CameraModel:
        """The camera whose size x size image is exactly the floor of ``geometry``, seen from ``height`` m."""
    @classmethod
    def from_toml(cls, text: str) -> CameraModel:
        """Parses TOML; missing fields take the default camera's, unknown fields are an error."""
    def to_toml(self) -> str:
        """The camera as a TOML document."""
    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> CameraModel:
        """Builds a camera from a (possibly partial) dict of field values."""
    def to_dict(self) -> CameraModelDict:
        """Every field as a plain dict."""
    def project(self, point: tuple[float, float, float]) -> tuple[float, float] | None:
        """Pixel coordinates (u, v) of a box-frame point; None at or above the camera."""
    def unproject(self, uv: tuple[float, float], z: float) -> tuple[float, float, float]:
        """The box-frame point at height ``z`` (m) seen at pixel (u, v)."""
    @property
    def height(self) -> float:
        """Height of the optical centre above the floor, metres."""
    @property
    def fx(self) -> float:
        """Focal length along u, pixels."""
    @property
    def fy(self) -> float:
        """Focal length along v, pixels."""
    @property
    def cx(self) -> float:
        """Principal point u, pixels."""
    @property
    def cy(self) -> float:
        """Principal point v, pixels."""
    @property
    def width(self) -> int:
        """Image width, pixels."""
    @property
    def height_px(self) -> int:
        """Image height, pixels."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class BoxDescription:
    """The one description of a physical box: geometry, mics, camera, the empty floor (background) and the block
    sizes; ``BoxDescription()`` is the paper's bin. TOML as in ``[box]`` of ``boomboxd.toml`` and of a BoxConfig."""

    def __new__(
        cls,
        *,
        geometry: BoxGeometry | None = None,
        mics: MicLayout | None = None,
        camera: CameraModel | None = None,
        background: Mapping[str, Any] | None = None,
        blocks: Mapping[str, Any] | None = None,
    ) -> BoxDescription: ...
    @classmethod
    def from_toml(cls, text: str) -> BoxDescription:
        """Parses TOML ([geometry], [[mics.mics]], [camera], [background], [blocks]); missing fields take the
        defaults, unknown fields are an error; a bad value's ConfigError names its path (box.mics.along)."""
    def to_toml(self) -> str:
        """The description as a TOML document (what ``boomboxd --box`` reads)."""
    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> BoxDescription:
        """Builds a description from a (possibly partial, nested) dict, as ``to_dict`` returns."""
    def to_dict(self) -> BoxDescriptionDict:
        """Every field as nested plain dicts."""
    @property
    def geometry(self) -> BoxGeometry:
        """Inner size of the bin."""
    @property
    def mics(self) -> MicLayout:
        """The contact microphones in channel order."""
    @property
    def camera(self) -> CameraModel:
        """The top-down camera."""
    @property
    def background(self) -> BackgroundDict:
        """The empty floor as the camera sees it: rgb (r, g, b in 0..255) and depth_mm."""
    @property
    def blocks(self) -> dict[str, tuple[float, float, float]]:
        """The block sizes: shape name -> (x, y, z) extents, metres."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class FeatureConfig:
    """The feature contract: every parameter that decides the features a model sees."""

    def __new__(
        cls,
        *,
        sample_rate: int = 44100,
        channels: int = 4,
        n_fft: int = 2048,
        win_length: int = 2048,
        hop: int = 512,
        window: Literal["hann", "hamming"] = "hann",
        center: bool = True,
        pad_mode: Literal["constant", "reflect"] = "constant",
        power: float = 2.0,
        n_mels: int = 128,
        fmin: float = 0.0,
        fmax: float | None = None,
        mel_scale: Literal["slaney", "htk"] = "slaney",
        mel_norm: Literal["slaney", "none"] = "slaney",
        amin: float = 1e-10,
        top_db: float = 80.0,
        frames: int = 128,
        pre_roll_ms: float = 20.0,
    ) -> FeatureConfig: ...
    @classmethod
    def from_toml(cls, text: str) -> FeatureConfig:
        """Parses TOML; missing fields take the defaults, unknown fields are an error."""
    def to_toml(self) -> str:
        """The config as a TOML document."""
    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> FeatureConfig:
        """Builds a config from a dict of field values."""
    def to_dict(self) -> dict[str, Any]:
        """Every field as a plain dict."""
    def fingerprint(self) -> str:
        """SHA-256 of the canonical encoding."""
    @property
    def window_samples(self) -> int:
        """Samples per channel in one event window."""
    @property
    def pre_roll_samples(self) -> int:
        """The pre-roll in samples."""
    @property
    def feature_shape(self) -> tuple[int, int, int]:
        """(channels, n_mels, frames)."""
    @property
    def sample_rate(self) -> int: ...
    @property
    def channels(self) -> int: ...
    @property
    def n_fft(self) -> int: ...
    @property
    def win_length(self) -> int: ...
    @property
    def hop(self) -> int: ...
    @property
    def window(self) -> str: ...
    @property
    def center(self) -> bool: ...
    @property
    def pad_mode(self) -> str: ...
    @property
    def power(self) -> float: ...
    @property
    def n_mels(self) -> int: ...
    @property
    def fmin(self) -> float: ...
    @property
    def fmax(self) -> float | None: ...
    @property
    def mel_scale(self) -> str: ...
    @property
    def mel_norm(self) -> str: ...
    @property
    def amin(self) -> float: ...
    @property
    def top_db(self) -> float: ...
    @property
    def frames(self) -> int: ...
    @property
    def pre_roll_ms(self) -> float: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class DetectorConfig:
    """Settings of the event detector: hum removal, detection bands, noise floors, thresholds,
    grouping of onsets. The defaults suit contact mics at 44.1 kHz with mains hum at 50 or 60 Hz."""

    def __new__(
        cls,
        *,
        frame_ms: float = 2.0,
        mains_hz: Sequence[float] = ...,  # [50.0, 60.0]
        hum_periods: int = 7,
        band_edges_hz: Sequence[float] = ...,  # [250.0, 750.0, 1500.0, 4000.0]
        min_time_bandwidth: float = 2.0,
        threshold_db: float = 12.0,
        hysteresis_db: float = 6.0,
        floor_segment_ms: float = 50.0,
        floor_segments: int = 10,
        floor_min_dbfs: float = ...,  # -100.0
        association_ms: float = 10.0,
        min_gap_ms: float = 500.0,
        clip_level: float = ...,  # 32767 / 32768
        max_active_ms: float = 1000.0,
    ) -> DetectorConfig: ...
    @classmethod
    def from_toml(cls, text: str) -> DetectorConfig:
        """Parses TOML; missing fields take the defaults, unknown fields are an error."""
    def to_toml(self) -> str:
        """The config as a TOML document."""
    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> DetectorConfig:
        """Builds a config from a dict of field values."""
    def to_dict(self) -> dict[str, Any]:
        """Every field as a plain dict."""
    @property
    def frame_ms(self) -> float:
        """Length of the energy frames, milliseconds."""
    @property
    def mains_hz(self) -> list[float]:
        """Mains frequencies the hum may be at; each channel removes the one it hums at, Hz."""
    @property
    def hum_periods(self) -> int:
        """Past mains periods the hum comb takes the median of."""
    @property
    def band_edges_hz(self) -> list[float]:
        """Lower edges of the detection bands, Hz (the last band runs to Nyquist)."""
    @property
    def min_time_bandwidth(self) -> float:
        """Smallest time-bandwidth product of a band's energy window."""
    @property
    def threshold_db(self) -> float:
        """Trigger level of a band above its noise floor, dB."""
    @property
    def hysteresis_db(self) -> float:
        """How far below the trigger level every band must fall to release, dB."""
    @property
    def floor_segment_ms(self) -> float:
        """Length of the idle segments the noise floor is measured over, milliseconds."""
    @property
    def floor_segments(self) -> int:
        """How many segments the floor is the median of."""
    @property
    def floor_min_dbfs(self) -> float:
        """Digital-silence level and lowest noise floor, dBFS."""
    @property
    def association_ms(self) -> float:
        """Channel onsets within this time of the event onset belong to the event, milliseconds."""
    @property
    def min_gap_ms(self) -> float:
        """Quiet time on all channels before an onset counts as a new event, milliseconds."""
    @property
    def clip_level(self) -> float:
        """Full-scale fraction at which a sample counts as clipped."""
    @property
    def max_active_ms(self) -> float:
        """Longest time a channel may stay triggered before its floor is learned again, milliseconds."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class Event:
    """One detected drop."""

    @property
    def onset(self) -> int:
        """Sample index of the earliest channel onset."""
    @property
    def start(self) -> int:
        """First sample of the event window."""
    @property
    def length(self) -> int:
        """Window length in samples."""
    @property
    def stop(self) -> int:
        """One past the last sample of the window."""
    @property
    def channel_onsets(self) -> list[int | None]:
        """Onset sample of each channel, None where a channel did not trigger."""
    @property
    def peak_dbfs(self) -> list[float]:
        """Peak level of each channel within the window, dBFS."""
    @property
    def clipped(self) -> bool:
        """Whether any channel reached full scale within the window."""
    @property
    def overlapping(self) -> bool:
        """Whether another event started inside this event's window, or this one inside another's."""
    @property
    def truncated(self) -> bool:
        """Whether the stream ended before the window was complete."""

@final
class EventDetector:
    """The streaming event detector: push blocks of a live stream, get each event once its window is
    complete. The events equal those ``detect_events`` finds in the whole recording, however the
    stream is cut into blocks."""

    def __new__(
        cls, sample_rate: int, config: FeatureConfig | None = None, detector: DetectorConfig | None = None
    ) -> EventDetector: ...
    def push(self, block: _Audio) -> list[Event]:
        """Feeds the next block [channels, samples] (any length); the events whose window is now complete."""
    def finish(self) -> list[Event]:
        """Ends the stream: the events still open (truncated where the stream ended inside them); then resets."""
    def reset(self) -> None:
        """Forgets the stream, open events included, and starts a new one at sample 0."""
    @property
    def samples_seen(self) -> int:
        """Samples per channel pushed since the stream began."""
    @property
    def bands(self) -> list[tuple[float, float | None]]:
        """The detection bands at this rate: (low Hz, high Hz or None when open to Nyquist)."""
    @property
    def config(self) -> FeatureConfig:
        """The feature config the event windows are cut for."""
    @property
    def detector(self) -> DetectorConfig:
        """The detector's tuning."""
    def noise_floor_dbfs(self, channel: int) -> list[float]:
        """The current noise floor of each band of ``channel``, dBFS (mean square)."""

@final
class AudioRing:
    """Planar int16 audio of a stream, kept from a first frame on, from which event windows are
    cut (the ring the service's pipeline cuts its windows from). Push blocks and gaps as they come,
    trim old audio (or keep only the last ``keep`` frames), cut any range of frames: zeros before
    frame 0, in gaps and from ``end`` on; frames from 0 to before ``start`` were dropped and are an
    ``AudioError``. A cut never depends on how the stream was split into blocks."""

    def __new__(cls, channels: int, *, keep: int | None = None) -> AudioRing: ...
    def push(self, samples: npt.NDArray[np.int16]) -> None:
        """Appends a block [channels, n] of int16 audio at ``end``; a bad block changes nothing."""
    def push_silence(self, frames: int) -> None:
        """Appends ``frames`` frames of silence at ``end`` (lost audio); nothing is stored for them."""
    def trim(self, keep_from: int) -> None:
        """Drops the frames before ``keep_from`` (at most up to ``end``; before ``start`` changes nothing)."""
    def reset(self, first_frame: int = 0) -> None:
        """Forgets all audio; the next frame pushed is frame ``first_frame``."""
    def cut(self, a: int, b: int, out: npt.NDArray[np.int16] | None = None) -> npt.NDArray[np.int16]:
        """Frames [a, b) as int16 [channels, b - a] (written into ``out`` and returned when given)."""
    @property
    def channels(self) -> int:
        """Channels of the audio."""
    @property
    def start(self) -> int:
        """First frame kept."""
    @property
    def end(self) -> int:
        """One past the last frame pushed (the next frame a push adds)."""
    @property
    def keep(self) -> int | None:
        """Frames kept behind ``end`` after each push, or None (kept until trimmed)."""

def log_mel(audio: _Audio, config: FeatureConfig | None = None) -> npt.NDArray[np.float32]:
    """Log-mel features [channels, n_mels, frames] in [0, 1] of one event window."""

def log_mel_batch(
    events: npt.NDArray[np.int16] | npt.NDArray[np.float32], config: FeatureConfig | None = None
) -> npt.NDArray[np.float32]:
    """Log-mel features [events, channels, n_mels, frames], in parallel with the GIL released."""

def mel_filters(config: FeatureConfig | None = None) -> npt.NDArray[np.float32]:
    """The mel filterbank [n_mels, n_fft // 2 + 1]."""

def detect_events(
    audio: _Audio,
    sample_rate: int,
    config: FeatureConfig | None = None,
    detector: DetectorConfig | None = None,
) -> list[Event]:
    """Events in a whole recording, found by the streaming detector."""

def gcc_phat(
    audio: _Audio,
    sample_rate: int,
    *,
    band_hz: tuple[float, float] | None = None,
    max_lag: float | None = None,
) -> GccPhatResult:
    """Pairwise GCC-PHAT delays: pairs [P, 2], delay [P] in samples, peak [P].

    Independent of either channel's level. ``band_hz`` must hold at least 4 FFT bins and be at least
    ``sample_rate / max_lag`` Hz wide, or the peak within the lag range is not resolved (a ConfigError).
    """

_Mics = MicLayout | npt.NDArray[np.float64]

def tdoa_locate(
    delays: npt.NDArray[np.float64],
    mics: _Mics,
    speed: float,
    sample_rate: int,
    *,
    geometry: BoxGeometry | None = None,
    grid_m: float = 0.001,
) -> TdoaLocation:
    """The point on the floor of ``geometry`` (default: the paper's bin) whose predicted pair delays best fit
    the measured ones. ``mics`` is a MicLayout (unfolded on ``geometry``) or [M, 2] floor-plane positions."""

def tdoa_predict(
    point: tuple[float, float],
    mics: _Mics,
    speed: float,
    sample_rate: int,
    *,
    geometry: BoxGeometry | None = None,
) -> npt.NDArray[np.float64]:
    """Predicted pair delays in samples of a floor point (finite, within +-1000 m); ``mics`` as in tdoa_locate."""

def fit_wave_speed(
    mics: _Mics,
    points: npt.NDArray[np.float64],
    delays: npt.NDArray[np.float64],
    sample_rate: int,
    *,
    geometry: BoxGeometry | None = None,
) -> float:
    """Least-squares effective wave speed (m/s) from labelled examples; ``mics`` as in tdoa_locate."""

@final
class FirstImpactConfig:
    """Settings of the first-impact locator (the service's ``[tdoa.locator]``): wave speed (m/s), the
    cross-spectrum's band (Hz), the samples analysed and how many precede the onset, the floor grid's step (m)."""

    def __new__(
        cls,
        *,
        speed_m_s: float = 180.0,
        band_hz: tuple[float, float] | None = None,
        window_samples: int = 4096,
        pre_samples: int = 64,
        grid_m: float = 0.002,
    ) -> FirstImpactConfig: ...
    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> FirstImpactConfig:
        """Builds a config from field values (as ``to_dict`` returns; missing ones take the defaults)."""
    def to_dict(self) -> dict[str, Any]:
        """Every field as a plain dict."""
    @property
    def speed_m_s(self) -> float:
        """Effective wave speed of the floor, m/s."""
    @property
    def band_hz(self) -> tuple[float, float]:
        """Band of the cross-spectrum, Hz."""
    @property
    def window_samples(self) -> int:
        """Samples analysed."""
    @property
    def pre_samples(self) -> int:
        """Samples before the onset in the analysed window."""
    @property
    def grid_m(self) -> float:
        """Grid step of the floor search, metres."""

def first_impact_delays(
    audio: _Audio,
    start: int,
    onset: int,
    sample_rate: int,
    *,
    box: BoxDescription | None = None,
    config: FirstImpactConfig | None = None,
) -> GccPhatResult:
    """The pair delays of the impact at frame ``onset`` of ``audio`` [C, N] (whose first sample is frame
    ``start``): the service's first-impact analysis on ``box`` (the paper's bin by default)."""

def locate_first_impact(
    audio: _Audio,
    start: int,
    onset: int,
    sample_rate: int,
    *,
    box: BoxDescription | None = None,
    config: FirstImpactConfig | None = None,
) -> TdoaLocation:
    """Where the impact at frame ``onset`` of ``audio`` struck the floor, as the service's TDoA mode locates it."""

def resample(audio: _Audio, from_hz: int, to_hz: int) -> npt.NDArray[np.float32]:
    """Resamples [channels, samples] with the service's rubato resampler.

    Any finite input is resampled correctly (very loud or quiet channels in a power-of-two scaled
    domain); only a result beyond the float32 range is an AudioError.
    """

# --- scenes: rendering, mask -> pose, metrics (default: the paper's bin and camera) ---

_ShapeName = Literal["cube", "small_cuboid", "large_cuboid"]
_MaskArray = npt.NDArray[np.uint8] | npt.NDArray[np.bool_]
_Numbers = Sequence[float] | npt.NDArray[np.floating[Any]]

def render(
    position: _Numbers,
    rotation: _Numbers | None = None,
    shape: _ShapeName | None = None,
    *,
    size: _Numbers | None = None,
    seed: int = 0,
    noise: bool = True,
    camera: CameraModel | None = None,
    geometry: BoxGeometry | None = None,
) -> RenderedImages:
    """Renders a block (centre position (x, y, z) m, rotation (w, x, y, z)) in the bin ``geometry`` seen by
    ``camera`` (default: the paper's bin and camera).

    The block is ``shape``'s default size or ``size`` (x, y, z extents, m); a cube when neither is given.
    Returns rgb [H, W, 3] uint8, depth [H, W] float32 mm, mask [H, W] uint8 and coverage [H, W] float32.
    A block partly hidden (sunk into the floor, across a wall, reaching above the camera) is drawn as far
    as the camera sees it; one the camera cannot see at all (wholly below the floor, at or above the
    camera, around it, or out of view) is a SceneError, never an empty image.
    """

def background(*, camera: CameraModel | None = None, geometry: BoxGeometry | None = None) -> BackgroundImages:
    """The empty bin ``geometry`` seen by ``camera`` (default: the paper's), noise-free: rgb and depth (mm)."""

def pose_from_mask(mask: _MaskArray, *, height: float = 0.0125, camera: CameraModel | None = None) -> MaskPose | None:
    """The paper's min-area-rectangle pose of the largest blob of a mask seen by ``camera`` (default: the
    paper's), unprojected through it: x, y, yaw, corners_px [4, 2], area_px, length, width; None for an empty
    mask. ``height`` (the unprojection plane) must be 0 <= height < the camera's height."""

def iou(a: _MaskArray, b: _MaskArray) -> float:
    """Intersection over union of two masks of the same shape; 1.0 when both are empty."""

def evaluate(
    pred_mask: _MaskArray,
    truth_mask: _MaskArray,
    truth_pose: _Numbers | Mapping[str, float],
    yaw_period: float | None = None,
    *,
    height: float = 0.0125,
    camera: CameraModel | None = None,
) -> Metrics:
    """iou, detected, localized, centre_error_cm and yaw_error_deg (None when nothing was detected), for masks
    seen by ``camera`` (default: the paper's).

    ``yaw_period`` is pi (the default) for a cuboid lying down, pi/2 for a cube. The true pose must be
    finite (x, y within +-1000 m).
    """

def rgb_mask(
    image: npt.NDArray[np.float32] | npt.NDArray[np.uint8], *, floor_rgb: _Numbers, threshold: float
) -> npt.NDArray[np.uint8]:
    """Block masks [..., H, W] (1 = block) of RGB images: float32 [..., 3, H, W] in 0..1 (a network's output) or
    uint8 [..., H, W, 3] (camera frames). A pixel is block when its colour lies further than ``threshold``
    (0..255 units, 0 < threshold < 441.7) from ``floor_rgb`` (r, g, b in 0..255): the rule ``boomboxd`` applies."""

def depth_mask(
    depth_mm: npt.NDArray[np.float32], *, floor_depth_mm: float, threshold_mm: float
) -> npt.NDArray[np.uint8]:
    """Block masks [..., H, W] (1 = block) of depth images [..., H, W] in mm: more than ``threshold_mm`` above the
    floor at ``floor_depth_mm`` (0 < threshold_mm < floor_depth_mm); depth 0 (no reading) is never block. The rule
    ``boomboxd`` applies."""

_FaceName = Literal["+x", "-x", "+y", "-y", "+z", "-z"]

def yaw_period(shape: _ShapeName, face_up: _FaceName, blocks: Mapping[str, _Numbers] | None = None) -> float:
    """The yaw period (rad) of what the camera sees of ``shape`` resting with ``face_up`` up: pi/2 when its two
    horizontal extents are equal (a cube, a square cuboid on its end), else pi. ``blocks`` (shape name -> (x, y, z)
    m; partial: the data set's for the rest) gives the sizes, the data set's by default."""

def guess_shape(length: float, width: float, blocks: Mapping[str, _Numbers] | None = None) -> ShapeGuess | None:
    """The block whose footprint lies nearest (log size) to a ``length`` x ``width`` m rectangle: shape and fit
    (exp(-distance), 1 for an exact fit); None unless both sides are > 0. ``blocks`` as for ``yaw_period``."""

# --- sessions ---

# The one truth layout of a drop: every ``read_session(...)["truth"]`` entry and the truth keys of
# ``simulate_drop(...)``:
#   drop_id: int; shape: "cube" | "small_cuboid" | "large_cuboid";
#   pose: {"x": m, "y": m, "yaw": rad in [0, pi)} (the planar pick pose, box frame);
#   position: float64 [3] (m, the block's centre); rotation: float64 [4] (w, x, y, z; block frame to
#   box frame); face_up: "+x" | "-x" | "+y" | "-y" | "+z" | "-z" (the block face pointing up);
#   leaning: bool; settle_time_ns: int (when the block came to rest);
#   impacts: {"time_ns": uint64 [K], "point": float64 [K, 3] (m), "surface": list of K names
#   ("floor", "minus_x", "plus_y", "plus_x", "minus_y"), "impulse": float64 [K] (N s),
#   "normal_speed": float64 [K] (m/s)}.
# Times are ns on the recording's clock: the session clock of ``audio_start_ns`` for read_session,
# ns from the first audio sample for simulate_drop (sample = time_ns * sample_rate / 1e9).

def read_session(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads a session MCAP: audio [C, N] int16, sample_rate, channels, audio_start_ns, rgb [D, H, W, 3],
    image_times_ns, depth [D, H, W] mm, depth_times_ns, truth (one dict per drop in the truth layout above:
    drop_id, shape, pose {x, y, yaw}, position, rotation (w, x, y, z), face_up, leaning, settle_time_ns,
    impacts {time_ns, point, surface, impulse, normal_speed}), metadata, gaps, other_topics, and truncation:
    None, or (a ``Truncation``) what a file that was cut off lost (its writer killed: no summary or footer,
    maybe a partial chunk); such a file is read up to its last complete record, with a
    ``TruncatedSessionWarning`` naming it. A file cut inside its header, or damaged before its end, raises
    McapError (naming the record and its byte offset)."""

def recover_session(input: str | os.PathLike[str], output: str | os.PathLike[str]) -> RecoverySummary:
    """Writes a complete, indexed copy (summary and footer) of everything readable in the session MCAP
    ``input`` (cut off or complete) to ``output``, through ``NAME.partial.EXT`` in its folder, renamed when
    complete (replacing a file there); refuses an ``output`` that is ``input`` (also through a link or
    ``..``) with McapError. Returns what was copied and what the input lost."""

@final
class SessionReader:
    """A session MCAP read item by item in file order, holding about one chunk of the file in memory (for
    sessions too large to load whole; ``read_session`` is built on the same Rust stream).

    Iterating yields one dict per item, told apart by ``kind`` (see ``boombox_rs.types``):
    "metadata" {name, values}; "audio" {first_frame (frames from the session's first, gaps included),
    time_ns (capture time of its first frame), audio [C, n] int16}; "gap" {frame, frames, time_ns} (missing
    audio before the next block, which ``read_session`` fills with zeros); "rgb" {time_ns, rgb [H, W, 3]
    uint8}; "depth" {time_ns, depth [H, W] float32 mm}; "truth" (one drop in the truth layout above, once
    both its pose and impacts are read); "other" {topic} (service messages and unknown topics).
    Decoding runs with the GIL released, and Ctrl-C raises KeyboardInterrupt between items. A malformed
    file raises McapError (at the item where it is found), a missing one NoSuchFileError; one that was cut
    off ends after its last complete record (see ``truncation``).
    """

    def __new__(cls, path: str | os.PathLike[str], *, audio_frames: int = 0) -> SessionReader:
        """Opens ``path`` and reads its leading metadata records; ``audio_frames`` > 0 merges consecutive audio
        blocks into chunks of at least that many frames (a gap, an image or the end ends one early)."""
    def __iter__(self) -> SessionReader: ...
    def __next__(self) -> SessionItem: ...
    @property
    def path(self) -> pathlib.Path:
        """The file being read."""
    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        """The metadata records read so far (the leading ones from the start): name -> key -> value."""
    @property
    def audio_format(self) -> tuple[int, int, int] | None:
        """(sample_rate, channels, capture time of the first frame in ns) once audio was read, else None."""
    @property
    def truncation(self) -> Truncation | None:
        """None for a complete file and until the end of the file is read (which merging ``audio_frames`` may
        read ahead to); then, for a file that was cut off, what it lost (it is read up to its last complete
        record, and the last item warns with a ``TruncatedSessionWarning``)."""

# --- the simulator ---

@final
class BoxConfig:
    """Every parameter of the virtual Boombox; ``BoxConfig()`` is the paper's bin."""

    def __init__(self) -> None: ...
    @classmethod
    def from_toml(cls, text: str) -> BoxConfig:
        """Parses TOML; missing fields take the defaults, also in a partial table (a partial mic entry takes
        the rest from the default mic of its channel), and unknown fields are an error."""
    def to_toml(self) -> str:
        """The config as a TOML document."""
    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> BoxConfig:
        """Builds a config from a (possibly partial, nested) dict of field values."""
    def to_dict(self) -> dict[str, Any]:
        """Every field as nested plain dicts."""
    @property
    def sample_rate(self) -> int:
        """Audio sample rate, Hz."""
    @property
    def drops(self) -> int:
        """Drops per session."""
    @property
    def box(self) -> BoxDescription:
        """The physical box (``[box]``): geometry, mics, camera, background and block sizes."""
    @property
    def geometry(self) -> BoxGeometry:
        """Inner size of the bin, ``box.geometry`` (what the scene and location functions take as ``geometry``)."""
    @property
    def mics(self) -> MicLayout:
        """The nominal microphones, ``box.mics`` (what the location functions take as ``mics``)."""
    @property
    def camera(self) -> CameraModel:
        """The top-down camera, ``box.camera`` (what the scene functions take as ``camera``)."""
    def __eq__(self, other: object, /) -> bool: ...

def simulate_drop(seed: int, shape: _ShapeName, config: BoxConfig | None = None, *, drop_id: int = 0) -> dict[str, Any]:
    """One standalone drop: the recording (audio [C, N] int16, sample_rate, release_sample, rgb, depth, mask,
    coverage, size, yaw_period), how the block slid and rolled while touching the bin (contact_motion:
    before_last_impact and after_last_impact, each {contact_s, floor_sliding_s, wall_sliding_s,
    floor_slip_m, wall_slip_m, rolling_s}), the contacts slower than the impacts (quiet_contacts: time_s from
    the release, normal_speed, effective_mass, surface), the impacts' effective masses
    (impact_effective_mass), the block's own modes (block_modes: one {kind, slot, frequency_hz, loss_factor}
    each, kind "bending_x", "bending_y", "bending_z" or "torsion"; empty for a rigid block such as the cube),
    the impacts' mode shapes (impact_mode_shapes [K, 3]: per impact, the impulse-weighted shape of the mode
    in each slot at its contact points; zero in the slots of absent modes) and
    its truth in the truth layout above, the same as a
    read_session truth entry: drop_id, shape, pose {x, y, yaw}, position, rotation (w, x, y, z), face_up,
    leaning, settle_time_ns, impacts {time_ns, point [K, 3], surface, impulse, normal_speed}; times in ns
    from the first audio sample (the release is at ``release_sample``)."""

def simulate_session(
    path: str | os.PathLike[str],
    *,
    seed: int = 0,
    session_id: int = 0,
    drops: int | None = None,
    config: BoxConfig | None = None,
    progress: bool = False,
) -> SessionSummary:
    """Simulates one session into an MCAP file; its summary: path, session_id, drops, duration_s, per_shape.

    ``seed`` is the box (mic placement, sensor responses, base gains, materials, plate, mains; 0 is the
    default box) and ``session_id`` its day (room temperature, a small gain drift, noise and hum). The
    file's ``boombox.session`` metadata record holds both, as ``box_seed`` and ``session_id``.
    """

def simulate_dataset(
    out_dir: str | os.PathLike[str],
    *,
    seed: int = 0,
    sessions: int = 5,
    drops: int | None = None,
    config: BoxConfig | None = None,
    progress: bool = True,
) -> list[SessionSummary]:
    """Simulates session_000.mcap .. in out_dir in parallel, with a progress bar on stderr; the summaries.

    ``seed`` is the box (0: the default box; another seed is another box) and the sessions are its days
    (session ids 0 .. sessions - 1). ``sessions`` must be 1 ..= 100000. The same entry point and defaults
    as ``boombox-sim dataset``.
    Ctrl-C stops it within a second with ``KeyboardInterrupt``; the unfinished sessions are removed.
    """

# --- the pose head (boombox_infer): a pose network's output as the service reads and draws it ---

def decode_pose(
    output: npt.NDArray[np.float32], *, layout: Sequence[str] | None = None, box: BoxDescription | None = None
) -> DecodedPose:
    """Decodes one pose network output (float32 [K], the entries of ``layout``, ``POSE_ENTRIES`` by default)
    against ``box`` (the paper's bin by default), as the service does."""

def render_pose(
    output: npt.NDArray[np.float32], *, layout: Sequence[str] | None = None, box: BoxDescription | None = None
) -> RenderedPose:
    """``decode_pose``, and the images the service draws of that pose with the box's camera on its empty floor."""

def mirror_channels(box: BoxDescription, axis: Literal["x", "y"]) -> list[int] | None:
    """The channel order of the box's mirror image in ``axis``: entry c is the channel whose mic sits where channel
    c's mic lands in the mirror; None where the mic layout is not symmetric in that axis (within 5 mm)."""

# --- model bundles ---

def bundle_metadata(metadata: dict[str, Any]) -> str:
    """Validates a model bundle's metadata and returns its JSON (for the ONNX ``metadata_props`` key
    ``BUNDLE_METADATA_KEY``); ``format_version`` may be left out. Keys: output ("pose" | "rgb" | "depth"),
    feature_config and detector_config (their ``to_dict()``), feature_fingerprint (must be the feature
    config's), box (a ``BoxDescription``'s ``to_dict()``: geometry, mics, camera, background, blocks),
    input_shape [1, channels, n_mels, frames], output_shape ([1, len(pose_layout)] for a pose network,
    [1, 3 or 1, height, width] (the camera's) for an image network), training {data_fingerprint, epochs,
    train_samples, members, views (both 1 when left out), metrics {name: value}}; a pose network adds
    pose_layout (its output's entries, ``POSE_ENTRIES``), an image network mask_thresholds {rgb: colour
    distance, depth_mm: height} (the rule of ``rgb_mask`` and ``depth_mask``) and depth_scale (mm per unit
    of the depth output, 430). Unknown keys, keys of the other kind, a wrong fingerprint or shape are a
    ConfigError."""

def read_bundle_metadata(text: str) -> dict[str, Any]:
    """Parses and validates a bundle's metadata JSON (as ``bundle_metadata`` writes it); a bundle of another
    ``format_version`` is a ConfigError that says so."""
