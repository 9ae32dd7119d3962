"""``boombox export``: write a run's best network as one ONNX bundle for the service."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Adds ``export`` and its options."""
    p = subparsers.add_parser(
        "export",
        help="export a run's best network (or pose runs as one ensemble) to ONNX with its bundle metadata",
        description="One ONNX file (opset 18): input `features` [1, C, n_mels, frames], output `pose` [1, 13] "
        "(pose runs: every run on the box and its mirror images, averaged) or `image` [1, K, 128, 128] (one of "
        "the paper's runs), the `boombox.bundle` metadata from boombox_rs; checked against PyTorch with onnxruntime.",
    )
    p.add_argument(
        "--run", type=Path, nargs="+", required=True, help="run directory (from `boombox train`), or several pose runs"
    )
    p.add_argument("--out", type=Path, required=True, help="the .onnx file to write")
    p.add_argument(
        "--data", type=Path, default=None, help="the run's data set, if it moved (default: as run.json records)"
    )
    p.add_argument(
        "--tolerance", type=float, default=1e-4, help="largest onnxruntime - PyTorch difference (default 1e-4)"
    )
    p.add_argument(
        "--views",
        type=int,
        choices=(1, 2, 4),
        default=2,
        help="pose runs: views of the box each network runs on: as recorded (1), and its half turn (2, the "
        "default), and its mirror images (4)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Exports and prints what was written."""
    from boombox.export import export_run

    result = export_run(args.run, args.out, data_root=args.data, tolerance=args.tolerance, views=args.views)
    print(
        f"wrote {result['path']} ({result['exporter']} exporter, opset {result['opset']}): features "
        f"{result['input_shape']} -> {result['output_shape']} ({result['members']} network(s) x {result['views']} "
        f"view(s)); onnxruntime vs PyTorch max abs diff {result['max_abs_diff']:.2e}; from "
        f"{', '.join(result['checkpoints'])}"
    )
    return 0
