"""The paper's protocol on the project's data (``boombox experiment``): the pose network trained with
several seeds, each seed with its own split, on the paper's random 80/10/10 split and on a held-out day
(seed k holds out the (k+1)-th last day, so that each seed meets another day); every run scored with
the baselines on its test split (``boombox.evaluate.evaluate_runs``), and the scores summarised over the
seeds as mean and standard error of the mean.

Variants are retrained the same way: ``binarised`` (features cut to 0 / 1: no amplitude),
``no mirror`` (trained without the box's mirror images, scored on one view), ``shape <name>`` (trained
and validated on one shape only; its test split keeps every shape, so its per-shape rows are the
shape-transfer comparison) and ``train <N>`` (at most N training drops: the data-scale curve).

Every run lives in ``OUT/<split>/<variant>/seed_<k>`` and is reused when complete (resumed when
interrupted); each run's evaluation is kept beside it (``evaluation.json``), and ``OUT/experiment.json``
holds the summaries, the per-seed results and what each took.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from boombox.data import BoomboxData

log = logging.getLogger(__name__)

#: The splits: the paper's random 80/10/10, and a held-out day.
SPLITS = ("random", "day")
#: The metrics summarised over seeds (``boombox.evaluate.summarize``'s keys).
METRICS = ("iou", "localization", "centre_error_cm_median", "yaw_error_deg_median", "shape_accuracy")
#: The level retrained ``binarised`` variants cut the features at: -40 dB below the event's loudest bin.
BINARY_LEVEL = 0.5
#: The main network's variant name.
MAIN = "pose network"


class ExperimentError(ValueError):
    """Options of an experiment that do not fit its data."""


@dataclasses.dataclass
class ExperimentOptions:
    """What ``boombox experiment`` takes. ``held_out_days`` names the day each seed holds out, in the order
    of ``seeds`` (default: the (k+1)-th last day; naming them lets a larger data set of the same box
    keep a smaller one's test days: the data-scale curve beyond it)."""

    data: Path
    out: Path
    seeds: Sequence[int] = (0, 1, 2)
    splits: Sequence[str] = SPLITS
    variants: Sequence[str] = ()
    variant_splits: Sequence[str] | None = None
    variant_seeds: Sequence[int] | None = None
    held_out_days: Sequence[str] | None = None
    epochs: int = 40
    threads: int | None = None
    views: int = 2
    baselines: bool = True
    progress: bool = True

    def __post_init__(self) -> None:
        self.data, self.out = Path(self.data), Path(self.out)
        for split in list(self.splits) + list(self.variant_splits or []):
            if split not in SPLITS:
                raise ExperimentError(f"split must be one of {SPLITS}, got {split!r}")
        if not self.seeds:
            raise ExperimentError("an experiment needs at least one seed, got none")
        if len(set(self.seeds)) != len(self.seeds):
            raise ExperimentError(f"seeds must differ, got {list(self.seeds)}")
        if self.epochs < 1:
            raise ExperimentError(f"epochs must be at least 1, got {self.epochs}")
        for v in self.variants:
            variant_changes(v)
        if self.held_out_days is not None and len(self.held_out_days) != len(self.seeds):
            raise ExperimentError(
                f"held-out days must name one day per seed: {len(self.seeds)} seeds, got {list(self.held_out_days)}"
            )
        if self.variant_seeds is not None and not set(self.variant_seeds) <= set(self.seeds):
            raise ExperimentError(
                f"variant seeds {list(self.variant_seeds)} must be among the seeds {list(self.seeds)}"
            )


def variant_changes(variant: str) -> dict[str, Any]:
    """The ``TrainOptions`` fields a variant changes (see the module doc); an error names the known ones."""
    if variant == MAIN:
        return {}
    if variant == "binarised":
        return {"binarise": BINARY_LEVEL}
    if variant == "no mirror":
        return {"mirror": 0.0}
    kind, _, value = variant.partition(" ")
    if kind == "shape" and value:
        return {"shapes": [value]}
    if kind == "train" and value.isdigit() and int(value) > 0:
        return {"max_train_samples": int(value)}
    raise ExperimentError(
        f"variant {variant!r}: expected 'binarised', 'no mirror', 'shape <name>' or 'train <N>' (N >= 1)"
    )


def held_out_day(data: BoomboxData, seed_position: int, named: Sequence[str] | None = None) -> str:
    """The day seed number ``seed_position`` (0, 1, ...) holds out: ``named[seed_position]`` where days are
    named, else the (position + 1)-th last session."""
    days = sorted({str(s["session"]) for s in data.samples})
    if len(days) < 2:
        raise ExperimentError(f"a held-out day needs at least 2 days, the data set has {len(days)}")
    if named is not None:
        day = str(named[seed_position])
        if day not in days:
            raise ExperimentError(f"held-out day {day!r}: the data set's days are {days[0]} .. {days[-1]}")
        return day
    return days[-1 - seed_position % len(days)]


def run_dir(out: Path, split: str, variant: str, seed: int) -> Path:
    """Where the run of one split, variant and seed lives."""
    return out / split / variant.replace(" ", "_") / f"seed_{seed}"


def train_options(
    options: ExperimentOptions, data: BoomboxData, split: str, variant: str, seed: int, position: int
) -> Any:
    """The ``TrainOptions`` of one run (its split drawn by its own seed)."""
    from boombox.train import TrainOptions

    held: dict[str, Any] = {"split": "random"}
    if split == "day":
        held = {"split": "session", "test": [held_out_day(data, position, options.held_out_days)]}
    return TrainOptions(
        data=options.data,
        target="pose",
        out=run_dir(options.out, split, variant, seed),
        epochs=options.epochs,
        seed=seed,
        threads=options.threads,
        progress=options.progress,
        **held,
        **variant_changes(variant),
    )


def train_run(train_opts: Any) -> dict[str, Any]:
    """Trains a run, or reuses it when it is complete (resumes it when interrupted); its result and the
    seconds its training took (as recorded when it was trained)."""
    from boombox.runs import RUN_FILE, last_checkpoint
    from boombox.train import train

    record = train_opts.out / RUN_FILE
    if record.exists():
        done = json.loads(record.read_text())
        if "result" in done and done.get("options", {}).get("epochs") == train_opts.epochs:
            return done["result"] | {"train_s": done.get("train_s")}
    train_opts.resume = last_checkpoint(train_opts.out).exists()
    started = time.monotonic()
    result = train(train_opts)
    seconds = time.monotonic() - started
    done = json.loads(record.read_text())
    done["train_s"] = seconds
    write_json(record, done)
    return result | {"train_s": seconds}


def views_of_variant(variant: str, views: int) -> int:
    """A network trained without the box's mirrors runs on one view."""
    return 1 if variant_changes(variant).get("mirror") == 0.0 else views


def evaluate_run(path: Path, data_root: Path, *, views: int, baselines: bool, progress: bool) -> dict[str, Any]:
    """The run's evaluation on its test split (kept in ``evaluation.json`` beside it and reused)."""
    from boombox.evaluate import evaluate_runs, to_json

    keep = path / "evaluation.json"
    if keep.exists():
        done = json.loads(keep.read_text())
        if done.get("views") == views and done.get("baselines") == baselines:
            return done
    started = time.monotonic()
    result = evaluate_runs([path], data_root, split="test", baselines=baselines, progress=progress, views=views)
    result.pop("data", None)
    result |= {"views": views, "baselines": baselines, "evaluate_s": time.monotonic() - started}
    write_json(keep, to_json(result))
    return json.loads(keep.read_text())


def mean_sem(values: Sequence[float | None]) -> dict[str, Any]:
    """Mean, standard error of the mean (sample standard deviation / sqrt n; None for one value) and the
    values, over those that are not None."""
    vs = [float(v) for v in values if v is not None]
    if not vs:
        return {"mean": None, "sem": None, "n": 0, "values": []}
    sem = float(np.std(vs, ddof=1) / math.sqrt(len(vs))) if len(vs) > 1 else None
    return {"mean": float(np.mean(vs)), "sem": sem, "n": len(vs), "values": vs}


def aggregate(per_seed: Sequence[Mapping[str, Mapping[str, Mapping[str, Any]]]]) -> dict[str, Any]:
    """{method: {shape: {metric: mean_sem}}} of per-seed ``{method: summarize(...)}`` results."""
    methods: dict[str, dict[str, Any]] = {}
    for results in per_seed:
        for method, shapes in results.items():
            for shape in shapes:
                methods.setdefault(method, {}).setdefault(shape, None)
    out: dict[str, Any] = {}
    for method, shapes in methods.items():
        out[method] = {}
        for shape in shapes:
            rows = [r[method][shape] for r in per_seed if method in r and shape in r[method]]
            out[method][shape] = {m: mean_sem([row.get(m) for row in rows]) for m in METRICS} | {
                "n": int(sum(row["n"] for row in rows))
            }
    return out


def run_experiment(
    options: ExperimentOptions, *, report: Callable[[str], None] = print, command: str | None = None
) -> dict[str, Any]:
    """Trains and evaluates every (split, variant, seed) of ``options`` (reusing finished runs) and writes
    ``OUT/experiment.json``; its content."""
    data = BoomboxData(options.data)
    started = time.monotonic()
    variants = [MAIN, *options.variants]
    out: dict[str, Any] = {
        "command": command,
        "data": {
            "root": str(options.data),
            "key": data.manifest.get("key"),
            "data_fingerprint": data.manifest["data_fingerprint"],
            "samples": len(data),
            "days": len({(s.get("box_seed"), s["session"]) for s in data.samples}),
        },
        "options": {k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(options).items()},
        "splits": {},
    }
    path = options.out / "experiment.json"
    options.out.mkdir(parents=True, exist_ok=True)
    for split in options.splits:
        out["splits"][split] = {}
        for variant in variants:
            if variant != MAIN and options.variant_splits is not None and split not in options.variant_splits:
                continue
            seeds: dict[str, Any] = {}
            for position, seed in enumerate(options.seeds):
                if variant != MAIN and options.variant_seeds is not None and seed not in options.variant_seeds:
                    continue
                opts = train_options(options, data, split, variant, seed, position)
                report(f"{split} split, {variant}, seed {seed}: training {opts.out}")
                result = train_run(opts)
                views = views_of_variant(variant, options.views)
                evaluation = evaluate_run(
                    opts.out,
                    options.data,
                    views=views,
                    baselines=options.baselines and variant == MAIN,
                    progress=options.progress,
                )
                network = next(m for m in evaluation["results"] if m.startswith("pose network"))
                results = dict(evaluation["results"])
                results[variant] = results.pop(network)
                seeds[str(seed)] = {
                    "run": str(opts.out),
                    "test": list(opts.test) if opts.test is not None else None,
                    "train_samples": result["train_samples"],
                    "best_epoch": result["best_epoch"],
                    "epochs": options.epochs,
                    "views": views,
                    "train_s": result.get("train_s"),
                    "evaluate_s": evaluation.get("evaluate_s"),
                    "results": results,
                }
                r = results[variant]["all"]
                report(
                    f"  IoU {r['iou']:.3f}, localization {r['localization']:.3f}, centre "
                    f"{r['centre_error_cm_median']:.2f} cm on {r['n']} test drops"
                )
            out["splits"][split][variant] = {
                "seeds": seeds,
                "summary": aggregate([s["results"] for s in seeds.values()]),
            }
            out["elapsed_s"] = time.monotonic() - started
            write_json(path, out)
    return out


def write_json(path: Path, value: Any) -> None:
    """Writes ``value`` (JSON text, or a value to dump) to ``path`` through a temporary file renamed over
    it, so that a killed process leaves the old file or the new one, never half of one."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(value if isinstance(value, str) else json.dumps(value, indent=2))
    tmp.replace(path)


def format_summary(summary: Mapping[str, Any], *, shape: str = "all") -> str:
    """A text table of ``aggregate``'s result for one shape: mean ± SEM per method."""

    def cell(v: Mapping[str, Any], fmt: str) -> str:
        if v["mean"] is None:
            return "-"
        return format(v["mean"], fmt) + ("" if v["sem"] is None else " ± " + format(v["sem"], fmt))

    header = f"{'method':<28} {'IoU':>15} {'localization':>15} {'centre cm':>13} {'yaw deg':>13} {'shape acc':>15}"
    lines = [header, "-" * len(header)]
    for method, shapes in summary.items():
        if shape not in shapes:
            continue
        s = shapes[shape]
        lines.append(
            f"{method:<28} {cell(s['iou'], '.3f'):>15} {cell(s['localization'], '.3f'):>15} "
            f"{cell(s['centre_error_cm_median'], '.2f'):>13} {cell(s['yaw_error_deg_median'], '.1f'):>13} "
            f"{cell(s['shape_accuracy'], '.3f'):>15}"
        )
    return "\n".join(lines)


def mean_over_seeds(parts: Sequence[Any]) -> Any:
    """The seeds' records of one shape merged: each float replaced by its ``mean_sem`` over the seeds,
    lists merged item by item, an integer kept where the seeds agree (else the list of theirs), anything
    else kept from the first."""
    first = parts[0]
    if isinstance(first, Mapping):
        return {k: mean_over_seeds([p[k] for p in parts]) for k in first}
    if isinstance(first, list):
        return [mean_over_seeds(list(column)) for column in zip(*parts, strict=True)]
    if isinstance(first, float):
        return mean_sem(parts)
    if isinstance(first, int) and not isinstance(first, bool):
        return first if all(p == first for p in parts) else list(parts)
    return first


def run_ablations(options: ExperimentOptions, *, report: Callable[[str], None] = print) -> dict[str, Any]:
    """The test-time ablations (``boombox.ablations``) on each seed's network of each split, on its own
    test split (and the mic swaps of its ``no mirror`` variant where that was trained for every seed):
    per seed, and merged over the seeds (``mean_over_seeds``); the t-SNE of the first seed's network;
    writes ``OUT/ablations.json``."""
    from boombox.ablations import channel_shifts, hidden_embedding, mic_swaps
    from boombox.runs import read_run

    def finished(run: Path) -> bool:
        return (run / "run.json").exists() and "result" in json.loads((run / "run.json").read_text())

    data = BoomboxData(options.data)
    out: dict[str, Any] = {"seeds": list(options.seeds), "splits": {}}
    for split in options.splits:
        started = time.monotonic()
        per_seed: dict[str, Any] = {}
        for seed in options.seeds:
            run = run_dir(options.out, split, MAIN, seed)
            test = read_run(run)["split"]["test"]
            report(f"{split} split, seed {seed}: ablations of {run} on {len(test)} test drops")
            part: dict[str, Any] = {"run": str(run), "mic swaps": {MAIN: mic_swaps(run, data, test)}}
            unmirrored = run_dir(options.out, split, "no mirror", seed)
            if finished(unmirrored):
                part["mic swaps"]["no mirror"] = mic_swaps(unmirrored, data, test)
            part["channel shifts"] = channel_shifts(run, data, test, views=options.views)
            per_seed[str(seed)] = part
        parts = list(per_seed.values())
        nets = set.intersection(*(set(p["mic swaps"]) for p in parts))
        first = options.seeds[0]
        first_run = run_dir(options.out, split, MAIN, first)
        out["splits"][split] = {
            "runs": [p["run"] for p in parts],
            "mic swaps": {
                n: mean_over_seeds([p["mic swaps"][n] for p in parts]) for n in parts[0]["mic swaps"] if n in nets
            },
            "channel shifts": mean_over_seeds([p["channel shifts"] for p in parts]),
            "t-SNE": hidden_embedding(first_run, data, read_run(first_run)["split"]["test"], seed=first),
            "t-SNE seed": first,
            "per seed": per_seed,
            "seconds": time.monotonic() - started,
        }
        write_json(options.out / "ablations.json", out)
    return out
