"""``boombox train``: train the RGB or the depth network on a built data set."""

from __future__ import annotations

import argparse
from pathlib import Path

from boombox.augment import Augment


def _devices(text: str) -> int | str:
    return int(text) if text.isdigit() else text


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Adds ``train`` and its options."""
    p = subparsers.add_parser(
        "train",
        help="train a network (the pose network, or the paper's RGB or depth network) on a data set",
        description="Train the pose network (--arch pose, the default) or one of the paper's image networks "
        "(--arch paper --target rgb|depth) with PyTorch Lightning: seeded, deterministic, checkpointed "
        "(best by validation IoU and last.ckpt), with CSV and TensorBoard logs in the run directory.",
    )
    p.add_argument("--data", type=Path, required=True, help="data set directory (from `boombox dataset`)")
    p.add_argument(
        "--arch", choices=("pose", "paper"), default=None, help="which network (default pose; paper with --target)"
    )
    p.add_argument("--target", choices=("rgb", "depth"), default=None, help="the paper's network: which image")
    p.add_argument("--out", type=Path, required=True, help="run directory (checkpoints, logs, split.json, run.json)")
    p.add_argument("--epochs", type=int, default=None, help="epochs (default: pose 40, paper 150)")
    p.add_argument("--batch-size", type=int, default=None, help="batch size per device (default: pose 64, paper 32)")
    p.add_argument(
        "--lr",
        type=float,
        default=None,
        help="learning rate (default: pose 2e-3, AdamW one-cycle; paper 1e-3, Adam halved at epochs 20, 50, 100)",
    )
    pose = p.add_argument_group("the pose network")
    pose.add_argument("--frames", type=int, default=32, help="feature frames read from the onset on (default 32)")
    pose.add_argument("--width", type=int, default=24, help="channels of the first convolutions (default 24)")
    pose.add_argument("--hidden", type=int, default=256, help="units of the hidden layer (default 256)")
    pose.add_argument("--dropout", type=float, default=0.2, help="dropout before and after it (default 0.2)")
    pose.add_argument("--weight-decay", type=float, default=1e-4, help="AdamW weight decay (default 1e-4)")
    pose.add_argument(
        "--mirror",
        type=float,
        default=0.5,
        help="probability of showing a sample as the box's mirror image in x, and in y (default 0.5; 0: off)",
    )
    pose.add_argument(
        "--binarise",
        type=float,
        default=None,
        metavar="LEVEL",
        help="cut the features to 0 / 1 at this level in [0, 1) (the amplitude ablation; default off)",
    )
    pose.add_argument(
        "--timing",
        action="store_true",
        help="also read the mic pairs' GCC-PHAT delays through a timing branch (needs --mirror 0; a research "
        "model: boombox export refuses it)",
    )
    pose.add_argument(
        "--init",
        type=Path,
        default=None,
        metavar="RUN",
        help="start from the best weights of this pose run (fine-tune)",
    )
    p.add_argument(
        "--shapes", nargs="+", default=None, help="train and validate on these shapes only (the test split keeps all)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the split, the weights and the shuffling (default 0)")
    p.add_argument(
        "--split-seed",
        type=int,
        default=None,
        help="seed of the split alone (default: --seed): the members of an ensemble share it",
    )
    p.add_argument(
        "--split", choices=("random", "session", "box"), default="random", help="how to split (default random 80/10/10)"
    )
    p.add_argument("--test", nargs="*", default=None, help="sessions (file stems) or box seeds held out for test")
    p.add_argument("--val", nargs="*", default=None, help="sessions (file stems) or box seeds held out for validation")
    p.add_argument(
        "--augment",
        nargs="*",
        default=None,
        metavar="NAME[=VALUE]",
        help="augmentations, off by default: gain[=dB, 3], shift[=ms, 5], noise[=dBFS, -60], hum[=dBFS, -50]",
    )
    p.add_argument("--workers", type=int, default=0, help="data-loader worker processes (default 0)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default 1 on a CPU)")
    p.add_argument("--max-train-samples", type=int, default=None, help="train on at most this many samples (by seed)")
    p.add_argument(
        "--foreground-weight",
        type=float,
        default=1.0,
        help="training loss weight of the block's pixels against the floor's (default 1: the paper's recipe)",
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --out from checkpoints/last.ckpt")
    p.add_argument("--accelerator", default="auto", help="Lightning accelerator: auto, cpu, gpu, ... (default auto)")
    p.add_argument("--devices", type=_devices, default="auto", help="devices per node (default auto)")
    p.add_argument("--num-nodes", type=int, default=1, help="nodes (default 1)")
    p.add_argument("--strategy", default="auto", help="Lightning strategy, e.g. ddp (default auto)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


#: Default level of each augmentation when named without a value.
AUGMENT_DEFAULTS = {
    "gain": ("gain_db", 3.0),
    "shift": ("shift_ms", 5.0),
    "noise": ("noise_dbfs", -60.0),
    "hum": ("hum_dbfs", -50.0),
}


def parse_augment(items: list[str] | None) -> Augment | None:
    """An ``Augment`` of ``--augment`` items like ``gain=3 noise``; None when none is given."""
    if not items:
        return None
    values: dict[str, float] = {}
    for item in items:
        name, _, value = item.partition("=")
        if name not in AUGMENT_DEFAULTS:
            raise ValueError(f"--augment: expected one of {sorted(AUGMENT_DEFAULTS)}, got {name!r}")
        field, default = AUGMENT_DEFAULTS[name]
        try:
            values[field] = float(value) if value else default
        except ValueError:
            raise ValueError(f"--augment {name}: expected a number, got {value!r}") from None
    return Augment(
        gain_db=values.get("gain_db", Augment.gain_db),
        shift_ms=values.get("shift_ms", Augment.shift_ms),
        noise_dbfs=values.get("noise_dbfs", Augment.noise_dbfs),
        hum_dbfs=values.get("hum_dbfs", Augment.hum_dbfs),
    )


def run(args: argparse.Namespace) -> int:
    """Trains and prints the summary."""
    from boombox.train import TrainOptions, train

    held_out = {"val": args.val, "test": args.test}
    if args.split == "box":  # boxes are named by their seed
        for part, names in held_out.items():
            try:
                held_out[part] = None if names is None else [int(n) for n in names]
            except ValueError:
                raise ValueError(f"--split box: --{part} takes box seeds (whole numbers), got {names}") from None
    arch = args.arch or ("paper" if args.target else "pose")
    if arch == "paper" and args.target is None:
        raise ValueError("--arch paper needs --target rgb or depth")
    if arch == "pose" and args.target is not None:
        raise ValueError(f"--target {args.target} names an image of the paper's networks, not of --arch pose")
    options = TrainOptions(
        data=args.data,
        target="pose" if arch == "pose" else args.target,
        out=args.out,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        frames=args.frames,
        width=args.width,
        hidden=args.hidden,
        dropout=args.dropout,
        weight_decay=args.weight_decay,
        mirror=args.mirror,
        binarise=args.binarise,
        timing=args.timing,
        shapes=args.shapes,
        init=args.init,
        seed=args.seed,
        split_seed=args.split_seed,
        split=args.split,
        val=held_out["val"],
        test=held_out["test"],
        augment=parse_augment(args.augment),
        workers=args.workers,
        threads=args.threads,
        max_train_samples=args.max_train_samples,
        foreground_weight=args.foreground_weight,
        resume=args.resume,
        accelerator=args.accelerator,
        devices=args.devices,
        num_nodes=args.num_nodes,
        strategy=args.strategy,
        progress=not args.no_progress,
    )
    result = train(options)
    print(format_summary(result, args.out))
    return 0


def format_summary(result: dict, out: Path) -> str:
    """The end-of-training summary."""
    iou = result["best_val_iou"]
    threshold = result.get("mask_threshold_fraction")
    rule = "" if threshold is None else f" (mask threshold at {threshold} of the floor-to-block contrast)"
    return (
        f"trained {result['epochs']} epochs on {result['train_samples']} samples "
        f"(validated on {result['val_samples']})\n"
        f"best val IoU {'-' if iou is None else f'{iou:.4f}'} at epoch {result['best_epoch']}: "
        f"{out / result['best_checkpoint'] if result['best_checkpoint'] else '-'}{rule}\n"
        f"last checkpoint (for --resume): {out / result['last_checkpoint']}"
    )
