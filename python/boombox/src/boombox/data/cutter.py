"""One session, streamed: audio blocks into the service's event detector, each event's window (with
margins) cut from a bounded ring of recent audio (``boombox_rs.AudioRing``, the ring the service cuts
its windows from), and its label frame picked from a bounded buffer of recent camera frames. Part files
of one session are written as the events resolve.

The label of an event is the last RGB frame captured after its onset and before both the next event's
onset and ``onset + settle_s`` (the scene has settled, and the next drop has not begun); the depth
frame is the one nearest to it in time, within ``pair_tolerance_ms``.
"""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import numpy.typing as npt

import boombox_rs

from .camera_labels import DEFAULT_HEIGHT_TOLERANCE
from .errors import DatasetError

# Resolved events are cut and featurised this many at a time (bounded memory, batched log-mel).
BATCH = 32
# The arrays of a part (one session) and of a data set, with their per-sample dtypes.
ARRAYS = ("features", "audio", "rgb", "depth", "mask")


@dataclass(frozen=True)
class LabelOptions:
    """How events get their labels and how drops are matched to events (part of the cache key)."""

    audio_margin: int
    settle_s: float
    pair_tolerance_ms: float
    mask_height_mm: float
    match_tolerance_ms: float
    height_tolerance: float = DEFAULT_HEIGHT_TOLERANCE  # camera labels: the top's distance to an extent, relative

    def to_dict(self) -> dict[str, float | int]:
        """The options as a plain dict (stored in the manifest)."""
        return {
            "audio_margin": self.audio_margin,
            "settle_s": self.settle_s,
            "pair_tolerance_ms": self.pair_tolerance_ms,
            "mask_height_mm": self.mask_height_mm,
            "match_tolerance_ms": self.match_tolerance_ms,
            "height_tolerance": self.height_tolerance,
        }


@dataclass
class EventRecord:
    """One detected event of a session and what became of it."""

    index: int
    onset: int
    start: int
    stop: int
    onset_ns: int
    start_ns: int
    stop_ns: int
    clipped: bool
    overlapping: bool
    truncated: bool
    frame_time_ns: int | None = None
    row: int | None = None  # row in the session's part files, None when not cut
    reason: str | None = None  # why it cannot be a sample, from the audio and the frames alone


class SessionCutter:
    """Feeds one session's items through the detector and writes its events' windows, features and
    label frames into part files under ``part_dir`` (``<name>.<array>.bin``, raw C-order rows)."""

    def __init__(
        self,
        part_dir: Path,
        name: str,
        sample_rate: int,
        features: boombox_rs.FeatureConfig,
        detector: boombox_rs.DetectorConfig,
        labels: LabelOptions,
    ) -> None:
        self.features = features
        self.labels = labels
        self.rate = sample_rate
        self.channels = features.channels
        self.window = features.window_samples
        self.margin = labels.audio_margin
        self.detector = boombox_rs.EventDetector(sample_rate, features, detector)
        self.settle_ns = int(round(labels.settle_s * 1e9))
        self.settle_frames = int(round(labels.settle_s * sample_rate))
        # An event is reported once its window is complete; allow a second more for the detector's grouping.
        self.latency = self.window + sample_rate
        self.pair_ns = int(round(labels.pair_tolerance_ms * 1e6))
        self.ring = boombox_rs.AudioRing(self.channels)
        self.seen = 0
        self.anchors: list[tuple[int, int]] = []  # (frame, time_ns) where the sample clock (re)starts
        self._anchor_next = True
        self.now_ns = 0
        self.pending: deque[EventRecord] = deque()
        self.events: list[EventRecord] = []
        self.rgb: deque[tuple[int, npt.NDArray[np.uint8]]] = deque()
        self.depth: deque[tuple[int, npt.NDArray[np.float32]]] = deque()
        self.frames_seen = 0
        self.image_shape: tuple[int, int] | None = None
        self.batch: list[tuple[EventRecord, npt.NDArray[np.uint8], npt.NDArray[np.float32]]] = []
        self.rows = 0
        self.paths = {a: part_dir / f"{name}.{a}.bin" for a in ARRAYS}
        self._files: dict[str, BinaryIO] = {a: open(self.paths[a], "wb") for a in ARRAYS if a != "mask"}  # noqa: SIM115

    # --- the sample clock ---

    def frame_to_ns(self, frame: int) -> int:
        """Capture time of session frame ``frame`` (the clock of the audio block timestamps)."""
        if not self.anchors:
            return int(round(frame * 1e9 / self.rate))
        i = max(bisect.bisect_right(self.anchors, (frame, 2**63)) - 1, 0)
        f0, t0 = self.anchors[i]
        return t0 + int(round((frame - f0) * 1e9 / self.rate))

    # --- feeding ---

    def audio(self, first_frame: int, time_ns: int, samples: npt.NDArray[np.int16]) -> list[EventRecord]:
        """Feeds one audio chunk [C, n] placed at ``first_frame``; the events it completed."""
        if first_frame != self.seen:
            raise DatasetError(f"audio chunk at frame {first_frame}: expected frame {self.seen} (after the last chunk)")
        if self._anchor_next:
            self.anchors.append((first_frame, time_ns))
            self._anchor_next = False
        n = samples.shape[1]
        self.ring.push(samples)
        self.seen += n
        self.now_ns = max(self.now_ns, time_ns)
        found = self._add(self.detector.push(samples))
        self._resolve(final=False)
        self._trim()
        return found

    def gap(self, frames: int) -> list[EventRecord]:
        """Feeds ``frames`` frames of missing audio as zeros (as ``read_session`` fills them)."""
        found: list[EventRecord] = []
        step = 1 << 16
        done = 0
        while done < frames:
            n = min(step, frames - done)
            zeros = np.zeros((self.channels, n), dtype=np.int16)
            self.ring.push_silence(n)
            self.seen += n
            found += self._add(self.detector.push(zeros))
            done += n
        self._anchor_next = True
        self._resolve(final=False)
        self._trim()
        return found

    def frame(self, kind: str, time_ns: int, image: npt.NDArray[Any]) -> None:
        """Keeps one camera frame ("rgb" [H, W, 3] uint8 or "depth" [H, W] float32 mm) for labelling."""
        shape = (int(image.shape[0]), int(image.shape[1]))
        if self.image_shape is None:
            self.image_shape = shape
        elif shape != self.image_shape:
            raise DatasetError(
                f"{kind} frame at {time_ns} ns is {shape[1]} x {shape[0]}: expected "
                f"{self.image_shape[1]} x {self.image_shape[0]} like the session's first frame"
            )
        self.frames_seen += 1
        if kind == "rgb":
            self.rgb.append((time_ns, np.asarray(image, dtype=np.uint8)))
        else:
            self.depth.append((time_ns, np.asarray(image, dtype=np.float32)))

    def finish(self) -> list[EventRecord]:
        """Ends the stream: the last events, every pending one resolved and the part files closed."""
        found = self._add(self.detector.finish())
        self._resolve(final=True)
        self._flush()
        for f in self._files.values():
            f.close()
        return found

    # --- events ---

    def _add(self, events: list[boombox_rs.Event]) -> list[EventRecord]:
        found = []
        for e in events:
            record = EventRecord(
                index=len(self.events) + len(self.pending),
                onset=e.onset,
                start=e.start,
                stop=e.stop,
                onset_ns=self.frame_to_ns(e.onset),
                start_ns=self.frame_to_ns(e.start),
                stop_ns=self.frame_to_ns(e.stop),
                clipped=e.clipped,
                overlapping=e.overlapping,
                truncated=e.truncated,
            )
            self.pending.append(record)
            found.append(record)
        return found

    def _resolve(self, *, final: bool) -> None:
        while self.pending:
            ev = self.pending[0]
            limit = ev.onset_ns + self.settle_ns
            if len(self.pending) > 1:
                bound, known = min(self.pending[1].onset_ns, limit), True
            else:
                bound, known = limit, self.seen >= ev.onset + self.settle_frames + self.latency
            audio_ok = self.seen >= ev.stop + self.margin
            if not final and not (audio_ok and known and self.now_ns >= bound):
                return
            self.pending.popleft()
            self._finish_event(ev, bound)

    def _pick_frames(self, ev: EventRecord, bound: int) -> tuple[int, Any, Any] | None:
        rgb = [(t, im) for t, im in self.rgb if ev.onset_ns < t < bound]
        if not rgb:
            return None
        t, image = rgb[-1]
        best = min(self.depth, key=lambda d: abs(d[0] - t), default=None)
        if best is None or abs(best[0] - t) > self.pair_ns:
            return None
        return t, image, best[1]

    def _finish_event(self, ev: EventRecord, bound: int) -> None:
        self.events.append(ev)
        picked = self._pick_frames(ev, bound)
        if picked is not None:
            ev.frame_time_ns = picked[0]
        if ev.overlapping:
            ev.reason = "overlapping"
        elif ev.clipped:
            ev.reason = "clipped"
        elif ev.truncated:
            ev.reason = "truncated"
        elif picked is None:
            ev.reason = "no_frame"
        if ev.reason is not None or picked is None:
            return
        ev.row = self.rows
        self.rows += 1
        self.batch.append((ev, picked[1], picked[2]))
        if len(self.batch) >= BATCH:
            self._flush()

    def _flush(self) -> None:
        if not self.batch:
            return
        m, w = self.margin, self.window
        audio = np.zeros((len(self.batch), self.channels, w + 2 * m), dtype=np.int16)
        for i, (ev, _, _) in enumerate(self.batch):
            # Frames before 0, in gaps or not yet seen are zeros.
            self.ring.cut(ev.start - m, ev.stop + m, out=audio[i])
        features = boombox_rs.log_mel_batch(np.ascontiguousarray(audio[:, :, m : m + w]), self.features)
        rgb = np.stack([b[1] for b in self.batch])
        depth = np.stack([b[2] for b in self.batch])
        for name, array in (("features", features), ("audio", audio), ("rgb", rgb), ("depth", depth)):
            self._files[name].write(np.ascontiguousarray(array).data)
        self.batch.clear()

    def _trim(self) -> None:
        """Forgets audio and frames no pending or future event can need."""
        earliest = self.seen - self.latency - self.window
        cut_from = min([earliest] + [ev.start for ev in self.pending] + [ev.start for ev, _, _ in self.batch])
        self.ring.trim(cut_from - self.margin)
        onset_from = min([earliest] + [ev.onset for ev in self.pending])
        t_from = self.frame_to_ns(max(onset_from, 0)) - self.pair_ns
        while self.rgb and self.rgb[0][0] < t_from:
            self.rgb.popleft()
        while self.depth and self.depth[0][0] < t_from - self.pair_ns:
            self.depth.popleft()
