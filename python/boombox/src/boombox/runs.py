"""A training run's directory: what ``boombox train`` writes into it and what ``boombox evaluate`` and
``boombox export`` read back.

A run directory holds ``split.json`` (the indices of train, val and test), ``run.json`` (the run record:
the data set's reference, the box, the options, the mask rule of the paper's networks and, at the end, the
result), ``checkpoints/`` (``best-EPOCH-IOU.ckpt``, the best validation IoU, and ``last.ckpt`` to resume
from) and the logs (``csv/version_N/metrics.csv``, ``tensorboard/version_N/``). Under DDP only rank 0
writes.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lightning.pytorch.utilities import rank_zero_only

from boombox.data import BoomboxData
from boombox.paper_training import BoomboxModule
from boombox.pose_training import PoseModule

#: The version of ``run.json`` this code writes and reads.
RUN_FORMAT_VERSION = 1
#: The run record.
RUN_FILE = "run.json"
#: The split's indices.
SPLIT_FILE = "split.json"
#: The folder of the checkpoints.
CHECKPOINT_DIR = "checkpoints"
#: The checkpoint of the last epoch, in ``CHECKPOINT_DIR`` (what ``--resume`` goes on from).
LAST_CHECKPOINT = "last.ckpt"
#: The folders of the CSV (``version_N/metrics.csv``) and TensorBoard logs.
CSV_LOGS = "csv"
TENSORBOARD_LOGS = "tensorboard"

#: A run directory as callers name it.
RunPath = str | os.PathLike[str]


class RunError(ValueError):
    """A run directory that is not one, of another format, without a checkpoint, or of another data set."""


def checkpoint_dir(run_dir: RunPath) -> Path:
    """The folder of a run's checkpoints."""
    return Path(run_dir) / CHECKPOINT_DIR


def last_checkpoint(run_dir: RunPath) -> Path:
    """The checkpoint of a run's last epoch (it may not exist yet)."""
    return checkpoint_dir(run_dir) / LAST_CHECKPOINT


def manifest_reference(data: BoomboxData) -> dict[str, Any]:
    """What a run records of its data set: its path, key and fingerprints."""
    m = data.manifest
    return {
        "root": str(Path(data.root).resolve()),
        "key": m.get("key"),
        "data_fingerprint": m["data_fingerprint"],
        "feature_fingerprint": m["feature_fingerprint"],
        "format_version": m.get("format_version"),
    }


@rank_zero_only
def _write_json(path: Path, value: Any) -> None:
    """Writes ``value`` as JSON to ``path`` through a temporary file (rank 0 only)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(value, indent=2))
    tmp.replace(path)


def write_split(
    run_dir: RunPath,
    split: Mapping[str, np.ndarray],
    *,
    how: str,
    seed: int,
    val: Sequence[str | int] | None,
    test: Sequence[str | int] | None,
) -> None:
    """Writes ``split.json``: how the split was drawn and the indices of each part (rank 0 only)."""
    indices = {k: [int(i) for i in v] for k, v in split.items()}
    _write_json(Path(run_dir) / SPLIT_FILE, {"how": how, "seed": seed, "val": val, "test": test, "indices": indices})


def write_run(run_dir: RunPath, run: Mapping[str, Any]) -> None:
    """Writes ``run.json``: the run record, without the split ``read_run`` adds to it (rank 0 only)."""
    _write_json(Path(run_dir) / RUN_FILE, {k: v for k, v in run.items() if k != "split"})


def read_run(run_dir: RunPath) -> dict[str, Any]:
    """A run directory's record (run.json) with its split (split.json) under "split"."""
    run_dir = Path(run_dir)
    try:
        run = json.loads((run_dir / RUN_FILE).read_text())
        split = json.loads((run_dir / SPLIT_FILE).read_text())
    except FileNotFoundError as err:
        raise RunError(f"{run_dir} is not a training run directory: missing {Path(err.filename).name}") from err
    if run.get("format_version") != RUN_FORMAT_VERSION:
        raise RunError(
            f"{run_dir}/{RUN_FILE}: format_version {RUN_FORMAT_VERSION} expected, got {run.get('format_version')}"
        )
    run["split"] = {k: np.asarray(v, dtype=np.int64) for k, v in split["indices"].items()}
    return run


def best_checkpoint(run_dir: RunPath) -> Path:
    """The checkpoint of the best validation IoU of a run (from run.json), else ``last.ckpt``."""
    run_dir = Path(run_dir)
    record = run_dir / RUN_FILE
    run = json.loads(record.read_text()) if record.exists() else {}
    best = run.get("result", {}).get("best_checkpoint")
    candidates = ([run_dir / best] if best else []) + [last_checkpoint(run_dir)]
    for candidate in candidates:
        if candidate.exists():
            return candidate
    raise RunError(
        f"{run_dir} holds no checkpoint (expected {CHECKPOINT_DIR}/best-*.ckpt or {CHECKPOINT_DIR}/{LAST_CHECKPOINT})"
    )


def relative_path(path: Path, run_dir: RunPath) -> str:
    """``path`` relative to the run directory (Lightning keeps checkpoint paths absolute), else as it is."""
    try:
        return str(path.resolve().relative_to(Path(run_dir).resolve()))
    except ValueError:
        return str(path)


def check_data(run: Mapping[str, Any], data: BoomboxData) -> None:
    """Refuses a data set other than the one a run was trained on (by data fingerprint)."""
    expected = run["data"]["data_fingerprint"]
    actual = data.manifest["data_fingerprint"]
    if expected != actual:
        raise RunError(f"the run was trained on data set {expected[:16]}..., this data set is {actual[:16]}...")


def load_module(checkpoint: RunPath) -> BoomboxModule | PoseModule:
    """The network of a checkpoint (a pose or a paper's network), on the CPU in eval mode."""
    meta = torch.load(str(checkpoint), map_location="cpu", weights_only=False)
    kind = PoseModule if "position_scale" in meta.get("hyper_parameters", {}) else BoomboxModule
    return kind.load_from_checkpoint(str(checkpoint), map_location="cpu").eval()
