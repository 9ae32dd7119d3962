"""Benchmark (not a test) of the service's model: boomboxd's tract runtime against onnxruntime on the
same bundles and the same features, one thread each, and the pipeline's latency from a window closing
to its prediction. Prints a table and the ratios.

The bundles are the paper's networks with untrained weights (the time does not depend on the
weights) and the bundle metadata of the default features, camera and box
(``boombox.export.export_untrained``), or the bundles in ``--model``.

    .venv/bin/python crates/boomboxd/benches/bench_service.py [--model models] [--iterations 200]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import boombox_rs  # noqa: E402
from boombox.export import export_untrained  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", type=Path, default=None, help="bundle directory (default: untrained bundles)")
    p.add_argument("--iterations", type=int, default=200)
    p.add_argument("--drops", type=int, default=20, help="simulated drops for the pipeline latency")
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
                str(ROOT / "target/release/boomboxd"),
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


if __name__ == "__main__":
    main()
