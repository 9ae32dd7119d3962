"""The shapes of the dicts ``boombox_rs`` returns, as ``TypedDict``s for type checkers and readers.

Each is what one function or ``to_dict`` method returns; the arrays are numpy arrays.
"""

from __future__ import annotations

from typing import Any, Literal, TypedDict

import numpy as np
import numpy.typing as npt

__all__ = [
    "AudioItem",
    "BackgroundDict",
    "BackgroundImages",
    "BlockSizesDict",
    "BoxDescriptionDict",
    "BoxGeometryDict",
    "CameraModelDict",
    "DecodedPose",
    "DepthItem",
    "GapItem",
    "GccPhatResult",
    "MaskPose",
    "MetadataItem",
    "Metrics",
    "MicDict",
    "MicLayoutDict",
    "OtherItem",
    "RecoverySummary",
    "RenderedImages",
    "RenderedPose",
    "RgbItem",
    "SessionItem",
    "ShapeGuess",
    "SessionSummary",
    "ShapeCounts",
    "TdoaLocation",
    "Truncation",
    "TruthItem",
]


class BoxGeometryDict(TypedDict):
    """``BoxGeometry.to_dict()``: inner size of the bin, metres."""

    length: float
    width: float
    height: float


class MicDict(TypedDict):
    """One microphone: its wall (channel 0 at x = -L/2, 1 at y = +W/2, 2 at x = +L/2, 3 at y = -W/2), its
    position along the wall from the wall's centre (m) and its height above the floor (m)."""

    wall: Literal["minus_x", "plus_y", "plus_x", "minus_y"]
    along: float
    height: float


class MicLayoutDict(TypedDict):
    """``MicLayout.to_dict()``: the mics in channel order."""

    mics: list[MicDict]


class CameraModelDict(TypedDict):
    """``CameraModel.to_dict()``: the camera's height (m), intrinsics (pixels) and image size."""

    height: float
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height_px: int


class BackgroundDict(TypedDict):
    """``BoxDescription.background``: the empty floor as the camera sees it, colour (r, g, b in 0..255) and
    depth (mm)."""

    rgb: list[float]
    depth_mm: float


class BlockSizesDict(TypedDict):
    """``BoxDescription.to_dict()["blocks"]``: each shape's (x, y, z) extents, metres."""

    cube: list[float]
    small_cuboid: list[float]
    large_cuboid: list[float]


class BoxDescriptionDict(TypedDict):
    """``BoxDescription.to_dict()``: the bin, its mics, its camera, its empty floor and its blocks."""

    geometry: BoxGeometryDict
    mics: MicLayoutDict
    camera: CameraModelDict
    background: BackgroundDict
    blocks: BlockSizesDict


class ShapeGuess(TypedDict):
    """``guess_shape``: the known block nearest to a footprint, how well it fits (1 for an exact fit) and
    the face pointing up for that footprint."""

    shape: Literal["cube", "small_cuboid", "large_cuboid"]
    fit: float
    up: Literal["+x", "+y", "+z"]


class DecodedPose(TypedDict):
    """``decode_pose``: a pose network's output as the service reads it. Centre x, y (m, box frame), yaw
    (rad: [0, pi/2) for a square footprint, else [0, pi)), the shape and its probability, the block's face
    pointing up and its probability, sigma_m (the centre's standard deviation per axis, m), the probability
    that the centre is localized (the paper's criterion), the confidence (that times the shape's
    probability), and the resting block's position [3] (m), rotation [4] (w, x, y, z), size [3] (m) and
    footprint [2] (long, short side, m)."""

    x: float
    y: float
    yaw: float
    shape: Literal["cube", "small_cuboid", "large_cuboid"]
    shape_probability: float
    up: Literal["+x", "+y", "+z"]
    up_probability: float
    sigma_m: float
    localization_probability: float
    confidence: float
    position: list[float]
    rotation: list[float]
    size: list[float]
    footprint: list[float]


class RenderedPose(DecodedPose):
    """``render_pose``: ``DecodedPose`` and the images drawn of it: rgb [H, W, 3] uint8, depth [H, W]
    float32 mm, mask [H, W] uint8, coverage [H, W] float32."""

    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32]
    mask: npt.NDArray[np.uint8]
    coverage: npt.NDArray[np.float32]


class GccPhatResult(TypedDict):
    """``gcc_phat``: pairs [P, 2] (i < j), delay [P] (samples, arrival at j minus at i), peak [P]."""

    pairs: npt.NDArray[np.int64]
    delay: npt.NDArray[np.float64]
    peak: npt.NDArray[np.float32]


class TdoaLocation(TypedDict):
    """``tdoa_locate``: the floor point (m, box frame) and the rms misfit of its delays (samples)."""

    x: float
    y: float
    rms_error: float


class BackgroundImages(TypedDict):
    """``background``: the empty bin, rgb [H, W, 3] uint8 and depth [H, W] float32 mm."""

    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32]


class RenderedImages(TypedDict):
    """``render``: rgb [H, W, 3] uint8, depth [H, W] float32 mm, mask [H, W] uint8 (1 = block), coverage
    [H, W] float32 (fraction of each pixel the block covers)."""

    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32]
    mask: npt.NDArray[np.uint8]
    coverage: npt.NDArray[np.float32]


class MaskPose(TypedDict):
    """``pose_from_mask``: x, y (m, box frame), yaw (rad in [0, pi)), corners_px [4, 2], area_px, length and
    width (m)."""

    x: float
    y: float
    yaw: float
    corners_px: npt.NDArray[np.float32]
    area_px: float
    length: float
    width: float


class Metrics(TypedDict):
    """``evaluate``: iou, detected, localized (the paper's rule), centre_error_cm and yaw_error_deg (None when
    nothing was detected)."""

    iou: float
    detected: bool
    localized: bool
    centre_error_cm: float | None
    yaw_error_deg: float | None


class ShapeCounts(TypedDict):
    """Drops per shape."""

    cube: int
    small_cuboid: int
    large_cuboid: int


class SessionSummary(TypedDict):
    """``simulate_session`` (and each of ``simulate_dataset``'s): the file, the session id, its drops,
    its duration (s) and its drops per shape."""

    path: str
    session_id: int
    drops: int
    duration_s: float
    per_shape: ShapeCounts


class MetadataItem(TypedDict):
    """A ``SessionReader`` item: one metadata record, its name and key-values."""

    kind: Literal["metadata"]
    name: str
    values: dict[str, str]


class AudioItem(TypedDict):
    """A ``SessionReader`` item: audio [C, n] int16 whose first frame is ``first_frame`` (frames from the
    session's first, gaps included), captured at ``time_ns``."""

    kind: Literal["audio"]
    first_frame: int
    time_ns: int
    audio: npt.NDArray[np.int16]


class GapItem(TypedDict):
    """A ``SessionReader`` item: ``frames`` frames of audio missing from frame ``frame`` on (from ``time_ns``),
    before the next audio item."""

    kind: Literal["gap"]
    frame: int
    frames: int
    time_ns: int


class RgbItem(TypedDict):
    """A ``SessionReader`` item: an RGB camera frame [H, W, 3] uint8 captured at ``time_ns``."""

    kind: Literal["rgb"]
    time_ns: int
    rgb: npt.NDArray[np.uint8]


class DepthItem(TypedDict):
    """A ``SessionReader`` item: a depth camera frame [H, W] float32 (mm) captured at ``time_ns``."""

    kind: Literal["depth"]
    time_ns: int
    depth: npt.NDArray[np.float32]


class TruthItem(TypedDict):
    """A ``SessionReader`` item: one drop's ground truth, the keys of a ``read_session`` truth entry."""

    kind: Literal["truth"]
    drop_id: int
    shape: Literal["cube", "small_cuboid", "large_cuboid"]
    pose: dict[str, float]
    position: npt.NDArray[np.float64]
    rotation: npt.NDArray[np.float64]
    face_up: str
    leaning: bool
    settle_time_ns: int
    impacts: dict[str, Any]


class OtherItem(TypedDict):
    """A ``SessionReader`` item: a message the reader does not decode (service messages, other topics)."""

    kind: Literal["other"]
    topic: str


SessionItem = MetadataItem | AudioItem | GapItem | RgbItem | DepthItem | TruthItem | OtherItem
"""One item ``SessionReader`` yields; ``item["kind"]`` tells which."""


class Truncation(TypedDict):
    """What a session MCAP that was cut off (its writer killed: no summary or footer) lost, as
    ``read_session(...)["truncation"]`` and ``SessionReader.truncation`` give it: the file's length, the bytes up
    to the end of its last complete record (what was read) and after it (lost), the kind and stated length of
    the record it ends inside (None when cut between records, or its framing is not there), whether the data
    section ended (every message there, only the summary or footer missing), the messages read and their latest
    log time (ns), and all that in words."""

    file_bytes: int
    complete_bytes: int
    lost_bytes: int
    partial_record: str | None
    partial_record_bytes: int | None
    data_complete: bool
    messages: int
    last_log_time_ns: int | None
    description: str


class RecoverySummary(TypedDict):
    """``recover_session``: the files, the messages copied (in all and per topic), the metadata records and
    attachments copied, the log time range (ns) of the messages, the copy's length, and what the input lost
    (``lost_bytes``, 0 and ``truncation`` None for a complete input)."""

    input: str
    output: str
    messages: int
    topics: dict[str, int]
    metadata_records: int
    attachments: int
    first_log_time_ns: int | None
    last_log_time_ns: int | None
    output_bytes: int
    lost_bytes: int
    truncation: Truncation | None
