"""The shipped model on a day no data set holds, as a deployed box meets it: a simulated session of box
``--seed``'s day ``--day`` replayed through ``boomboxd replay --model MODELS``, its JSON lines scored
(the service scores each drop against its true pose: IoU of the drawn mask against the true block's
mask, the paper's localization, centre and yaw error), beside a block guessed at the bin's centre scored
the same way (the mean of the box's blocks' lying footprints at the centre, yaw 0, against the same
true masks). The features the service logged are run through onnxruntime on the same bundle and decoded
by ``boombox_rs.decode_pose``: the largest distance to the service's pose is printed (issue 18 asks for
at most 1e-4 m). A benchmark, not a test.

    .venv/bin/python python/boombox/benches/heldout_day.py [--models models] [--day 45] [--drops 315]
        [--json out/heldout/day45.json]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import boombox_rs

ROOT = Path(__file__).resolve().parents[3]
#: What issue 18 asks of the shipped model on a held-out day.
TARGETS = {"localization": 0.85, "centre_error_cm_median": 1.7, "iou": 0.30, "iou_over_centre": 3.0}


def centre_guess_ious(session: Path, box: boombox_rs.BoxDescription, drop_ids: list[int]) -> list[float]:
    """IoU of the centre-of-bin block against each drop's true mask (clean renders through the box's camera)."""
    truth = {t["drop_id"]: t for t in boombox_rs.read_session(session)["truth"]}
    sizes = [box.blocks[s] for s in ("cube", "small_cuboid", "large_cuboid")]
    length = float(np.mean([max(s[0], s[1]) for s in sizes]))
    width = float(np.mean([min(s[0], s[1]) for s in sizes]))
    camera, geometry = box.camera, box.geometry
    guess = boombox_rs.render(
        [0.0, 0.0, 0.0125],
        [1.0, 0.0, 0.0, 0.0],
        size=[length, width, 0.025],
        noise=False,
        camera=camera,
        geometry=geometry,
    )["mask"]
    out = []
    for d in drop_ids:
        t = truth[d]
        true = boombox_rs.render(
            t["position"],
            t["rotation"],
            size=box.blocks[t["shape"]],
            noise=False,
            camera=camera,
            geometry=geometry,
        )["mask"]
        out.append(float(boombox_rs.iou(guess, true)))
    return out


def python_side_gap_m(log: Path, models: Path, box: boombox_rs.BoxDescription, lines: list[dict]) -> float:
    """The largest distance (m) between the centre each JSON line reports and the one onnxruntime and
    ``boombox_rs.decode_pose`` give on the features the service logged for that event."""
    import onnxruntime as ort
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    net = ort.InferenceSession(str(models / "boombox_pose.onnx"), providers=["CPUExecutionProvider"])
    shape = tuple(net.get_inputs()[0].shape[1:])
    with open(log, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        features = [
            np.frombuffer(m.data, dtype="<f4").reshape(shape)
            for _, _, _, m in reader.iter_decoded_messages(topics=["/boombox/features"])
        ]
    if len(features) != len(lines):
        raise SystemExit(f"the log holds {len(features)} feature windows, expected one per event ({len(lines)})")
    gap = 0.0
    for x, line in zip(features, lines, strict=True):
        (output,) = net.run(["pose"], {"features": x[None]})
        decoded = boombox_rs.decode_pose(output[0], box=box)
        p = line["predicted"]
        gap = max(gap, math.hypot(p["x"] - decoded["x"], p["y"] - decoded["y"]))
    return gap


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--models", type=Path, default=ROOT / "models", help="the bundle directory (default models/)")
    p.add_argument("--seed", type=int, default=0, help="the box (default 0)")
    p.add_argument(
        "--day", type=int, default=45, help="the day (session id; default 45: make models simulates days 0-39)"
    )
    p.add_argument("--drops", type=int, default=315, help="drops in the day (default 315)")
    p.add_argument("--cache", type=Path, default=ROOT / "out" / "heldout", help="where the session is kept")
    p.add_argument("--boomboxd", type=Path, default=ROOT / "target" / "release" / "boomboxd")
    p.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = p.parse_args()
    if not args.boomboxd.exists():
        p.error(f"{args.boomboxd} does not exist: cargo build --release -p boomboxd")
    args.cache.mkdir(parents=True, exist_ok=True)
    session = args.cache / f"box{args.seed}_day{args.day}_{args.drops}.mcap"
    t0 = time.perf_counter()
    if not session.exists():
        staged = session.with_suffix(".partial.mcap")
        boombox_rs.simulate_session(staged, seed=args.seed, session_id=args.day, drops=args.drops)
        staged.replace(session)
    simulated = time.perf_counter() - t0
    log = args.cache / f"box{args.seed}_day{args.day}_replay.mcap"
    done = subprocess.run(
        [str(args.boomboxd), "replay", str(session), "--model", str(args.models), "--log", str(log)],
        capture_output=True,
        text=True,
        env={"RUST_LOG": "warn", "PATH": "/usr/bin:/bin"},
    )
    if done.returncode != 0:
        print(done.stderr, file=sys.stderr)
        return 1
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    scored = [x for x in lines if x.get("truth") is not None and x["truth"].get("iou") is not None]
    import onnx

    model = onnx.load(str(args.models / "boombox_pose.onnx"))
    entry = next(p.value for p in model.metadata_props if p.key == boombox_rs.BUNDLE_METADATA_KEY)
    meta = boombox_rs.read_bundle_metadata(entry)
    box = boombox_rs.BoxDescription.from_dict(meta["box"])
    centre = centre_guess_ious(session, box, [x["truth"]["drop_id"] for x in scored])
    errors = [x["truth"]["centre_error_cm"] for x in scored if x["truth"]["centre_error_cm"] is not None]
    yaws = [x["truth"]["yaw_error_deg"] for x in scored if x["truth"]["yaw_error_deg"] is not None]
    shapes = [x["predicted"] is not None and x["predicted"]["shape"] == x["truth"]["shape"] for x in scored]
    latency = [x["latency"]["total_ms"] for x in lines]
    result = {
        "session": str(session),
        "events": len(lines),
        "scored": len(scored),
        "localization": float(np.mean([bool(x["truth"]["localized"]) for x in scored])),
        "centre_error_cm_median": float(np.median(errors)),
        "iou": float(np.mean([x["truth"]["iou"] for x in scored])),
        "centre_of_bin_iou": float(np.mean(centre)),
        "yaw_error_deg_median": float(np.median(yaws)),
        "shape_accuracy": float(np.mean(shapes)),
        "latency_ms_median": float(np.median(latency)),
        "simulate_s": simulated,
        "replay_s": time.perf_counter() - t0 - simulated,
    }
    result["iou_over_centre"] = result["iou"] / result["centre_of_bin_iou"]
    result["python_side_gap_m"] = python_side_gap_m(log, args.models, box, lines)
    print(f"box {args.seed}, day {args.day}: {result['events']} events, {result['scored']} scored against the truth")
    print(f"{'measure':<26} {'model':>8} {'target':>8}")
    for key, label, better in (
        ("localization", "localization", max),
        ("centre_error_cm_median", "centre error cm (median)", min),
        ("iou", "IoU (mean)", max),
        ("iou_over_centre", "IoU / centre-of-bin IoU", max),
    ):
        target = TARGETS[key]
        ok = result[key] >= target if better is max else result[key] <= target
        print(f"{label:<26} {result[key]:>8.3f} {target:>8.2f}  {'met' if ok else 'MISSED'}")
    print(
        f"centre-of-bin IoU {result['centre_of_bin_iou']:.3f}; yaw error {result['yaw_error_deg_median']:.1f} deg "
        f"(median); shape accuracy {result['shape_accuracy']:.3f}; latency {result['latency_ms_median']:.1f} ms "
        f"(median); simulated in {result['simulate_s']:.0f} s, replayed in {result['replay_s']:.0f} s"
    )
    gap = result["python_side_gap_m"]
    print(f"onnxruntime + boombox_rs.decode_pose on the logged features: at most {gap:.1e} m from the service's pose")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0 if math.isfinite(result["iou"]) and gap <= 1e-4 else 1


if __name__ == "__main__":
    raise SystemExit(main())
