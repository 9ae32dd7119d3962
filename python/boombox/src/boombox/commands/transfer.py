"""``boombox transfer``: a box the model has never heard — the gap, self-calibration, fine-tuning."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Adds ``transfer`` and its options."""
    p = subparsers.add_parser(
        "transfer",
        help="score models on boxes they never heard; self-calibration; fine-tuning on N labelled drops",
        description="Trains an all-box model on a data set of many simulated boxes (box seeds --test-boxes held "
        "out) and a model of the new box itself on its own labelled days, scores both (and optionally a model of "
        "another box) on the new box's held-out day and on the unseen boxes, with and without self-calibration "
        "(each channel's gain matched to the training data from the new box's own unlabelled drops), and fine-tunes "
        "the all-box model on N labelled drops of the new box (beside training on them from scratch). Writes "
        "OUT/transfer.json; finished runs are reused.",
    )
    p.add_argument("--boxes-data", type=Path, required=True, help="data set of many boxes (box seeds)")
    p.add_argument("--test-boxes", type=int, nargs="+", required=True, help="box seeds held out of the all-box model")
    p.add_argument("--new-box-data", type=Path, required=True, help="data set of one held-out box (its own days)")
    p.add_argument("--new-box-test", required=True, help="the new box's held-out day (session stem)")
    p.add_argument("--box0-run", type=Path, default=None, help="a pose run of another single box to score as well")
    p.add_argument("--out", type=Path, required=True, help="output directory (runs, transfer.json)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds (default 0 1 2)")
    p.add_argument(
        "--finetune", type=int, nargs="*", default=[25, 100, 300], help="labelled drops (default 25 100 300)"
    )
    p.add_argument("--epochs", type=int, default=40, help="epochs of the all-box and own-box models (default 40)")
    p.add_argument("--finetune-epochs", type=int, default=30, help="epochs of fine-tuning (default 30)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default 1 on a CPU)")
    p.add_argument("--views", type=int, choices=(1, 2, 4), default=2, help="views of the box at test (default 2)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs the measurements and prints the summary."""
    from boombox.experiment import format_summary
    from boombox.transfer import TransferOptions, run_transfer

    options = TransferOptions(
        boxes_data=args.boxes_data,
        test_boxes=args.test_boxes,
        new_box_data=args.new_box_data,
        new_box_test=args.new_box_test,
        out=args.out,
        box0_run=args.box0_run,
        seeds=args.seeds,
        finetune=args.finetune,
        epochs=args.epochs,
        finetune_epochs=args.finetune_epochs,
        threads=args.threads,
        views=args.views,
        progress=not args.no_progress,
    )
    from boombox.cli import command_line

    command = command_line()
    result = run_transfer(options, command=command)
    rows = {k: v for k, v in result["new_box"].items() if isinstance(v, dict)}
    print(f"\nthe new box's held-out day {args.new_box_test} ({result['new_box']['test_drops']} drops):")
    print(format_summary(rows))
    print("\nunseen boxes " + ", ".join(map(str, args.test_boxes)) + ":")
    print(format_summary({k: v for k, v in result["all_boxes"].items() if isinstance(v, dict)}))
    print("\nfine-tuning the all-box model on N labelled drops of the new box:")
    for n, kinds in result["finetune"].items():
        print(f"  N = {n}:")
        print("    " + format_summary(kinds).replace("\n", "\n    "))
    print(f"wrote {args.out / 'transfer.json'}")
    return 0
