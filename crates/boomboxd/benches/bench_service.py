"""Benchmark (not a test) of the service: boomboxd's tract runtime against onnxruntime on the same
bundles and the same features, one thread each; the pipeline's latency from a window closing to its
prediction; the CPU of idle listening (a real-time-paced source of hum and noise, no drops); and a
soak of 10,000 events (a simulated day played again and again) with the growth of resident memory.
Prints a table and the ratios.

The bundles are the paper's networks with untrained weights (the time does not depend on the
weights) and the bundle metadata of the default features, camera and box
(``boombox.export.export_untrained``), or the bundles in ``--model``.

    .venv/bin/python crates/boomboxd/benches/bench_service.py [--model models] [--iterations 200]
        [--idle-seconds 30] [--soak-events 10000]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import soundfile  # noqa: E402

import boombox_rs  # noqa: E402
from boombox.export import export_untrained  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
BOOMBOXD = ROOT / "target/release/boomboxd"
TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a running process, s."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def rss_mb(pid: int) -> float:
    """Resident memory of a running process, MB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS in /proc/{pid}/status")


def idle_cpu(model: Path, seconds: float, tmp: Path) -> dict:
    """CPU share of one core while listening, paced at real time, to a box where nothing falls:
    mains hum (50 Hz and harmonics to 1 kHz, -50 dBFS) and noise (-70 dBFS). Measured over the
    run after the model has loaded."""
    config = boombox_rs.FeatureConfig()
    rate = config.sample_rate
    t = np.arange(int((seconds + 6) * rate)) / rate
    rng = np.random.default_rng(0)
    hum = sum(10 ** (-50 / 20) / k * np.sin(2 * np.pi * 50 * k * t + k) for k in range(1, 21))
    audio = np.stack([hum + 10 ** (-70 / 20) * rng.standard_normal(t.size) for _ in range(config.channels)], 1)
    wav = tmp / "idle.wav"
    soundfile.write(wav, (audio * 32767).astype(np.int16), rate, subtype="PCM_16")
    process = subprocess.Popen(
        [str(BOOMBOXD), "run", "--source", f"wav:{wav}", "--realtime", "--model", str(model)],
        stdout=subprocess.PIPE,
        env=os.environ | {"RUST_LOG": "warn"},
    )
    time.sleep(4.0)
    c0, w0 = cpu_seconds(process.pid), time.perf_counter()
    time.sleep(seconds)
    c1, w1 = cpu_seconds(process.pid), time.perf_counter()
    process.kill()
    out, _ = process.communicate()
    return {"cpu_percent": 100 * (c1 - c0) / (w1 - w0), "seconds": w1 - w0, "events": len(out.splitlines())}


def soak(model: Path, events: int) -> dict:
    """Resident memory over `events` events: a simulated day of 50 drops played back to back."""
    drops = 50
    process = subprocess.Popen(
        [
            str(BOOMBOXD),
            "run",
            "--source",
            "sim:0:1",
            "--drops",
            str(drops),
            "--repeat",
            str(math.ceil(events / drops) + 2),
            "--model",
            str(model),
        ],
        stdout=subprocess.PIPE,
        text=True,
        env=os.environ | {"RUST_LOG": "warn"},
    )
    assert process.stdout is not None
    started = time.perf_counter()
    warm = None
    latencies = []
    count = 0
    for line in process.stdout:
        count += 1
        latencies.append(json.loads(line)["latency"]["total_ms"])
        if count == 500:
            warm = rss_mb(process.pid)
        if count % 1000 == 0:
            print(f"  soak: {count} events, {rss_mb(process.pid):.1f} MB resident", flush=True)
        if count >= events:
            break
    end = rss_mb(process.pid)
    process.kill()
    process.wait()
    if warm is None:
        raise RuntimeError(f"the soak gave only {count} events")
    latencies.sort()
    return {
        "events": count,
        "rss_after_500_mb": warm,
        "rss_end_mb": end,
        "growth_mb": end - warm,
        "seconds": time.perf_counter() - started,
        "latency_median_ms": latencies[len(latencies) // 2],
        "latency_p99_ms": latencies[int(0.99 * (len(latencies) - 1))],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", type=Path, default=None, help="bundle directory (default: untrained bundles)")
    p.add_argument("--iterations", type=int, default=200)
    p.add_argument("--drops", type=int, default=20, help="simulated drops for the pipeline latency")
    p.add_argument("--idle-seconds", type=float, default=30.0, help="length of the idle-listening run (0: skip)")
    p.add_argument("--soak-events", type=int, default=10_000, help="events of the soak (0: skip)")
    args = p.parse_args()
    import onnxruntime as ort

    subprocess.run(["cargo", "build", "--release", "-q", "-p", "boomboxd"], cwd=ROOT, check=True)
    with tempfile.TemporaryDirectory() as tmp:
        model = args.model
        if model is None:
            model = Path(tmp) / "models"
            export_untrained(model)
        features_path = Path(tmp) / "features.bin"
        done = subprocess.run(
            [
                str(BOOMBOXD),
                "bench",
                "--model",
                str(model),
                "--iterations",
                str(args.iterations),
                "--drops",
                str(args.drops),
                "--features-out",
                str(features_path),
            ],
            capture_output=True,
            text=True,
            check=True,
            env=os.environ | {"RUST_LOG": "warn"},
        )
        tract = json.loads(done.stdout)
        config = boombox_rs.FeatureConfig()
        x = np.fromfile(features_path, dtype="<f4").reshape(1, config.channels, config.n_mels, config.frames)
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        ort_ms = {}
        for target in ("rgb", "depth"):
            session = ort.InferenceSession(
                str(model / f"boombox_{target}.onnx"), options, providers=["CPUExecutionProvider"]
            )
            for _ in range(3):
                session.run(["image"], {"features": x})
            times = []
            for _ in range(args.iterations):
                t = time.perf_counter()
                session.run(["image"], {"features": x})
                times.append((time.perf_counter() - t) * 1e3)
            ort_ms[target] = statistics.median(times)
        idle = idle_cpu(model, args.idle_seconds, Path(tmp)) if args.idle_seconds > 0 else None
        soaked = soak(model, args.soak_events) if args.soak_events > 0 else None
    pred = tract["predict"]
    print(
        f"model: {'untrained bundles (default metadata)' if args.model is None else args.model}; "
        f"{args.iterations} predictions, one thread each"
    )
    print(f"{'':24}{'tract median ms':>16}{'p99 ms':>9}{'onnxruntime ms':>16}{'tract / ort':>13}")
    for target in ("rgb", "depth"):
        t = pred[target]
        print(
            f"{target + ' network':24}{t['median_ms']:16.2f}{t['p99_ms']:9.2f}{ort_ms[target]:16.2f}"
            f"{t['median_ms'] / ort_ms[target]:13.2f}"
        )
    total = pred["total"]
    print(
        f"{'predict (rgb+depth+pose)':24}{total['median_ms']:16.2f}{total['p99_ms']:9.2f}"
        f"{ort_ms['rgb'] + ort_ms['depth']:16.2f}{total['median_ms'] / (ort_ms['rgb'] + ort_ms['depth']):13.2f}"
    )
    lat = tract["pipeline_latency"]
    print(
        f"pipeline latency, window closed -> prediction, {lat['n']} simulated drops: "
        f"median {lat['median_ms']:.2f} ms, p99 {lat['p99_ms']:.2f} ms"
    )
    if idle is not None:
        print(
            f"idle listening (real-time WAV of hum and noise, model loaded): {idle['cpu_percent']:.2f} % of a core "
            f"over {idle['seconds']:.0f} s, {idle['events']} events"
        )
    if soaked is not None:
        print(
            f"soak: {soaked['events']} events in {soaked['seconds']:.0f} s; resident memory "
            f"{soaked['rss_after_500_mb']:.1f} MB after 500 events, {soaked['rss_end_mb']:.1f} MB at the end "
            f"(growth {soaked['growth_mb']:+.1f} MB); latency median {soaked['latency_median_ms']:.2f} ms, "
            f"p99 {soaked['latency_p99_ms']:.2f} ms"
        )


if __name__ == "__main__":
    main()
