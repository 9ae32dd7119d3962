"""A box the model has never heard (``boombox transfer``): every real box is new, so a model must either
transfer to it or be adapted to it cheaply.

The measurements, all on held-out drops of boxes no training run heard:

- the model of one box (a run trained on box 0) scored on the new box, against a model of the new box
  itself (trained on its own labelled days) and the centre-of-bin baseline;
- an all-box model (trained on many simulated boxes, whose sensors, materials and mic placement the
  simulator draws per box seed) scored on unseen box seeds;
- self-calibration without labels, from the new box's own drops (each box on its own where the test
  drops hold several), against (at most 2,000, seeded) drops of the run's training data:
  - ``gains``: each channel's gain normalised so that its median level matches the training data's
    (``channel_levels``);
  - ``wave speed``: the audio time-scaled (``boombox_rs.resample``, the service's resampler) so that the
    spread of its arrival-time differences across the opposite mic pairs matches the training data's
    (``delay_spreads``): drops land where they land on every box, so the spread of the first impact's
    delays scales as one over the wave speed, and their ratio is the speed's ratio, no label needed;
  - ``both``;
  (``calibrated_features`` recomputes the features);
- mirrored-mic augmentation and timing features: the all-box model trained without the box's mirrors
  (one view), as it is and with the timing branch (``boombox train --timing``: the mic pairs' GCC-PHAT
  delays as a second input), beside the default all-box model (mirrored copies, two views);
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
from boombox.timing import pair_delays, timing_inputs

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


def delay_spreads(data: Any, indices: np.ndarray) -> np.ndarray:
    """Per opposite mic pair (``boombox.ablations.PAIRS``), the interquartile range over the drops
    ``indices`` of the first impact's GCC-PHAT delay (samples; ``boombox_rs.first_impact_delays``, the
    service's TDoA analysis): how widely the box's arrival-time differences spread, no label needed."""
    from boombox.ablations import PAIRS

    found = pair_delays(data, indices)
    pairs = [tuple(p) for p in found["pairs"].tolist()]
    delays = found["delay"][:, [pairs.index((a, b)) for a, b, _ in PAIRS]]
    q75, q25 = np.percentile(delays, [75, 25], axis=0)
    return np.asarray(q75 - q25, dtype=np.float64)


def speed_ratio(reference_spreads: np.ndarray, spreads: np.ndarray) -> float:
    """The new box's wave speed over the reference's: the geometric mean over the opposite pairs of the
    reference's delay spread over the new box's (delays scale as one over the speed)."""
    reference_spreads, spreads = np.asarray(reference_spreads, float), np.asarray(spreads, float)
    if reference_spreads.shape != spreads.shape or np.any(reference_spreads <= 0) or np.any(spreads <= 0):
        raise ExperimentError(
            f"delay spreads must be positive and of one shape, got {reference_spreads.tolist()} and {spreads.tolist()}"
        )
    return float(np.exp(np.mean(np.log(reference_spreads / spreads))))


def calibrated_windows(
    data: Any, indices: np.ndarray, gains_db: np.ndarray | None = None, stretch: float = 1.0
) -> np.ndarray:
    """The event windows [N, C, window] (float, full scale 1) of the drops ``indices`` with each channel's
    gain changed by ``gains_db`` (float audio, so no clipping) and time stretched by ``stretch`` (> 1
    slower: every arrival-time difference times ``stretch``), resampled by ``boombox_rs.resample`` about
    the onset, which keeps its pre-roll; where the stored audio ends first, the window is padded with
    zeros."""
    config = data.feature_config
    margin, window, pre = data.audio_margin, config.window_samples, config.pre_roll_samples
    rate = int(config.sample_rate)
    if not 0.5 <= stretch <= 2.0:
        raise ExperimentError(f"the time stretch must lie in 0.5 ..= 2, got {stretch}")
    gains = np.zeros(data.audio.shape[1]) if gains_db is None else np.asarray(gains_db, dtype=np.float64)
    gain = (10.0 ** (gains / 20.0))[None, :, None]
    audio = (np.asarray(data.audio[np.asarray(indices)], dtype=np.float64) / 32768.0) * gain
    to_hz = int(round(rate * stretch))
    if to_hz == rate:
        return np.ascontiguousarray(audio[:, :, margin : margin + window], dtype=np.float32)
    start = int(round((margin + pre) * to_hz / rate)) - pre
    windows = np.zeros((len(audio), audio.shape[1], window), dtype=np.float32)
    for k, drop in enumerate(audio):
        part = boombox_rs.resample(np.ascontiguousarray(drop, dtype=np.float32), rate, to_hz)[:, start : start + window]
        windows[k, :, : part.shape[1]] = part
    return windows


def calibrated_features(
    data: Any, indices: np.ndarray, gains_db: np.ndarray | None = None, stretch: float = 1.0, *, chunk: int = 128
) -> np.ndarray:
    """The features [N, C, n_mels, frames] of ``calibrated_windows``."""
    idx = np.asarray(indices)
    return np.concatenate(
        [
            boombox_rs.log_mel_batch(
                calibrated_windows(data, idx[a : a + chunk], gains_db, stretch), data.feature_config
            )
            for a in range(0, len(idx), chunk)
        ]
    )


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
    t = torch.from_numpy(timing_inputs(data, np.asarray(indices))) if ensemble.timing else None
    with torch.no_grad():
        outputs = np.concatenate(
            [ensemble(x[a : a + 256], None if t is None else t[a : a + 256]).numpy() for a in range(0, len(x), 256)]
        )
    evaluator = Evaluator(data)
    return summarize([score_pose(evaluator, o, int(i), data.box) for o, i in zip(outputs, indices, strict=True)])


#: The rows of the all-box model trained without the box's mirrors, and with the timing branch besides.
UNMIRRORED = "{}, no mirror (1 view)"
TIMED = "{}, no mirror, timing branch (1 view)"
#: The self-calibrations (see the module doc): what each matches.
CALIBRATIONS = {"gains": (True, False), "wave speed": (False, True), "both": (True, True)}
#: What a run's training data is calibrated against, by data folder and drop sample: levels and spreads.
_REFERENCES: dict[tuple[str, bytes], tuple[np.ndarray, np.ndarray]] = {}


def _reference(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """The channel levels and delay spreads of (at most 2,000, seeded) drops of the run's training data."""
    info = read_run(run)
    train = np.asarray(info["split"]["train"])
    sample = np.sort(np.random.default_rng(0).choice(train, size=min(2000, len(train)), replace=False))
    key = (str(info["data"]["root"]), sample.tobytes())
    if key not in _REFERENCES:
        train_data = BoomboxData(info["data"]["root"])
        _REFERENCES[key] = (channel_levels(train_data, sample), delay_spreads(train_data, sample))
    return _REFERENCES[key]


def _self_calibrated(run: Path, data: Any, indices: np.ndarray, *, views: int, calibration: str) -> dict[str, Any]:
    """The run scored on ``indices`` self-calibrated by ``calibration`` (``CALIBRATIONS``): per test box,
    its channel gains and/or time stretch from its own drops among ``indices`` against the run's
    training data (``_reference``)."""
    if calibration not in CALIBRATIONS:
        raise ExperimentError(f"calibration must be one of {sorted(CALIBRATIONS)}, got {calibration!r}")
    match_gains, match_speed = CALIBRATIONS[calibration]
    levels, spreads = _reference(run)
    idx = np.asarray(indices)
    boxes = np.array([data.samples[int(i)].get("box_seed") for i in idx], dtype=object)
    features = np.zeros((len(idx), *data.features.shape[1:]), dtype=np.float32)
    found: dict[str, dict[str, Any]] = {}
    for box in dict.fromkeys(boxes.tolist()):
        rows = np.flatnonzero(boxes == box)
        g = levels - channel_levels(data, idx[rows]) if match_gains else None
        ratio = speed_ratio(spreads, delay_spreads(data, idx[rows])) if match_speed else 1.0
        # The new box's delays times the stretch are the reference's: the stretch is the speed's ratio.
        features[rows] = calibrated_features(data, idx[rows], g, ratio)
        found[str(box)] = {"gains_db": None if g is None else g.tolist(), "speed_ratio": ratio}
    summary = score_runs([run], data, indices, views=views, features=features)
    return {"summary": summary, "boxes": found}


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
    # Two more all-box models without the box's mirrors (so on one view): as they are, and with the
    # timing branch (the mic pairs' GCC-PHAT delays as a second input, boombox.timing).
    unmirrored: list[Path] = []
    timed: list[Path] = []
    branches: tuple[tuple[list[Path], str, dict[str, Any]], ...] = (
        (unmirrored, "all_boxes_no_mirror", {}),
        (timed, "all_boxes_timing", {"timing": True}),
    )
    for seed in options.seeds:
        for group, folder, changes in branches:
            opts = pose(
                data=options.boxes_data,
                out=options.out / folder / f"seed_{seed}",
                epochs=options.epochs,
                seed=seed,
                split="box",
                test=list(options.test_boxes),
                mirror=0.0,
                **changes,
            )
            report(f"all-box model ({folder}), seed {seed}: {opts.out}")
            trained(opts)
            group.append(opts.out)

    calibrations: dict[str, Any] = {}

    def per_seed(
        runs: Sequence[Path],
        data: Any,
        indices: np.ndarray,
        calibration: str | None = None,
        *,
        views: int | None = None,
        found: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """The runs scored one by one and merged over them; ``found`` collects each run's calibration."""
        rows = []
        for r in runs:
            if calibration is None:
                rows.append({"pose": score_runs([r], data, indices, views=views or options.views)})
                continue
            done = _self_calibrated(r, data, indices, views=options.views, calibration=calibration)
            rows.append({"pose": done["summary"]})
            if found is not None:
                found[str(r)] = done["boxes"]
        return aggregate(rows)["pose"]

    def calibrated(name: str, runs: Sequence[Path], data: Any, indices: np.ndarray) -> dict[str, Any]:
        """``name`` as it is and self-calibrated by each of ``CALIBRATIONS`` (what each found is kept in
        ``calibrations[name][calibration][run]``)."""
        rows = {name: per_seed(runs, data, indices)}
        for calibration in CALIBRATIONS:
            found = calibrations.setdefault(name, {}).setdefault(calibration, {})
            rows[f"{name}, self-calibrated ({calibration})"] = per_seed(runs, data, indices, calibration, found=found)
            report(f"scored {name}, self-calibrated ({calibration})")
        return rows

    boxes_split = read_run(all_box[0])["split"]
    out["all_boxes"] = {
        "test_boxes": list(options.test_boxes),
        "train_samples": int(len(boxes_split["train"])),
        **calibrated("unseen boxes", all_box, boxes, boxes_split["test"]),
        UNMIRRORED.format("unseen boxes"): per_seed(unmirrored, boxes, boxes_split["test"], views=1),
        TIMED.format("unseen boxes"): per_seed(timed, boxes, boxes_split["test"], views=1),
    }
    report("scored the all-box model on the unseen boxes")
    save()
    rows = out["new_box"]
    rows["own model"] = per_seed(own, new, test_new)
    rows.update(calibrated("all-box model", all_box, new, test_new))
    rows[UNMIRRORED.format("all-box model")] = per_seed(unmirrored, new, test_new, views=1)
    rows[TIMED.format("all-box model")] = per_seed(timed, new, test_new, views=1)
    if options.box0_run is not None:
        box0 = [options.box0_run]
        rows.update(calibrated("box-0 model", box0, new, test_new))
    out["calibrations"] = calibrations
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
            "fine-tuned": per_seed(tuned, new, test_new),
            "from scratch": per_seed(scratch, new, test_new),
        }
        out["finetune"] = curve
        save()
    out["finetune"] = curve
    save()
    return out
