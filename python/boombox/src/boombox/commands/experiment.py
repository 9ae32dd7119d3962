"""``boombox experiment``: the paper's protocol (seeds, splits, baselines, variants, ablations)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Adds ``experiment`` and its options."""
    p = subparsers.add_parser(
        "experiment",
        help="train and score the pose network over seeds and splits, with baselines, variants and ablations",
        description="Each seed trains the pose network on its own split, for the paper's random 80/10/10 split and a "
        "held-out day (seed k holds out the (k+1)-th last day); every run is scored with the baselines, and the scores "
        "summarised as mean ± SEM over the seeds into OUT/experiment.json. Variants are retrained the same way; the "
        "test-time ablations of each split run on every seed's network (mic swaps, channel shifts: mean ± SEM over "
        "them) and the first seed's (the t-SNE of the hidden layer). Finished runs are reused, interrupted ones "
        "resumed.",
    )
    p.add_argument("--data", type=Path, required=True, help="data set directory (from `boombox dataset`)")
    p.add_argument("--out", type=Path, required=True, help="experiment directory (runs, experiment.json)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds (default 0 1 2)")
    p.add_argument("--splits", nargs="+", choices=("random", "day"), default=["random", "day"], help="splits")
    p.add_argument(
        "--variants",
        nargs="*",
        default=[],
        help="retrained variants: binarised, 'no mirror', 'shape NAME', 'train N' (quote those with a space)",
    )
    p.add_argument(
        "--variant-splits", nargs="+", choices=("random", "day"), default=None, help="splits of the variants"
    )
    p.add_argument(
        "--variant-seeds", type=int, nargs="+", default=None, help="seeds of the variants (default: --seeds)"
    )
    p.add_argument(
        "--held-out-days",
        nargs="+",
        default=None,
        metavar="DAY",
        help="the day each seed holds out, in the order of --seeds (default: seed k the (k+1)-th last day)",
    )
    p.add_argument("--epochs", type=int, default=40, help="epochs of every run (default 40)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default 1 on a CPU)")
    p.add_argument("--views", type=int, choices=(1, 2, 4), default=2, help="views of the box at test (default 2)")
    p.add_argument("--no-baselines", action="store_true", help="skip the baselines")
    p.add_argument("--no-ablations", action="store_true", help="skip the test-time ablations")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs the experiment and prints the tables."""
    from boombox.experiment import ExperimentOptions, format_summary, run_ablations, run_experiment

    options = ExperimentOptions(
        data=args.data,
        out=args.out,
        seeds=args.seeds,
        splits=args.splits,
        variants=args.variants,
        variant_splits=args.variant_splits,
        variant_seeds=args.variant_seeds,
        held_out_days=args.held_out_days,
        epochs=args.epochs,
        threads=args.threads,
        views=args.views,
        baselines=not args.no_baselines,
        progress=not args.no_progress,
    )
    from boombox.cli import command_line

    command = command_line()
    result = run_experiment(options, command=command)
    for split, variants in result["splits"].items():
        summary: dict = {}
        for variant in variants.values():
            summary |= variant["summary"]
        print(f"\n{split} split, mean ± SEM over seeds {list(args.seeds)}:")
        print(format_summary(summary))
    if not args.no_ablations:
        run_ablations(options)
    print(f"wrote {args.out / 'experiment.json'}")
    return 0
