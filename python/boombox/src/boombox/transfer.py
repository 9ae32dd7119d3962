"""A box the model has never heard (``boombox transfer``): every real box is new, so a model must either
transfer to it or be adapted to it cheaply.

The measurements, all on held-out drops of boxes no training run heard:

- the model of one box (a run trained on box 0) scored on the new box, against a model of the new box
  itself (trained on its own labelled days) and the centre-of-bin baseline;
- an all-box model (trained on many simulated boxes, whose sensors, materials and mic placement the
  simulator draws per box seed) scored on unseen box seeds;
- self-calibration without labels: each channel's gain normalised so that its median level over the new
  box's own drops matches the training data's (``channel_levels``, ``gain_normalised_features``; each
  box on its own where the test drops hold several);
- fine-tuning the all-box model on N labelled drops of the new box (N = 25, 100, 300 by default; N = 0 is
  the all-box model as it is), beside training on the same N drops from scratch: the curve a lab plans
  its data collection with.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

import boombox_rs
from boombox.data import BoomboxData
from boombox.evaluate import baseline_results, summarize
from boombox.experiment import ExperimentError, aggregate, train_run, write_json
from boombox.pose_eval import pose_ensemble
from boombox.pose_training import load_features, score_pose
from boombox.runs import read_run
from boombox.scoring import Evaluator

#: The fine-tuning sizes (labelled drops of the new box).
FINETUNE = (25, 100, 300)
#: The fine-tuning learning rate (a quarter of the recipe's: the weights start trained).
FINETUNE_LR = 5e-4
#: Audio samples from the onset the level is measured over: the 32 frames the pose network reads.
LEVEL_SAMPLES = 32 * 512


@dataclasses.dataclass
class TransferOptions:
    """What ``boombox transfer`` takes: the all-box data set and its held-out box seeds; the new box's own
    data set and its held-out day; optionally a run of another single box (``box0_run``)."""

    boxes_data: Path
    test_boxes: Sequence[int]
    new_box_data: Path
    new_box_test: str
    out: Path
    box0_run: Path | None = None
    seeds: Sequence[int] = (0, 1, 2)
    finetune: Sequence[int] = FINETUNE
    epochs: int = 40
    finetune_epochs: int = 30
    threads: int | None = None
    views: int = 2
    progress: bool = True

    def __post_init__(self) -> None:
        self.boxes_data, self.new_box_data, self.out = Path(self.boxes_data), Path(self.new_box_data), Path(self.out)
        self.box0_run = Path(self.box0_run) if self.box0_run is not None else None
        if not self.test_boxes:
            raise ExperimentError("transfer needs at least one held-out box seed, got none")
        if any(n < 1 for n in self.finetune):
            raise ExperimentError(f"fine-tuning sizes must be at least 1 drop, got {list(self.finetune)}")


def channel_levels(data: Any, indices: np.ndarray, *, chunk: int = 256) -> np.ndarray:
    """Per channel, the median over the drops ``indices`` of the window's level (dB re full scale, rms over
    the first ``LEVEL_SAMPLES`` samples after the pre-roll): what a box's mics hear of its drops, no label
    needed."""
    margin = data.audio_margin
    start = margin + data.feature_config.pre_roll_samples
    levels = []
    idx = np.asarray(indices)
    for a in range(0, len(idx), chunk):
        audio = np.asarray(data.audio[idx[a : a + chunk]], dtype=np.float64)[:, :, start : start + LEVEL_SAMPLES]
        rms = np.sqrt(((audio / 32768.0) ** 2).mean(axis=2))
        levels.append(20.0 * np.log10(np.maximum(rms, 1e-9)))
    return np.median(np.concatenate(levels), axis=0)


def gain_normalised_features(data: Any, indices: np.ndarray, gains_db: np.ndarray, *, chunk: int = 128) -> np.ndarray:
    """The features [N, C, n_mels, frames] of the drops ``indices`` recomputed from their audio with each
    channel's gain changed by ``gains_db`` (float audio, so no clipping)."""
    config = data.feature_config
    margin, window = data.audio_margin, config.window_samples
    gain = (10.0 ** (np.asarray(gains_db, dtype=np.float64) / 20.0))[None, :, None]
    out = []
    idx = np.asarray(indices)
    for a in range(0, len(idx), chunk):
        audio = np.asarray(data.audio[idx[a : a + chunk]], dtype=np.float64)[:, :, margin : margin + window]
        windows = np.ascontiguousarray((audio / 32768.0) * gain, dtype=np.float32)
        out.append(boombox_rs.log_mel_batch(windows, config))
    return np.concatenate(out)


def score_runs(
    runs: Sequence[Path],
    data: Any,
    indices: np.ndarray,
    *,
    views: int,
    features: np.ndarray | None = None,
) -> dict[str, Any]:
    """The pose runs' ensemble (trained on any data set of the same box description) scored on the drops
    ``indices`` of ``data`` (their stored features, or ``features``): ``summarize``'s summary."""
    ensemble = pose_ensemble(list(runs), [read_run(r) for r in runs], data.box, views=views)
    x = (
        load_features(data, np.asarray(indices), ensemble.frames)
        if features is None
        else torch.from_numpy(np.ascontiguousarray(features[:, :, :, : ensemble.frames], dtype=np.float32))
    )
    with torch.no_grad():
        outputs = np.concatenate([ensemble(x[a : a + 256]).numpy() for a in range(0, len(x), 256)])
    evaluator = Evaluator(data)
    return summarize([score_pose(evaluator, o, int(i), data.box) for o, i in zip(outputs, indices, strict=True)])


def _self_calibrated(run: Path, data: Any, indices: np.ndarray, *, views: int) -> dict[str, Any]:
    """The run scored on ``indices`` with each box's channel gains matched to the run's training data:
    the reference is the median level of (at most 2,000, seeded) training drops, each test box's own the
    median over its drops among ``indices``."""
    info = read_run(run)
    train_data = BoomboxData(info["data"]["root"])
    train = np.asarray(info["split"]["train"])
    sample = np.sort(np.random.default_rng(0).choice(train, size=min(2000, len(train)), replace=False))
    reference = channel_levels(train_data, sample)
    idx = np.asarray(indices)
    boxes = np.array([data.samples[int(i)].get("box_seed") for i in idx], dtype=object)
    features = np.zeros((len(idx), *data.features.shape[1:]), dtype=np.float32)
    gains: dict[str, list[float]] = {}
    for box in dict.fromkeys(boxes.tolist()):
        rows = np.flatnonzero(boxes == box)
        g = reference - channel_levels(data, idx[rows])
        features[rows] = gain_normalised_features(data, idx[rows], g)
        gains[str(box)] = g.tolist()
    summary = score_runs([run], data, indices, views=views, features=features)
    return {"summary": summary, "gains_db": gains}


def run_transfer(
    options: TransferOptions, *, report: Callable[[str], None] = print, command: str | None = None
) -> dict[str, Any]:
    """Trains what the measurements need (reusing finished runs), scores them and writes
    ``OUT/transfer.json``; its content."""
    from boombox.train import TrainOptions, make_split

    started = time.monotonic()
    boxes, new = BoomboxData(options.boxes_data), BoomboxData(options.new_box_data)
    out: dict[str, Any] = {
        "command": command,
        "options": {k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(options).items()},
        "boxes_data": {"data_fingerprint": boxes.manifest["data_fingerprint"], "samples": len(boxes)},
        "new_box_data": {"data_fingerprint": new.manifest["data_fingerprint"], "samples": len(new)},
    }
    path = options.out / "transfer.json"
    options.out.mkdir(parents=True, exist_ok=True)

    def save() -> None:
        out["elapsed_s"] = time.monotonic() - started
        write_json(path, out)

    def trained(opts: Any) -> None:
        """Trains (or reuses) a run and adds the seconds its training took to ``train_s``."""
        out["train_s"] = out.get("train_s", 0.0) + float(train_run(opts).get("train_s") or 0.0)

    def pose(**kw: Any) -> Any:
        return TrainOptions(target="pose", threads=options.threads, progress=options.progress, **kw)

    # The new box's own split: its test day held out, the rest its labelled pool.
    own_split = make_split(
        new, pose(data=options.new_box_data, out=options.out, split="session", test=[options.new_box_test])
    )
    test_new = own_split["test"]
    out["new_box"] = {
        "test_day": options.new_box_test,
        "test_drops": int(len(test_new)),
        "labelled_pool": int(len(own_split["train"])),
    }
    centre = baseline_results(new, own_split["train"], test_new, progress=options.progress)["centre of bin"]
    out["new_box"]["centre of bin"] = aggregate([{"centre of bin": summarize(centre)}])["centre of bin"]

    all_box, own, box0 = [], [], []
    for seed in options.seeds:
        opts = pose(
            data=options.boxes_data,
            out=options.out / "all_boxes" / f"seed_{seed}",
            epochs=options.epochs,
            seed=seed,
            split="box",
            test=list(options.test_boxes),
        )
        report(f"all-box model, seed {seed}: {opts.out}")
        trained(opts)
        all_box.append(opts.out)
        opts = pose(
            data=options.new_box_data,
            out=options.out / "own_box" / f"seed_{seed}",
            epochs=options.epochs,
            seed=seed,
            split="session",
            test=[options.new_box_test],
        )
        report(f"the new box's own model, seed {seed}: {opts.out}")
        trained(opts)
        own.append(opts.out)

    def per_seed(runs: Sequence[Path], data: Any, indices: np.ndarray, calibrated: bool) -> dict[str, Any]:
        rows = []
        for r in runs:
            rows.append(
                {"pose": _self_calibrated(r, data, indices, views=options.views)["summary"]}
                if calibrated
                else {"pose": score_runs([r], data, indices, views=options.views)}
            )
        return aggregate(rows)["pose"]

    boxes_split = read_run(all_box[0])["split"]
    out["all_boxes"] = {
        "test_boxes": list(options.test_boxes),
        "train_samples": int(len(boxes_split["train"])),
        "unseen boxes": per_seed(all_box, boxes, boxes_split["test"], False),
        "unseen boxes, self-calibrated": per_seed(all_box, boxes, boxes_split["test"], True),
    }
    report("scored the all-box model on the unseen boxes")
    save()
    rows = out["new_box"]
    rows["own model"] = per_seed(own, new, test_new, False)
    rows["all-box model"] = per_seed(all_box, new, test_new, False)
    rows["all-box model, self-calibrated"] = per_seed(all_box, new, test_new, True)
    if options.box0_run is not None:
        box0 = [options.box0_run]
        rows["box-0 model"] = per_seed(box0, new, test_new, False)
        rows["box-0 model, self-calibrated"] = per_seed(box0, new, test_new, True)
    save()

    curve: dict[str, Any] = {"0": {"fine-tuned": rows["all-box model"]}}
    for n in options.finetune:
        tuned: list[Path] = []
        scratch: list[Path] = []
        for seed, start in zip(options.seeds, all_box, strict=True):
            for kind, runs, extra in (
                ("fine-tuned", tuned, {"init": start, "lr": FINETUNE_LR, "epochs": options.finetune_epochs}),
                ("from scratch", scratch, {"epochs": options.finetune_epochs}),
            ):
                opts = pose(
                    data=options.new_box_data,
                    out=options.out / kind.replace(" ", "_").replace("-", "_") / f"n{n}_seed_{seed}",
                    seed=seed,
                    split="session",
                    test=[options.new_box_test],
                    max_train_samples=n,
                    **extra,
                )
                report(f"{kind} on {n} drops of the new box, seed {seed}: {opts.out}")
                trained(opts)
                runs.append(opts.out)
        curve[str(n)] = {
            "fine-tuned": per_seed(tuned, new, test_new, False),
            "from scratch": per_seed(scratch, new, test_new, False),
        }
        out["finetune"] = curve
        save()
    out["finetune"] = curve
    save()
    return out
