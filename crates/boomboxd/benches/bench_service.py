"""Benchmark (not a test) of the service on one core: the acceptance number of the product — a window
closed to its pose published, median, at most 5 ms — with the pose bundle; the pose network in
boomboxd's tract against onnxruntime on the same bundle and the same features, one thread each, and the
decoding and drawing of the images (``post``); the CPU of idle listening (a real-time-paced source of hum
and noise, no drops) and a soak of 10,000 events (a simulated day played again and again) with the growth
of resident memory, both with the pose bundle; then the same timings for the paper's RGB and depth
bundles (``--no-paper`` skips them). Prints a table and the ratios.

boomboxd runs under ``taskset -c CORE``, and onnxruntime with one intra-op and one inter-op thread in this
process pinned to the same core while it is timed.

The bundles have untrained weights (the time does not depend on the weights) and the bundle metadata of
the default features, detector and box (``boombox.export.export_untrained``), or are those in ``--model``
(a pose bundle; its paper bundles too where it has them) and ``--paper-model``.

    .venv/bin/python crates/boomboxd/benches/bench_service.py [--model models] [--iterations 200]
        [--idle-seconds 30] [--soak-events 10000] [--core 0] [--no-paper] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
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
#: The product's acceptance target: a window closed to its pose published, median on one core, ms.
TARGET_MS = 5.0
POSE_FILE = "boombox_pose.onnx"
PAPER_FILES = ("boombox_rgb.onnx", "boombox_depth.onnx")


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


def boomboxd(core: int, *args: str) -> list[str]:
    """The command line of boomboxd pinned to `core`."""
    return ["taskset", "-c", str(core), str(BOOMBOXD), *args]


def percentiles(values: list[float]) -> dict:
    """Median and 99th percentile (nearest rank, as boomboxd's bench reports them), ms."""
    v = sorted(values)
    at = lambda q: v[round((len(v) - 1) * q)]  # noqa: E731
    return {"median_ms": at(0.5), "p99_ms": at(0.99), "n": len(v)}


def tract_bench(model: Path, arch: str, args: argparse.Namespace, tmp: Path) -> tuple[dict, np.ndarray]:
    """``boomboxd bench`` on one core: the networks, the post-processing and the pipeline's latency;
    and the fixed features it ran on, [1, C, n_mels, frames]."""
    features_path = tmp / f"features_{arch}.bin"
    done = subprocess.run(
        boomboxd(
            args.core,
            "bench",
            "--model",
            str(model),
            "--arch",
            arch,
            "--iterations",
            str(args.iterations),
            "--drops",
            str(args.drops),
            "--features-out",
            str(features_path),
        ),
        capture_output=True,
        text=True,
        env=os.environ | {"RUST_LOG": "warn"},
    )
    if done.returncode != 0:
        raise RuntimeError(f"boomboxd bench --model {model} --arch {arch} failed:\n{done.stderr}")
    config = boombox_rs.FeatureConfig()
    x = np.fromfile(features_path, dtype="<f4").reshape(1, config.channels, config.n_mels, config.frames)
    return json.loads(done.stdout), x


def ort_time(path: Path, x: np.ndarray, iterations: int, core: int) -> dict:
    """onnxruntime on the network at `path`, one thread, pinned to `core`: median and p99 ms of a run
    on `x` (after three warm-up runs)."""
    import onnxruntime as ort

    affinity = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {core})  # the session's threads are created pinned too
    try:
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        output = session.get_outputs()[0].name
        for _ in range(3):
            session.run([output], {"features": x})
        times = []
        for _ in range(iterations):
            t = time.perf_counter()
            session.run([output], {"features": x})
            times.append((time.perf_counter() - t) * 1e3)
    finally:
        os.sched_setaffinity(0, affinity)
    return percentiles(times)


def idle_cpu(model: Path, seconds: float, core: int, tmp: Path) -> dict:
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
        boomboxd(core, "run", "--source", f"wav:{wav}", "--realtime", "--model", str(model)),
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


def soak(model: Path, events: int, core: int) -> dict:
    """Resident memory over `events` events: a simulated day of 50 drops played back to back."""
    drops = 50
    repeat = math.ceil(events / drops) + 2
    command = boomboxd(
        core, "run", "--source", "sim:0:1", "--drops", str(drops), "--repeat", str(repeat), "--model", str(model)
    )
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, env=os.environ | {"RUST_LOG": "warn"})
    assert process.stdout is not None
    started = time.perf_counter()
    warm = None
    latencies = []
    count = 0
    for line in process.stdout:
        count += 1
        latencies.append(json.loads(line)["latency"]["total_ms"])
        if count == min(500, events // 2):
            warm = rss_mb(process.pid)
        if count % 1000 == 0:
            print(f"  soak: {count} events, {rss_mb(process.pid):.1f} MB resident", flush=True)
        if count >= events:
            break
    end = rss_mb(process.pid)
    process.kill()
    process.wait()
    if warm is None:
        raise RuntimeError(f"the soak gave only {count} of the {events} events asked for")
    return {
        "events": count,
        "warm_after": min(500, events // 2),
        "rss_warm_mb": warm,
        "rss_end_mb": end,
        "growth_mb": end - warm,
        "seconds": time.perf_counter() - started,
        "latency": percentiles(latencies),
    }


def pose_section(model: Path, args: argparse.Namespace, tmp: Path) -> dict:
    """The pose bundle: tract and onnxruntime on the same features, post-processing, the pipeline."""
    tract, x = tract_bench(model, "pose", args, tmp)
    return {"tract": tract, "ort": ort_time(model / POSE_FILE, x, args.iterations, args.core)}


def paper_section(model: Path, args: argparse.Namespace, tmp: Path) -> dict:
    """The paper's image bundles, as `pose_section`."""
    tract, x = tract_bench(model, "paper", args, tmp)
    ort = {
        name.removeprefix("boombox_").removesuffix(".onnx"): ort_time(model / name, x, args.iterations, args.core)
        for name in PAPER_FILES
        if (model / name).exists()
    }
    return {"tract": tract, "ort": ort}


def ms(v: dict | None) -> str:
    """A median and p99 as table cells."""
    return f"{'-':>10}{'-':>9}" if v is None else f"{v['median_ms']:10.2f}{v['p99_ms']:9.2f}"


def print_pose(pose: dict, label: str, args: argparse.Namespace) -> None:
    t, ort = pose["tract"], pose["ort"]
    lat, predict = t["pipeline_latency"], t["predict"]
    verdict = "met" if lat["median_ms"] <= TARGET_MS else "MISSED"
    print(f"\npose bundle: {label}; {args.iterations} predictions on one event's features, {args.drops} drops")
    print(f"{'':46}{'median ms':>10}{'p99 ms':>9}   target")
    closed = f"window closed -> pose published ({lat['n']} events)"
    print(f"{closed:46}{ms(lat)}   <= {TARGET_MS:g} ms median: {verdict}")
    print(f"{'  pose network, tract':46}{ms(predict['pose'])}")
    print(f"{'  pose network, onnxruntime':46}{ms(ort)}")
    ratio = predict["pose"]["median_ms"] / ort["median_ms"]
    print(f"{'  tract / onnxruntime':46}{ratio:9.2f}x")
    print(f"{'  decode + render (post)':46}{ms(predict['post'])}")
    print(f"{'  predict (network + post)':46}{ms(predict['total'])}")


def print_paper(paper: dict, label: str, args: argparse.Namespace) -> None:
    t, ort = paper["tract"], paper["ort"]
    predict = t["predict"]
    print(f"\npaper bundles: {label}; {args.iterations} predictions, {args.drops} drops")
    print(f"{'':34}{'tract median ms':>16}{'p99 ms':>9}{'onnxruntime ms':>16}{'tract / ort':>13}")
    for target in ort:
        tr, o = predict[target], ort[target]
        print(
            f"{target + ' network':34}{tr['median_ms']:16.2f}{tr['p99_ms']:9.2f}{o['median_ms']:16.2f}"
            f"{tr['median_ms'] / o['median_ms']:13.2f}"
        )
    nets = sum(o["median_ms"] for o in ort.values())
    total = predict["total"]
    print(
        f"{'predict (' + '+'.join(ort) + '+post)':34}{total['median_ms']:16.2f}{total['p99_ms']:9.2f}"
        f"{nets:16.2f}{total['median_ms'] / nets:13.2f}"
    )
    print(f"{'  masks, pose and shape (post)':34}{predict['post']['median_ms']:16.2f}{predict['post']['p99_ms']:9.2f}")
    lat = t["pipeline_latency"]
    print(
        f"window closed -> prediction, {lat['n']} events: median {lat['median_ms']:.2f} ms, p99 {lat['p99_ms']:.2f} ms"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--model", type=Path, default=None, help=f"directory of a pose bundle ({POSE_FILE}; default: untrained)"
    )
    p.add_argument(
        "--paper-model",
        type=Path,
        default=None,
        help="directory of the paper's bundles (default: --model's where it has them, else untrained)",
    )
    p.add_argument("--no-paper", action="store_true", help="skip the paper's bundles")
    p.add_argument("--core", type=int, default=0, help="the core boomboxd and onnxruntime are pinned to")
    p.add_argument("--iterations", type=int, default=200)
    p.add_argument("--drops", type=int, default=20, help="simulated drops for the pipeline latency")
    p.add_argument("--idle-seconds", type=float, default=30.0, help="length of the idle-listening run (0: skip)")
    p.add_argument("--soak-events", type=int, default=10_000, help="events of the soak (0: skip)")
    p.add_argument("--json", type=Path, default=None, help="also write every number measured here")
    args = p.parse_args()
    if args.core not in os.sched_getaffinity(0):
        p.error(f"--core {args.core}: this process may run on cores {sorted(os.sched_getaffinity(0))}")
    for given, wanted in ((args.model, [POSE_FILE]), (args.paper_model, list(PAPER_FILES))):
        if given is not None and not any((given / name).exists() for name in wanted):
            p.error(f"{given} holds no {' nor '.join(wanted)}")

    subprocess.run(["cargo", "build", "--release", "-q", "-p", "boomboxd"], cwd=ROOT, check=True)
    results: dict = {"core": args.core, "iterations": args.iterations, "drops": args.drops}
    # Other work on the machine shares the pinned core: the load says how much the numbers carry of it.
    results["load_start"] = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        pose_model, pose_label = args.model, str(args.model)
        if pose_model is None:
            pose_model, pose_label = tmp / "pose", 'untrained (export_untrained(arch="pose"))'
            export_untrained(pose_model, arch="pose")
        results["pose"] = pose_section(pose_model, args, tmp)
        paper_model, paper_label = args.paper_model, str(args.paper_model)
        if paper_model is None and args.model is not None and any((args.model / n).exists() for n in PAPER_FILES):
            paper_model, paper_label = args.model, str(args.model)
        if not args.no_paper:
            if paper_model is None:
                paper_model, paper_label = tmp / "paper", 'untrained (export_untrained(arch="paper"))'
                export_untrained(paper_model, arch="paper")
            results["paper"] = paper_section(paper_model, args, tmp)
        if args.idle_seconds > 0:
            results["idle"] = idle_cpu(pose_model, args.idle_seconds, args.core, tmp)
        if args.soak_events > 0:
            results["soak"] = soak(pose_model, args.soak_events, args.core)

    results["load_end"] = os.getloadavg()[0]
    import onnxruntime as ort

    print(
        f"boomboxd (tract) under taskset -c {args.core}; onnxruntime {ort.__version__}, one intra-op thread, "
        f"pinned to core {args.core}; {os.cpu_count()} cores, load average (1 min) {results['load_start']:.2f} "
        f"at the start, {results['load_end']:.2f} at the end"
    )
    print_pose(results["pose"], pose_label, args)
    if "idle" in results:
        idle = results["idle"]
        print(
            f"idle listening (real-time WAV of hum and noise, pose bundle loaded): {idle['cpu_percent']:.2f} % of a "
            f"core over {idle['seconds']:.0f} s, {idle['events']} events"
        )
    if "soak" in results:
        s = results["soak"]
        print(
            f"soak (pose bundle): {s['events']} events in {s['seconds']:.0f} s; resident memory "
            f"{s['rss_warm_mb']:.1f} MB after {s['warm_after']} events, {s['rss_end_mb']:.1f} MB at the end "
            f"(growth {s['growth_mb']:+.1f} MB); window closed -> pose published median "
            f"{s['latency']['median_ms']:.2f} ms, p99 {s['latency']['p99_ms']:.2f} ms"
        )
    if "paper" in results:
        print_paper(results["paper"], paper_label, args)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
