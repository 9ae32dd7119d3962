"""``boombox report``: the results page from what ``boombox experiment`` and ``boombox transfer`` wrote."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Adds ``report`` and its options."""
    p = subparsers.add_parser(
        "report",
        help="write the results page (README.md and PNG figures) of an experiment",
        description="Tables (mean ± SEM over seeds) and figures — bars against the baselines, shape transfer, the "
        "data-scale curve, mic swaps, channel shifts, the t-SNE of the hidden layer, a qualitative grid, training "
        "curves and the unseen box's fine-tuning curve — each with the command, data fingerprint, epochs and time "
        "behind it.",
    )
    p.add_argument("--experiment", type=Path, required=True, help="the directory of `boombox experiment --out`")
    p.add_argument("--transfer", type=Path, default=None, help="the directory of `boombox transfer --out`")
    p.add_argument(
        "--scale",
        type=Path,
        default=None,
        help="the directory of a `boombox experiment --out` on a larger data set of the same box holding out the "
        "same days (--held-out-days): its runs extend the data-scale curve",
    )
    p.add_argument("--out", type=Path, required=True, help="where README.md and figures/ go (e.g. docs/results)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Writes the page."""
    from boombox.report import make_report

    for given in (args.experiment, args.transfer, args.scale):
        if given is not None and args.out.resolve() == given.resolve():
            raise ValueError(f"--out {args.out} is an input folder: write the page elsewhere")
    from boombox.cli import command_line

    command = command_line()
    page = make_report(args.experiment, args.out, transfer=args.transfer, scale=args.scale, command=command)
    print(f"wrote {page}")
    return 0
