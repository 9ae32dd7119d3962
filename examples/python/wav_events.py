"""Read a multi-channel WAV, find its drops, and write each event's log-mel features.

    python examples/python/wav_events.py recording.wav out/ [features.toml]

Writes ``event_NNN.npy`` ([channels, n_mels, frames] float32) to the output folder and one JSON
line per event to stdout — the same output as the Rust example ``wav_events``, from the same code.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import soundfile

import boombox_rs


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        print(f"usage: {argv[0]} INPUT.wav OUT_DIR [FEATURES.toml]", file=sys.stderr)
        return 2
    out_dir = Path(argv[2])
    out_dir.mkdir(parents=True, exist_ok=True)
    config = boombox_rs.FeatureConfig.from_toml(Path(argv[3]).read_text()) if len(argv) > 3 else None
    config = config or boombox_rs.FeatureConfig()

    frames, rate = soundfile.read(argv[1], dtype="float32", always_2d=True)
    audio = np.ascontiguousarray(frames.T)  # [channels, samples]
    if rate != config.sample_rate:
        audio = boombox_rs.resample(audio, rate, config.sample_rate)

    for index, event in enumerate(boombox_rs.detect_events(audio, config.sample_rate, config)):
        name = None
        if event.stop <= audio.shape[1]:
            name = f"event_{index:03d}.npy"
            np.save(out_dir / name, boombox_rs.log_mel(audio[:, event.start : event.stop], config))
        record = {
            "index": index,
            "onset": event.onset,
            "onset_s": event.onset / config.sample_rate,
            "start": event.start,
            "channel_onsets": event.channel_onsets,
            "peak_dbfs": event.peak_dbfs,
            "clipped": event.clipped,
            "overlapping": event.overlapping,
            "truncated": event.truncated,
            "features": name,
        }
        print(json.dumps(record))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
