"""Read a boomboxd MCAP log and plot one event: its four channels, its log-mel features, and the
predicted RGB and depth images when the log has them.

    python examples/python/read_log.py run.mcap event.png [EVENT_INDEX]

Needs the `mcap`, `mcap-protobuf-support`, `numpy` and `matplotlib` packages.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def read_log(path: Path) -> dict[str, list]:
    """Every message by topic, in log order: protobuf ones (Foxglove schemas) decoded, JSON ones parsed."""
    by_topic: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        encodings = {c.topic: c.message_encoding for c in summary.channels.values()} if summary else {}
        protobuf = [t for t, e in encodings.items() if e == "protobuf"]
        for _, channel, _, decoded in reader.iter_decoded_messages(topics=protobuf):
            by_topic.setdefault(channel.topic, []).append(decoded)
        for _, channel, message in reader.iter_messages(topics=[t for t in encodings if t not in protobuf]):
            by_topic.setdefault(channel.topic, []).append(json.loads(message.data))
    return by_topic


def audio_of(messages: list) -> tuple[np.ndarray, int]:
    """The /boombox/audio blocks as one [channels, frames] int16 array, and the rate."""
    blocks = [np.frombuffer(m.data, dtype="<i2").reshape(-1, m.number_of_channels) for m in messages]
    return np.concatenate(blocks).T, messages[0].sample_rate


def main(log: Path, out: Path, index: int = 0) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    topics = read_log(log)
    events = topics.get("/boombox/events", [])
    if not events:
        raise SystemExit(f"{log} holds no events")
    if not 0 <= index < len(events):
        raise SystemExit(f"event {index} asked for, {log} holds events 0 .. {len(events) - 1}")
    event = events[index]["event"]
    audio, rate = audio_of(topics["/boombox/audio"])
    window = audio[:, event["start"] : event["start"] + event["len"]]
    features = topics["/boombox/features"][index]
    mel = np.frombuffer(features.data, dtype="<f4").reshape(features.height, features.width)
    images = [(t, topics[t][index]) for t in ("/boombox/predicted/rgb", "/boombox/predicted/depth") if t in topics]

    fig, axes = plt.subplots(1, 2 + len(images), figsize=(5 * (2 + len(images)), 4))
    t = np.arange(window.shape[1]) / rate
    for c, channel in enumerate(window):
        axes[0].plot(t, channel / 32768.0 + c, lw=0.5, label=f"ch {c}")
    axes[0].set(title=f"event {index}: onset {event['onset'] / rate:.3f} s", xlabel="s", ylabel="channel (offset)")
    axes[1].imshow(mel, aspect="auto", origin="lower", cmap="magma")
    axes[1].set(title="log-mel features (4 channels stacked)", xlabel="frame", ylabel="mel band")
    for ax, (topic, image) in zip(axes[2:], images, strict=True):
        if image.encoding == "rgb8":
            ax.imshow(np.frombuffer(image.data, dtype=np.uint8).reshape(image.height, image.width, 3))
        else:
            ax.imshow(np.frombuffer(image.data, dtype="<f4").reshape(image.height, image.width), cmap="viridis")
        ax.set(title=topic)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    print(f"event {index} of {len(events)} plotted to {out}")


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4):
        raise SystemExit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) == 4 else 0)
