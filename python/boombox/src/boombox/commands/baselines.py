"""``boombox baselines``: the baselines alone on a split drawn as ``boombox experiment`` draws it."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Adds ``baselines`` and its options."""
    p = subparsers.add_parser(
        "baselines",
        help="score the baselines on a split (no network needed)",
        description="GCC-PHAT TDoA (wave speed fitted on the training split, the training footprint at the located "
        "point), a random training image, the average box, the centre of the bin, the nearest neighbour (L2 of the "
        "features) and the mean images, fitted on the training split and scored on the test split exactly as the "
        "networks are (boombox.scoring.Evaluator). The split is the one `boombox experiment` trains seed --seed on.",
    )
    p.add_argument("--data", type=Path, required=True, help="data set directory (from `boombox dataset`)")
    p.add_argument(
        "--split",
        choices=("random", "day"),
        default="random",
        help="random 80/10/10, or a held-out day (default random)",
    )
    p.add_argument("--seed", type=int, default=0, help="the split's seed (default 0)")
    p.add_argument(
        "--position",
        type=int,
        default=0,
        help="with --split day: the seed's place in the experiment's seed list (0 holds out the last day, 1 the one "
        "before; default 0)",
    )
    p.add_argument("--json", type=Path, default=None, help="write the summaries here")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Scores and prints the table."""
    from boombox.data import BoomboxData
    from boombox.evaluate import baseline_results, format_table, summarize, to_json
    from boombox.experiment import ExperimentOptions, train_options
    from boombox.train import make_split

    data = BoomboxData(args.data)
    options = ExperimentOptions(data=args.data, out=Path("."), seeds=[args.seed], progress=not args.no_progress)
    split = make_split(data, train_options(options, data, args.split, "pose network", args.seed, args.position))
    records = baseline_results(data, split["train"], split["test"], progress=not args.no_progress)
    results = {name: summarize(rs) for name, rs in records.items()}
    print(
        f"{args.split} split, seed {args.seed}: {len(split['train'])} training drops, {len(split['test'])} test drops"
    )
    print(format_table(results))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(to_json({"split": args.split, "seed": args.seed, "results": results}))
        print(f"wrote {args.json}")
    return 0
