"""Test fixtures of the training tests: the shared data set, built with the real builder
(``boombox.data.build_dataset``) from two simulated sessions, and shared training runs on it.

The DDP test runs this file as a script (``_main``): Lightning relaunches it in each process.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import torch

import boombox_rs
from boombox.data import build_dataset

#: The sessions of the shared test data set: two days (session ids) of box 0, 24 drops each.
TEST_SESSIONS = ((0, 0, 24), (0, 1, 24))


def shared_dataset(base: Path) -> Path:
    """The test data set under ``base`` (a pytest session's base temp): the sessions are simulated once,
    the data set built once into ``base / "cache"`` (later calls find it in the builder's cache)."""
    folder = base / "boombox_train_sessions"
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed, session_id, drops in TEST_SESSIONS:
        path = folder / f"box{seed}_session_{session_id:03d}.mcap"
        if not path.exists():
            boombox_rs.simulate_session(path, seed=seed, session_id=session_id, drops=drops)
        paths.append(path)
    return build_dataset(paths, base / "cache", progress=False)


def shared_run(base: Path, target: str = "rgb", *, epochs: int = 2, seed: int = 0) -> Path:
    """A run of ``epochs`` on the test data set under ``base``, trained once per session, target and seed:
    ``target`` "pose" (the pose network) or the paper's "rgb" / "depth". Every run draws its split with seed
    0 (``split_seed``), so runs of other seeds share it: two pose runs make an ensemble."""
    from boombox.train import TrainOptions, train

    out = base / (f"boombox_train_run_{target}" + (f"_seed{seed}" if seed else ""))
    if not (out / "run.json").exists() or "result" not in json.loads((out / "run.json").read_text()):
        import shutil

        shutil.rmtree(out, ignore_errors=True)
        train(
            TrainOptions(
                data=shared_dataset(base),
                target=target,
                out=out,
                epochs=epochs,
                batch_size=8,
                seed=seed,
                split_seed=0,
                progress=False,
            )
        )
    return out


def _main(argv: Sequence[str] | None = None) -> int:
    """Runs ``train`` on a data set (used by the DDP test: Lightning relaunches this script)."""
    import argparse

    from boombox.train import TrainOptions, train

    p = argparse.ArgumentParser()
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--target", default="rgb")
    p.add_argument("--epochs", type=int, default=1)
    p.add_argument("--strategy", default="ddp")
    p.add_argument("--devices", type=int, default=2)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    result = train(
        TrainOptions(
            data=args.data,
            target=args.target,
            out=args.out,
            epochs=args.epochs,
            batch_size=8,
            accelerator="cpu",
            devices=args.devices,
            strategy=args.strategy,
            progress=False,
        )
    )
    # Under DDP every process runs this; one line from rank 0 only, written at once, so that the
    # processes' outputs cannot interleave inside it.
    if int(os.environ.get("LOCAL_RANK", "0")) == 0:
        print("RESULT " + json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
