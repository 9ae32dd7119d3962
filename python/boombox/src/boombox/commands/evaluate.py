"""``boombox evaluate``: score trained networks and the baselines on a run's test set."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Adds ``evaluate`` and its options."""
    p = subparsers.add_parser(
        "evaluate",
        help="score networks and baselines on a run's test set",
        description="The pose runs as one ensemble (their poses drawn by the service's code) and each of the "
        "paper's runs (masks from the predicted images), scored per sample by boombox_rs.evaluate (IoU, "
        "localization, centre and yaw error, shape), beside the baselines (centre of bin, average box, a random "
        "training image, nearest neighbour, TDoA, mean images); a table per shape and overall, and optionally "
        "JSON and the pose network's reliability figure.",
    )
    p.add_argument(
        "--run", type=Path, nargs="+", required=True, help="run directories (from `boombox train`) on one split"
    )
    p.add_argument("--depth-run", type=Path, default=None, help="a second run (the depth network) on the same split")
    p.add_argument("--data", type=Path, required=True, help="the data set the runs were trained on")
    p.add_argument("--split", choices=("test", "val", "train"), default="test", help="which split (default test)")
    p.add_argument("--json", type=Path, default=None, help="write the results (summaries and per-sample metrics) here")
    p.add_argument("--no-baselines", action="store_true", help="skip the baselines")
    p.add_argument(
        "--views", type=int, choices=(1, 2, 4), default=2, help="pose runs: views of the box, as for export (default 2)"
    )
    p.add_argument("--plot", type=Path, default=None, help="write the pose network's reliability figure (PNG) here")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Evaluates and prints the table."""
    from boombox.evaluate import evaluate_runs, format_table, to_json
    from boombox.pose_eval import format_uncertainty

    runs = list(args.run) + ([args.depth_run] if args.depth_run else [])
    result = evaluate_runs(
        runs,
        args.data,
        split=args.split,
        baselines=not args.no_baselines,
        progress=not args.no_progress,
        views=args.views,
    )
    rule, labels = result["mask_rule"], result["label_mask_rule"]
    print(
        f"{result['split']} split: {result['samples']} samples; network masks: colour distance > "
        f"{rule['rgb_threshold']:.1f}, height > {rule['depth_threshold_mm']:.1f} mm (the labels' midpoints "
        f"{labels['rgb_threshold']:.1f} and {labels['depth_threshold_mm']:.1f} mm give on the label images IoU rgb "
        f"{result['label_mask_iou']['rgb']:.3f}, depth {result['label_mask_iou']['depth']:.3f})"
    )
    print(format_table(result["results"]))
    pose = next((name for name in result["records"] if name.startswith("pose network")), None)
    if pose is not None:
        print(format_uncertainty(result["uncertainty"]))
    if args.plot is not None:
        if pose is None:
            raise ValueError("--plot draws the pose network's reliability: give a pose run")
        from boombox.pose_eval import plot_reliability

        data = result["data"]
        title = f"{pose}, {result['split']} split ({result['samples']} drops), data {data['data_fingerprint'][:16]}"
        print(f"wrote {plot_reliability(result['records'][pose], args.plot, title=title)}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(to_json(result))
        print(f"wrote {args.json}")
    return 0
