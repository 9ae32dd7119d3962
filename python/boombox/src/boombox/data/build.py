"""``build_dataset``: a memory-mapped training set from session MCAPs, built in parallel and cached.

See the "Data sets" section of python/boombox/README.md for the format and the rules (which frame is
the label, how drops are matched to events, what is excluded and why).
"""

from __future__ import annotations

import bisect
import concurrent.futures as cf
import datetime as dt
import hashlib
import json
import logging
import os
import shutil
import tempfile
import threading
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

import boombox_rs

from .camera_labels import DEFAULT_HEIGHT_TOLERANCE, camera_label
from .cutter import ARRAYS, LabelOptions, SessionCutter
from .errors import DatasetError
from .frames import png_folder_frames, ros2_bag_frames

log = logging.getLogger("boombox.data")

FORMAT_VERSION = 1
"""The version of the data set format this module writes (``manifest["format_version"]``)."""
DEFAULT_AUDIO_MARGIN = 2205
"""Samples kept before and after each event window in ``audio.npy`` (50 ms at 44.1 kHz)."""
REASONS = ("missing", "overlapping", "clipped", "truncated", "no_frame", "no_label")
"""Why a drop is not a sample: no event found for it, another drop within its window, a clipped channel,
the recording ending inside its window, no camera frame to label it with, and (a session without truth,
labelled from the camera) a label frame that shows no block, no block's footprint or an implausible height."""
SESSION_RECORD = "boombox.session"
BOX_CONFIG_RECORD = "boombox.box_config"
# Audio blocks are merged into chunks of this many frames for the detector (fewer Python round trips).
CHUNK_FRAMES = 1 << 15


@dataclass(frozen=True)
class Recording:
    """A recorded session whose camera frames are kept apart from its audio MCAP: in a ROS 2 bag
    (``frames_bag``) or a PNG folder (``frames_dir``, ``rgb/<ns>.png`` and ``depth/<ns>.png``).

    The frames replace any camera topics of the audio MCAP; their times must be on its audio clock.
    ``rgb_topic`` / ``depth_topic`` choose the bag's image topics when it has several."""

    audio: Path
    frames_bag: Path | None = None
    frames_dir: Path | None = None
    rgb_topic: str | None = None
    depth_topic: str | None = None

    def __post_init__(self) -> None:
        if (self.frames_bag is None) == (self.frames_dir is None):
            raise DatasetError(
                f"recording {self.audio}: expected exactly one of frames_bag and frames_dir, "
                f"got {'both' if self.frames_bag is not None else 'neither'}"
            )


Input = str | os.PathLike[str] | Recording


@dataclass
class _Job:
    index: int
    audio: Path
    recording: Recording | None
    stem: str
    hashes: dict[str, Any] = field(default_factory=dict)


@dataclass
class _SessionResult:
    job: _Job
    rows: int
    samples: list[dict[str, Any]]  # with "row"
    excluded: list[dict[str, Any]]
    counts: dict[str, int]
    sample_rate: int
    camera: dict[str, Any]
    geometry: dict[str, Any]
    box: dict[str, Any]  # the box description, BoxDescription.to_dict()
    background: dict[str, Any]
    image_shape: tuple[int, int] | None
    labels_from: str  # "truth" (the session's truth topic) or "camera" (each sample's label frame)
    cut_off: dict[str, Any] | None  # what a session cut off by a killed writer lost, None when whole


# --- content hashes, memoised by file identity ---


class _HashMemo:
    """sha256 of files, remembered in ``cache_dir/hashes.json`` by (path, size, mtime, inode)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.lock = threading.Lock()
        try:
            self.known: dict[str, Any] = json.loads(path.read_text())
        except (OSError, ValueError):
            self.known = {}
        self.dirty = False

    def sha256(self, file: Path) -> str:
        st = file.stat()
        ident = [st.st_size, st.st_mtime_ns, st.st_ino]
        key = str(file.resolve())
        with self.lock:
            entry = self.known.get(key)
            if entry is not None and entry.get("ident") == ident:
                return str(entry["sha256"])
        h = hashlib.sha256()
        with open(file, "rb") as f:
            while chunk := f.read(1 << 22):
                h.update(chunk)
        digest = h.hexdigest()
        with self.lock:
            self.known[key] = {"ident": ident, "sha256": digest}
            self.dirty = True
        return digest

    def folder_sha256(self, folder: Path) -> str:
        h = hashlib.sha256()
        for p in sorted(folder.rglob("*.png")):
            h.update(f"{p.relative_to(folder).as_posix()}:{self.sha256(p)}\n".encode())
        return h.hexdigest()

    def save(self) -> None:
        with self.lock:
            if not self.dirty:
                return
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.{threading.get_ident()}")
            tmp.write_text(json.dumps(self.known))
            os.replace(tmp, self.path)
            self.dirty = False


def _jobs(inputs: Iterable[Input]) -> list[_Job]:
    jobs = []
    for i, item in enumerate(inputs):
        recording = item if isinstance(item, Recording) else None
        audio = Path(recording.audio if recording is not None else item)  # type: ignore[arg-type]
        if not audio.is_file():
            raise FileNotFoundError(f"session {audio}: no such file")
        if recording is not None:
            frames = recording.frames_bag if recording.frames_bag is not None else recording.frames_dir
            assert frames is not None
            if not Path(frames).exists():
                raise FileNotFoundError(f"camera frames of {audio}: {frames}: no such file or folder")
        jobs.append(_Job(index=i, audio=audio, recording=recording, stem=audio.stem))
    if not jobs:
        raise DatasetError("no inputs: expected at least one session MCAP")
    return jobs


def _hash_inputs(jobs: list[_Job], memo: _HashMemo, pool: cf.Executor) -> None:
    def one(job: _Job) -> None:
        job.hashes = {"path": str(job.audio), "size": job.audio.stat().st_size, "sha256": memo.sha256(job.audio)}
        rec = job.recording
        if rec is not None and rec.frames_bag is not None:
            bag = Path(rec.frames_bag)
            job.hashes["frames"] = {"kind": "ros2_bag", "path": str(bag), "sha256": memo.sha256(bag)}
            job.hashes["frames"].update({"rgb_topic": rec.rgb_topic, "depth_topic": rec.depth_topic})
        elif rec is not None and rec.frames_dir is not None:
            folder = Path(rec.frames_dir)
            job.hashes["frames"] = {"kind": "png_dir", "path": str(folder), "sha256": memo.folder_sha256(folder)}

    list(pool.map(one, jobs))
    memo.save()


BoxSource = boombox_rs.BoxConfig | boombox_rs.BoxDescription | str | os.PathLike[str]
"""What ``build_dataset(box_config=)`` takes: a ``BoxConfig``, a ``BoxDescription``, or a TOML file of either."""


def load_box_config(source: BoxSource) -> boombox_rs.BoxConfig:
    """The box config of a recording: a ``BoxConfig`` as it is; a ``BoxDescription`` (what ``boomboxd --box``
    reads and calibration writes) inside the default ``BoxConfig``; or a TOML file of either kind — the
    simulator's ``BoxConfig`` (the box under ``[box]``) or a box description (``[geometry]``,
    ``[[mics.mics]]``, ``[camera]``, ``[background]``, ``[blocks]``). A file that is neither says why not for
    both."""
    if isinstance(source, boombox_rs.BoxConfig):
        return source
    if isinstance(source, boombox_rs.BoxDescription):
        return boombox_rs.BoxConfig.from_dict({"box": source.to_dict()})
    path = Path(source)
    text = path.read_text()
    try:
        return boombox_rs.BoxConfig.from_toml(text)
    except ValueError as as_config:
        try:
            description = boombox_rs.BoxDescription.from_toml(text)
        except ValueError as as_description:
            raise DatasetError(
                f"box config {path}: expected a BoxConfig TOML (the box under [box]) or a box description TOML "
                f"([geometry], [[mics.mics]], [camera], [background], [blocks]); as a BoxConfig: {as_config}; "
                f"as a box description: {as_description}"
            ) from as_description
    return boombox_rs.BoxConfig.from_dict({"box": description.to_dict()})


def cache_key(
    jobs_hashes: Sequence[dict[str, Any]],
    stems: Sequence[str],
    features: boombox_rs.FeatureConfig,
    detector: boombox_rs.DetectorConfig,
    labels: LabelOptions,
    box_config: boombox_rs.BoxConfig | None,
) -> str:
    """The hex sha256 naming a data set: feature fingerprint, detector config, label options, the
    recordings' box config, and the inputs' content hashes and names (not their paths)."""
    inputs = []
    for h, stem in zip(jobs_hashes, stems, strict=True):
        entry = {"stem": stem, "sha256": h["sha256"]}
        if "frames" in h:
            entry["frames"] = {k: v for k, v in h["frames"].items() if k != "path"}
        inputs.append(entry)
    doc = {
        "format_version": FORMAT_VERSION,
        "feature_fingerprint": features.fingerprint(),
        "detector_config": detector.to_dict(),
        "labels": labels.to_dict(),
        "box_config": box_config.to_toml() if box_config is not None else None,
        "inputs": inputs,
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


# --- one session ---


def _items(job: _Job, reader: boombox_rs.SessionReader) -> Iterator[tuple[Any, ...]]:
    """The session's items as tuples, with the frames of a separate source merged in by time."""
    rec = job.recording
    frames: Iterator[tuple[str, int, Any]] | None = None
    if rec is not None and rec.frames_bag is not None:
        frames = ros2_bag_frames(Path(rec.frames_bag), rgb_topic=rec.rgb_topic, depth_topic=rec.depth_topic)
    elif rec is not None and rec.frames_dir is not None:
        frames = png_folder_frames(Path(rec.frames_dir))
    ahead = next(frames, None) if frames is not None else None
    for item in reader:
        if item["kind"] == "audio":
            while frames is not None and ahead is not None and ahead[1] <= item["time_ns"]:
                yield ahead
                ahead = next(frames, None)
            yield ("audio", item["first_frame"], item["time_ns"], item["audio"])
        elif item["kind"] == "rgb":
            if frames is None:  # a separate source replaces the file's own camera
                yield ("rgb", item["time_ns"], item["rgb"])
        elif item["kind"] == "depth":
            if frames is None:
                yield ("depth", item["time_ns"], item["depth"])
        elif item["kind"] == "gap":
            yield ("gap", item["frames"])
        elif item["kind"] == "truth":
            yield ("truth", item)
    while frames is not None and ahead is not None:
        yield ahead
        ahead = next(frames, None)


def _int_or_none(values: dict[str, str], key: str) -> int | None:
    try:
        return int(values[key])
    except (KeyError, ValueError):
        return None


def _match(
    truths: list[dict[str, Any]], events: list[Any], tolerance_ns: int
) -> tuple[dict[int, Any], int, dict[int, bool]]:
    """Matches events to drops by time: an event belongs to the latest drop whose first impact (less
    the tolerance) precedes its onset and whose last impact (plus the tolerance) follows it; the first
    such event is the drop's. Returns drop index -> event, the unmatched events, and drop index ->
    whether another drop's impacts fall inside its event's window."""
    spans = []
    for t in truths:
        times = np.asarray(t["impacts"]["time_ns"], dtype=np.int64)
        first = int(times.min()) if len(times) else int(t["settle_time_ns"])
        last = int(times.max()) if len(times) else int(t["settle_time_ns"])
        spans.append((first, last))
    order = sorted(range(len(truths)), key=lambda i: spans[i][0])
    firsts = [spans[i][0] - tolerance_ns for i in order]
    matched: dict[int, Any] = {}
    unmatched = 0
    for ev in sorted(events, key=lambda e: e.onset_ns):
        k = bisect.bisect_right(firsts, ev.onset_ns) - 1
        drop = order[k] if k >= 0 else None
        if drop is None or ev.onset_ns > spans[drop][1] + tolerance_ns or drop in matched:
            unmatched += 1
            continue
        matched[drop] = ev
    impacts = [np.asarray(t["impacts"]["time_ns"], dtype=np.int64) for t in truths]
    crowded = {
        drop: any(np.any((ts >= ev.start_ns) & (ts < ev.stop_ns)) for j, ts in enumerate(impacts) if j != drop)
        for drop, ev in matched.items()
    }
    return matched, unmatched, crowded


def _background(
    cutter_depth: np.ndarray, cutter_rgb: np.ndarray, box: boombox_rs.BoxConfig | None
) -> tuple[np.ndarray, dict[str, Any]]:
    """The empty bin's depth image (for the masks) and the floor's colour and depth (for the manifest):
    rendered from the box config when there is one, else the per-pixel median of the label frames
    (the block lies elsewhere in most of them)."""
    if box is not None:
        bg = boombox_rs.background(camera=box.camera, geometry=box.geometry)
        depth, rgb = bg["depth"].astype(np.float32), bg["rgb"]
        source = "rendered"
    else:
        if len(cutter_depth) < 3:
            raise DatasetError(
                f"{len(cutter_depth)} labelled frames: expected at least 3 to estimate the empty bin from, "
                "or give the box config (box_config=) to render it"
            )
        depth = np.median(cutter_depth, axis=0).astype(np.float32)
        rgb = np.median(cutter_rgb, axis=0)
        source = "median of the label frames"
    valid = depth > 0
    floor = {
        "rgb": [float(v) for v in np.median(np.asarray(rgb, dtype=np.float64).reshape(-1, 3), axis=0)],
        "depth_mm": float(np.median(depth[valid])) if valid.any() else 0.0,
        "source": source,
    }
    return depth, floor


def masks_from_depth(depth: np.ndarray, background_depth: np.ndarray, height_mm: float) -> np.ndarray:
    """1 where a valid depth reading lies more than ``height_mm`` above the empty bin's floor."""
    depth = np.asarray(depth, dtype=np.float32)
    valid = np.isfinite(depth) & (depth > 0)
    return (valid & (background_depth - depth > height_mm)).astype(np.uint8)


def _build_session(
    job: _Job,
    part_dir: Path,
    features: boombox_rs.FeatureConfig,
    detector: boombox_rs.DetectorConfig,
    labels: LabelOptions,
    box_config: boombox_rs.BoxConfig | None,
    stop: threading.Event,
    tick: Any,
) -> _SessionResult:
    reader = boombox_rs.SessionReader(job.audio, audio_frames=CHUNK_FRAMES)
    meta = reader.metadata
    record = meta.get(SESSION_RECORD, {})
    box_toml = meta.get(BOX_CONFIG_RECORD, {}).get("toml")
    if job.recording is None and box_toml is not None:
        box: boombox_rs.BoxConfig | None = boombox_rs.BoxConfig.from_toml(box_toml)
    else:
        box = box_config
    geometry_source = box if box is not None else boombox_rs.BoxConfig()
    session_id = _int_or_none(record, "session_id")
    box_seed = _int_or_none(record, "box_seed")
    if box_seed is None and record.get("source") == "boombox_sim":
        box_seed = _int_or_none(record, "seed")
    cutter: SessionCutter | None = None
    truths: list[dict[str, Any]] = []
    early: list[tuple[Any, ...]] = []  # frames before the first audio block (the rate is not known yet)
    for item in _items(job, reader):
        if stop.is_set():
            raise KeyboardInterrupt
        kind = item[0]
        if kind == "audio":
            if cutter is None:
                fmt = reader.audio_format
                assert fmt is not None
                cutter = SessionCutter(part_dir, f"{job.index:05d}", fmt[0], features, detector, labels)
                for frame in early:
                    cutter.frame(*frame)
            tick(len(cutter.audio(item[1], item[2], item[3])))
        elif kind == "gap" and cutter is not None:
            tick(len(cutter.gap(item[1])))
        elif kind == "truth":
            truths.append(item[1])
        elif kind in ("rgb", "depth"):
            if cutter is None:
                early.append(item)
            else:
                cutter.frame(item[0], item[1], item[2])
    if cutter is None:
        raise DatasetError(f"{job.audio}: no audio on /boombox/audio: expected a session recording")
    tick(len(cutter.finish()))
    truncation = reader.truncation
    cut_off = None
    if truncation is not None:
        # A recording whose writer was killed: read up to its last complete chunk, and said so.
        cut_off = {
            "session": job.stem,
            "lost_bytes": truncation["lost_bytes"],
            "description": truncation["description"],
        }
        log.warning("%s was %s: its drops up to there are in the data set", job.audio, truncation["description"])
    if cutter.frames_seen == 0 and cutter.events:
        raise DatasetError(
            f"{job.audio}: {len(cutter.events)} events but no camera frames: expected /camera/rgb and "
            "/camera/depth in the session, or its frames from a ROS 2 bag or a PNG folder"
        )

    # Drops, samples and exclusions.
    counts = {"drops": 0, "samples": 0, "unmatched_events": 0, **{r: 0 for r in REASONS}}
    samples: list[dict[str, Any]] = []
    excluded: list[dict[str, Any]] = []
    base = {"session": job.stem, "session_id": session_id, "box_seed": box_seed, "input": job.index}

    def exclude(drop_id: int, reason: str) -> None:
        counts[reason] += 1
        excluded.append({"session": job.stem, "drop_id": drop_id, "reason": reason})

    if truths:
        counts["drops"] = len(truths)
        matched, counts["unmatched_events"], crowded = _match(
            truths, cutter.events, int(labels.match_tolerance_ms * 1e6)
        )
        for i, t in enumerate(truths):
            ev = matched.get(i)
            drop_id = int(t["drop_id"])
            if ev is None:
                exclude(drop_id, "missing")
            elif ev.reason == "overlapping" or crowded[i]:
                exclude(drop_id, "overlapping")
            elif ev.reason is not None:
                exclude(drop_id, ev.reason)
            else:
                pose = t["pose"]
                truth = {
                    "x": float(pose["x"]),
                    "y": float(pose["y"]),
                    "yaw": float(pose["yaw"]),
                    "face_up": t["face_up"],
                    "leaning": bool(t["leaning"]),
                }
                samples.append(
                    {
                        **base,
                        "drop_id": drop_id,
                        "onset_ns": ev.onset_ns,
                        "frame_time_ns": ev.frame_time_ns,
                        "shape": t["shape"],
                        "truth": truth,
                        "row": ev.row,
                    }
                )
    else:
        counts["drops"] = len(cutter.events)
        for ev in cutter.events:
            if ev.reason is not None:
                exclude(ev.index, ev.reason)
            else:
                samples.append(
                    {
                        **base,
                        "drop_id": ev.index,
                        "onset_ns": ev.onset_ns,
                        "frame_time_ns": ev.frame_time_ns,
                        "shape": None,
                        "truth": None,
                        "row": ev.row,
                    }
                )
    samples.sort(key=lambda s: s["row"])

    # Masks of every cut row against the empty bin.
    h, w = cutter.image_shape if cutter.image_shape is not None else (0, 0)
    rows = cutter.rows
    depth = (
        np.memmap(cutter.paths["depth"], dtype=np.float32, mode="r", shape=(rows, h, w))
        if rows
        else np.zeros((0, h, w), np.float32)
    )
    rgb = (
        np.memmap(cutter.paths["rgb"], dtype=np.uint8, mode="r", shape=(rows, h, w, 3))
        if rows
        else np.zeros((0, h, w, 3), np.uint8)
    )
    kept = [s["row"] for s in samples]
    background = {"rgb": [0.0, 0.0, 0.0], "depth_mm": 0.0, "source": "none"}
    with open(cutter.paths["mask"], "wb") as f:
        if kept:
            bg_depth, background = _background(np.asarray(depth[kept]), np.asarray(rgb[kept]), box)
            if bg_depth.shape != (h, w):
                raise DatasetError(
                    f"{job.audio}: the camera frames are {w} x {h} but the box config's camera is "
                    f"{bg_depth.shape[1]} x {bg_depth.shape[0]}"
                )
            for a in range(0, rows, 256):
                f.write(masks_from_depth(depth[a : a + 256], bg_depth, labels.mask_height_mm).data)
            if not truths:
                samples = _label_from_camera(samples, depth, bg_depth, geometry_source.box, labels, exclude)
    del depth, rgb
    counts["samples"] = len(samples)
    if excluded:
        log.info(
            "%s: %d samples of %d drops; excluded %s",
            job.stem,
            len(samples),
            counts["drops"],
            ", ".join(f"{counts[r]} {r}" for r in REASONS if counts[r]),
        )
    for e in excluded:
        log.debug("%s drop %d excluded: %s", e["session"], e["drop_id"], e["reason"])
    return _SessionResult(
        job=job,
        rows=rows,
        samples=samples,
        excluded=excluded,
        counts=counts,
        sample_rate=cutter.rate,
        camera=dict(geometry_source.camera.to_dict()),
        geometry=dict(geometry_source.geometry.to_dict()),
        box=dict(geometry_source.box.to_dict()),
        background=background,
        image_shape=cutter.image_shape,
        cut_off=cut_off,
        labels_from="truth" if truths else "camera",
    )


def _label_from_camera(
    samples: list[dict[str, Any]],
    depth: np.ndarray,
    background_depth: np.ndarray,
    box: boombox_rs.BoxDescription,
    labels: LabelOptions,
    exclude: Any,
) -> list[dict[str, Any]]:
    """The samples of a session without truth, each with the shape and truth its own label frame shows
    (``camera_labels.camera_label`` on its mask); one that shows none is excluded as ``no_label``."""
    kept = []
    for s in samples:
        frame = np.asarray(depth[s["row"]])
        mask = masks_from_depth(frame, background_depth, labels.mask_height_mm)
        label = camera_label(mask, frame, background_depth, box, height_tolerance=labels.height_tolerance)
        if label is None:
            exclude(s["drop_id"], "no_label")
        else:
            kept.append({**s, "shape": label[0], "truth": label[1]})
    return kept


# --- the whole data set ---


def _copy_rows(src: Path, dst: Any, row_bytes: int, rows: list[int], buffer_rows: int) -> None:
    """Appends rows ``rows`` (sorted) of the raw file ``src`` to the open file ``dst``, run by run."""
    if not rows:
        return
    with open(src, "rb") as f:
        i = 0
        while i < len(rows):
            j = i
            while j + 1 < len(rows) and rows[j + 1] == rows[j] + 1 and j + 1 - i < buffer_rows:
                j += 1
            f.seek(rows[i] * row_bytes)
            n = (j - i + 1) * row_bytes
            data = f.read(n)
            if len(data) != n:
                raise DatasetError(f"{src}: {len(data)} bytes where {n} were written")
            dst.write(data)
            i = j + 1


def _assemble(
    staging: Path,
    results: list[_SessionResult],
    features: boombox_rs.FeatureConfig,
    margin: int,
    shape: tuple[int, int],
    progress: bool,
) -> int:
    """Writes the data set's .npy files from the sessions' part files (samples in session order)."""
    n = sum(len(r.samples) for r in results)
    h, w = shape
    c, mels, frames = features.feature_shape
    per_sample = {
        "features": (np.float32, (c, mels, frames)),
        "audio": (np.int16, (c, features.window_samples + 2 * margin)),
        "rgb": (np.uint8, (h, w, 3)),
        "depth": (np.float32, (h, w)),
        "mask": (np.uint8, (h, w)),
    }
    total = sum(np.dtype(d).itemsize * int(np.prod(s)) for d, s in per_sample.values()) * n
    with tqdm(total=total, unit="B", unit_scale=True, desc="writing", disable=not progress, leave=False) as bar:
        for name in ARRAYS:
            dtype, sample_shape = per_sample[name]
            row_bytes = np.dtype(dtype).itemsize * int(np.prod(sample_shape))
            path = staging / f"{name}.npy"
            array = np.lib.format.open_memmap(path, mode="w+", dtype=dtype, shape=(n, *sample_shape))
            offset = array.offset
            del array
            with open(path, "r+b") as out:
                out.seek(offset)
                for r in results:
                    part = staging / "parts" / f"{r.job.index:05d}.{name}.bin"
                    _copy_rows(part, out, row_bytes, [s["row"] for s in r.samples], max(1, (32 << 20) // row_bytes))
                    bar.update(row_bytes * len(r.samples))
                    part.unlink()
    return n


def build_dataset(
    inputs: Iterable[Input],
    cache_dir: str | os.PathLike[str],
    *,
    feature_config: boombox_rs.FeatureConfig | None = None,
    detector_config: boombox_rs.DetectorConfig | None = None,
    workers: int | None = None,
    progress: bool = True,
    audio_margin: int = DEFAULT_AUDIO_MARGIN,
    settle_s: float = 3.0,
    pair_tolerance_ms: float = 50.0,
    mask_height_mm: float = 10.0,
    match_tolerance_ms: float = 50.0,
    height_tolerance: float = DEFAULT_HEIGHT_TOLERANCE,
    box_config: BoxSource | None = None,
) -> Path:
    """Builds (or finds in ``cache_dir``) the data set of ``inputs`` and returns its folder.

    ``inputs`` are session MCAPs (simulated, or recorded with their camera topics) and ``Recording``s
    (audio MCAP plus frames from a ROS 2 bag or a PNG folder). Each session is streamed: its audio goes
    through the service's event detector (``detector_config``), each event's window through
    ``log_mel_batch`` (``feature_config``), and its label is the last camera frame after the onset within
    ``settle_s`` and before the next event (depth paired within ``pair_tolerance_ms``); the mask marks depth
    more than ``mask_height_mm`` above the empty bin. Events are matched to the truth drops, where a
    session has them, within ``match_tolerance_ms`` of their impacts. Drops that are missing, overlapping,
    clipped, truncated or without a frame are counted, logged and listed in the manifest.

    A session without truth (a recording) is labelled from the camera: each sample's shape and truth
    ``{x, y, yaw, face_up, leaning}`` are read from its own label frame (``camera_labels.camera_label``: the
    mask's rectangle, the block whose footprint it fits, the vertical extent nearest the block's measured
    height, leaning when that is off by more than ``height_tolerance`` of it); a frame that shows no block is
    excluded as ``no_label``. The manifest's ``inputs`` say where each session's labels came from
    (``labels_from``: ``"truth"`` or ``"camera"``).

    ``box_config`` gives the recordings' box (camera, geometry, blocks, ...) and empty bin (rendered): a
    ``BoxConfig``, a ``BoxDescription``, or a TOML file of either (``load_box_config``); without it they take
    the default box and the empty bin is the median of their label frames. Simulated sessions always use
    the box config they store. The manifest's ``box`` is that box's description.

    Sessions are built in parallel on ``workers`` threads (default: one per core, at most one per
    session). The result is cached under a key of the feature fingerprint, the detector config, these
    options and the inputs' content hashes: a second call with the same inputs returns at once.
    """
    features = feature_config if feature_config is not None else boombox_rs.FeatureConfig()
    detector = detector_config if detector_config is not None else boombox_rs.DetectorConfig()
    if not isinstance(audio_margin, int) or audio_margin < 0:
        raise DatasetError(f"audio_margin must be a whole number of samples >= 0, got {audio_margin!r}")
    for name, value in (
        ("settle_s", settle_s),
        ("pair_tolerance_ms", pair_tolerance_ms),
        ("mask_height_mm", mask_height_mm),
        ("match_tolerance_ms", match_tolerance_ms),
        ("height_tolerance", height_tolerance),
    ):
        if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
            raise DatasetError(f"{name} must be a finite number > 0, got {value!r}")
    labels = LabelOptions(
        int(audio_margin),
        float(settle_s),
        float(pair_tolerance_ms),
        float(mask_height_mm),
        float(match_tolerance_ms),
        float(height_tolerance),
    )
    box = load_box_config(box_config) if box_config is not None else None
    jobs = _jobs(inputs)
    cache = Path(cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    n_workers = max(1, min(workers if workers is not None else (os.cpu_count() or 1), len(jobs)))
    if workers is not None and workers < 1:
        raise DatasetError(f"workers must be >= 1, got {workers}")
    memo = _HashMemo(cache / "hashes.json")
    with cf.ThreadPoolExecutor(n_workers, thread_name_prefix="boombox-data") as pool:
        _hash_inputs(jobs, memo, pool)
        key = cache_key([j.hashes for j in jobs], [j.stem for j in jobs], features, detector, labels, box)
        entry = cache / key[:16]
        if _is_entry(entry, key):
            log.info("data set %s: cached", entry)
            return entry
        staging = Path(tempfile.mkdtemp(prefix=f".building-{key[:16]}-", dir=cache))
        try:
            results = _run_sessions(jobs, staging, features, detector, labels, box, pool, progress)
            _finish(staging, results, key, features, detector, labels, jobs, progress)
            try:
                os.replace(staging, entry)
            except OSError:
                if not _is_entry(entry, key):  # another build won the race with the same key: use it
                    raise
                shutil.rmtree(staging, ignore_errors=True)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
    return entry


def _is_entry(entry: Path, key: str) -> bool:
    try:
        manifest = json.loads((entry / "manifest.json").read_text())
    except (OSError, ValueError):
        return False
    return manifest.get("key") == key and manifest.get("format_version") == FORMAT_VERSION


def _run_sessions(
    jobs: list[_Job],
    staging: Path,
    features: boombox_rs.FeatureConfig,
    detector: boombox_rs.DetectorConfig,
    labels: LabelOptions,
    box_config: boombox_rs.BoxConfig | None,
    pool: cf.Executor,
    progress: bool,
) -> list[_SessionResult]:
    parts = staging / "parts"
    parts.mkdir()
    expected = 0
    for job in jobs:
        try:
            record = boombox_rs.SessionReader(job.audio).metadata.get(SESSION_RECORD, {})
        except ValueError as e:
            raise DatasetError(f"{job.audio}: {e}") from e
        expected += _int_or_none(record, "drops") or 0
    stop = threading.Event()
    lock = threading.Lock()
    bar = tqdm(total=expected or None, unit="event", desc=f"{len(jobs)} sessions", disable=not progress)

    def tick(n: int) -> None:
        if n:
            with lock:
                bar.update(n)

    futures = {
        pool.submit(_build_session, job, parts, features, detector, labels, box_config, stop, tick): job for job in jobs
    }
    results: dict[int, _SessionResult] = {}
    try:
        pending = set(futures)
        while pending:
            done, pending = cf.wait(pending, timeout=0.2, return_when=cf.FIRST_EXCEPTION)
            for f in done:
                job = futures[f]
                try:
                    results[job.index] = f.result()
                except ValueError as e:
                    if isinstance(e, DatasetError) and str(job.audio) in str(e):
                        raise
                    raise DatasetError(f"{job.audio}: {e}") from e
                with lock:
                    bar.set_postfix(done=f"{len(results)}/{len(jobs)}")
    except BaseException:
        stop.set()
        for f in futures:
            f.cancel()
        cf.wait(futures)
        raise
    finally:
        bar.close()
    return [results[j.index] for j in jobs]


def _finish(
    staging: Path,
    results: list[_SessionResult],
    key: str,
    features: boombox_rs.FeatureConfig,
    detector: boombox_rs.DetectorConfig,
    labels: LabelOptions,
    jobs: list[_Job],
    progress: bool,
) -> None:
    first = results[0]
    for r in results[1:]:
        for what, a, b in (
            ("sample rate", first.sample_rate, r.sample_rate),
            ("camera", first.camera, r.camera),
            ("box geometry", first.geometry, r.geometry),
            ("box description", first.box, r.box),
        ):
            if a != b:
                raise DatasetError(
                    f"{r.job.audio}: its {what} is {b}, expected {a} like {first.job.audio}: "
                    "one data set holds sessions of one camera and bin"
                )
    shapes = {r.image_shape for r in results if r.samples and r.image_shape is not None}
    if len(shapes) > 1:
        raise DatasetError(f"the sessions' camera frames differ in size: {sorted(shapes)}; expected one size")
    shape = shapes.pop() if shapes else (first.camera["height_px"], first.camera["width"])
    n = _assemble(staging, results, features, labels.audio_margin, shape, progress)
    shutil.rmtree(staging / "parts")
    with open(staging / "samples.jsonl", "w") as f:
        index = 0
        for r in results:
            for s in r.samples:
                row = {"index": index, **{k: v for k, v in s.items() if k != "row"}}
                f.write(json.dumps(row) + "\n")
                index += 1
    counts = {"sessions": len(results), "drops": 0, "samples": n, "unmatched_events": 0, **{k: 0 for k in REASONS}}
    for r in results:
        for k in ("drops", "unmatched_events", *REASONS):
            counts[k] += r.counts[k]
    backgrounds = [r.background for r in results if r.samples]
    background = {
        "rgb": [float(v) for v in np.median([b["rgb"] for b in backgrounds], axis=0)] if backgrounds else [0.0] * 3,
        "depth_mm": float(np.median([b["depth_mm"] for b in backgrounds])) if backgrounds else 0.0,
    }
    manifest = {
        "format_version": FORMAT_VERSION,
        "key": key,
        "data_fingerprint": key,
        "feature_config": features.to_dict(),
        "feature_fingerprint": features.fingerprint(),
        "detector_config": detector.to_dict(),
        "labels": labels.to_dict(),
        "camera": first.camera,
        "geometry": first.geometry,
        "box": first.box,
        "background": background,
        "sample_rate": first.sample_rate,
        "audio_margin": labels.audio_margin,
        "inputs": [{**j.hashes, "labels_from": r.labels_from} for j, r in zip(jobs, results, strict=True)],
        "counts": counts,
        "excluded": [e for r in results for e in r.excluded],
        "cut_off": [r.cut_off for r in results if r.cut_off is not None],
        "created": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
    }
    tmp = staging / "manifest.json.tmp"
    tmp.write_text(json.dumps(manifest, indent=1))
    os.replace(tmp, staging / "manifest.json")
    log.info(
        "data set %s: %d samples from %d drops of %d sessions; excluded %s; %d unmatched events",
        key[:16],
        n,
        counts["drops"],
        counts["sessions"],
        ", ".join(f"{counts[k]} {k}" for k in REASONS),
        counts["unmatched_events"],
    )
