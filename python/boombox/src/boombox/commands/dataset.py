"""``boombox dataset``: build (or find in the cache) a training set from session MCAPs.

    boombox dataset SESSION.mcap ... --out CACHE_DIR [--frames-bag BAG | --frames-dir DIR ...] [--box-config BOX.toml]
    boombox dataset --simulate N_SESSIONS --seed S --drops D --out CACHE_DIR

Prints where the set is, its counts and its exclusions. Sessions without truth (recordings) are labelled
from their camera frames: each drop's shape and pose read from its own label frame.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

log = logging.getLogger("boombox.dataset")


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def _seed(text: str) -> int:
    value = int(text)
    if not 0 <= value < 2**64:
        raise argparse.ArgumentTypeError(f"expected a seed in 0 .. 2**64 - 1, got {value}")
    return value


def add_parser(subparsers: Any) -> None:
    """Adds the ``dataset`` subcommand."""
    p = subparsers.add_parser(
        "dataset",
        help="build a data set from session MCAPs (or simulate sessions first)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("inputs", nargs="*", type=Path, help="session MCAPs (simulated, or recorded audio)")
    p.add_argument("--out", required=True, type=Path, help="cache folder; the data set is a folder inside it")
    frames = p.add_mutually_exclusive_group()
    frames.add_argument(
        "--frames-bag",
        action="append",
        type=Path,
        default=None,
        metavar="BAG",
        help="camera frames of a recording as a ROS 2 bag (MCAP, sensor_msgs/msg/Image); one per input, in order",
    )
    frames.add_argument(
        "--frames-dir",
        action="append",
        type=Path,
        default=None,
        metavar="DIR",
        help="camera frames of a recording as DIR/rgb/<ns>.png and DIR/depth/<ns>.png; one per input, in order",
    )
    p.add_argument("--rgb-topic", default=None, help="the bag's RGB image topic (default: by encoding)")
    p.add_argument("--depth-topic", default=None, help="the bag's depth image topic (default: by encoding)")
    p.add_argument("--feature-config", type=Path, default=None, metavar="TOML", help="FeatureConfig TOML")
    p.add_argument("--detector-config", type=Path, default=None, metavar="TOML", help="DetectorConfig TOML")
    p.add_argument(
        "--box-config",
        type=Path,
        default=None,
        metavar="TOML",
        help="the box of recorded sessions (camera, geometry, blocks, empty bin): a box description TOML "
        "(what boomboxd --box reads, calibrate writes) or the simulator's BoxConfig (simulated sessions carry theirs)",
    )
    p.add_argument("--workers", type=_positive, default=None, help="sessions built at once (default: cores)")
    p.add_argument(
        "--simulate",
        type=_positive,
        default=None,
        metavar="N_SESSIONS",
        help="first simulate N sessions (the days of box --seed) into OUT/sim/box_<seed>_<drops>",
    )
    p.add_argument("--seed", type=_seed, default=0, help="with --simulate: the box (default 0)")
    p.add_argument("--drops", type=_positive, default=None, help="with --simulate: drops per session (default 315)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def simulator_digest() -> str:
    """A hex sha256 of what the simulator makes now: the default box config and one standalone drop
    of each shape (audio and truth). It changes whenever the simulator's output does, also when
    the package version does not, so sessions simulated by an older simulator are not reused."""
    import hashlib

    import boombox_rs

    h = hashlib.sha256(boombox_rs.BoxConfig().to_toml().encode())
    for shape in ("cube", "small_cuboid", "large_cuboid"):
        d = boombox_rs.simulate_drop(0, shape)
        h.update(d["audio"].tobytes())
        h.update(repr((d["position"].tolist(), d["rotation"].tolist(), d["impacts"]["impulse"].tolist())).encode())
    return h.hexdigest()


def _simulate(args: argparse.Namespace) -> list[Path]:
    """Simulates the sessions once (a folder per box, seed and drops; reused when complete and made
    by the same simulator, [simulator_digest])."""
    import boombox_rs

    folder = args.out / "sim" / f"box_{args.seed}_{args.drops if args.drops is not None else 'default'}"
    marker = folder / "simulated.json"
    want = {
        "seed": args.seed,
        "sessions": args.simulate,
        "drops": args.drops,
        "boombox_rs": boombox_rs.__version__,
        "simulator": simulator_digest(),
    }
    if marker.is_file():
        try:
            done = json.loads(marker.read_text())
        except ValueError:
            done = None
        if done is not None and done.get("want") == want:
            paths = [Path(s) for s in done["paths"]]
            if all(p.is_file() for p in paths):
                log.info("sessions already simulated in %s", folder)
                return paths
    folder.mkdir(parents=True, exist_ok=True)
    summaries = boombox_rs.simulate_dataset(
        folder, seed=args.seed, sessions=args.simulate, drops=args.drops, progress=not args.quiet
    )
    paths = [Path(s["path"]) for s in summaries]
    marker.write_text(json.dumps({"want": want, "paths": [str(p) for p in paths]}))
    return paths


def run(args: argparse.Namespace) -> int:
    """Runs ``boombox dataset``; its exit status."""
    import boombox_rs
    from boombox.data import REASONS, BoomboxData, Recording, build_dataset

    inputs: list[Any] = list(args.inputs)
    if args.simulate is not None:
        if inputs or args.frames_bag or args.frames_dir:
            raise ValueError("--simulate builds from the sessions it simulates: expected no INPUTS or frames")
        inputs = list(_simulate(args))
    elif not inputs:
        raise ValueError("expected session MCAPs as INPUTS, or --simulate N_SESSIONS")
    elif args.simulate is None and args.drops is not None:
        raise ValueError("--drops goes with --simulate")
    frames = args.frames_bag or args.frames_dir
    if frames:
        if len(frames) != len(inputs):
            raise ValueError(f"expected one --frames-bag/--frames-dir per input ({len(inputs)}), got {len(frames)}")
        key = "frames_bag" if args.frames_bag else "frames_dir"
        inputs = [
            Recording(audio=a, rgb_topic=args.rgb_topic, depth_topic=args.depth_topic, **{key: f})
            for a, f in zip(inputs, frames, strict=True)
        ]

    def read(path: Path | None) -> str | None:
        return path.read_text() if path is not None else None

    feature_toml, detector_toml = read(args.feature_config), read(args.detector_config)
    root = build_dataset(
        inputs,
        args.out,
        feature_config=boombox_rs.FeatureConfig.from_toml(feature_toml) if feature_toml is not None else None,
        detector_config=boombox_rs.DetectorConfig.from_toml(detector_toml) if detector_toml is not None else None,
        box_config=args.box_config,
        workers=args.workers,
        progress=not args.quiet,
    )
    data = BoomboxData(root)
    c = data.manifest["counts"]
    print(f"data set: {root}")
    print(
        f"  {c['samples']} samples from {c['drops']} drops in {c['sessions']} sessions "
        f"({c['unmatched_events']} events matched no drop)"
    )
    excluded = ", ".join(f"{c[r]} {r}" for r in REASONS)
    print(f"  excluded: {sum(c[r] for r in REASONS)} ({excluded})")
    from_camera = sum(1 for i in data.manifest["inputs"] if i.get("labels_from") == "camera")
    if from_camera:
        print(f"  labels: from the camera's label frames in {from_camera} of {c['sessions']} sessions (no truth)")
    shapes: dict[str, int] = {}
    for s in data.samples:
        shapes[str(s["shape"])] = shapes.get(str(s["shape"]), 0) + 1
    print("  shapes: " + ", ".join(f"{n} {shape}" for shape, n in sorted(shapes.items())))
    print(f"  key {data.manifest['key']}")
    sys.stdout.flush()
    return 0
