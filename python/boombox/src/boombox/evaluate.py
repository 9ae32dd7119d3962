"""Evaluation of trained runs: each network's outputs on a split scored by ``boombox.scoring`` (masks from
predicted images through the run's mask rule; the pose network's poses drawn as masks by
``boombox.pose_eval``), beside the baselines (``boombox.baselines``); the summary per shape and the table.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

import boombox_rs
from boombox.baselines import baseline_masks, baseline_records
from boombox.data import BoomboxData
from boombox.pose_eval import DEFAULT_VIEWS, evaluate_pose
from boombox.runs import best_checkpoint, check_data, load_module, read_run
from boombox.scoring import DEPTH_SCALE, EvaluationError, Evaluator, MaskRule, calibrate_thresholds


def summarize(records: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, float | int | None]]:
    """Per shape and "all": n, mean IoU, localization rate, detection rate, median centre error (cm),
    median yaw error (deg) and shape accuracy. Errors are over the detected samples only."""
    groups: dict[str, list[Mapping[str, Any]]] = {"all": list(records)}
    for r in records:
        groups.setdefault(str(r["shape"]), []).append(r)

    def median(values: list[float]) -> float | None:
        return float(np.median(values)) if values else None

    out: dict[str, dict[str, float | int | None]] = {}
    for name, rs in groups.items():
        if not rs:
            continue
        judged = [r["shape_correct"] for r in rs if r["shape_correct"] is not None]
        out[name] = {
            "n": len(rs),
            "iou": float(np.mean([r["iou"] for r in rs])),
            "localization": float(np.mean([r["localized"] for r in rs])),
            "detection": float(np.mean([r["detected"] for r in rs])),
            "centre_error_cm_median": median([r["centre_error_cm"] for r in rs if r["centre_error_cm"] is not None]),
            "yaw_error_deg_median": median([r["yaw_error_deg"] for r in rs if r["yaw_error_deg"] is not None]),
            "shape_accuracy": float(np.mean(judged)) if judged else None,
        }
    return out


def mean_label(data: Any, train: Sequence[int] | np.ndarray, target: str, *, chunk: int = 256) -> np.ndarray:
    """The per-pixel mean training label in network-output form [K, H, W] (rgb / 255, or depth mm / 430 over
    the pixels with a reading)."""
    idx = np.sort(np.asarray(train, dtype=np.int64))
    if len(idx) == 0:
        raise EvaluationError("the mean-image baseline needs training samples, got none")
    if target == "rgb":
        total = np.zeros(data.rgb.shape[1:], dtype=np.float64)
        for start in range(0, len(idx), chunk):
            total += np.asarray(data.rgb[idx[start : start + chunk]], dtype=np.float64).sum(axis=0)
        return (np.moveaxis(total / len(idx), -1, 0) / 255.0).astype(np.float32)
    if target == "depth":
        total = np.zeros(data.depth.shape[1:], dtype=np.float64)
        count = np.zeros_like(total)
        for start in range(0, len(idx), chunk):
            d = np.asarray(data.depth[idx[start : start + chunk]], dtype=np.float64)
            total += d.sum(axis=0)
            count += (d > 0).sum(axis=0)
        return (total / np.maximum(count, 1) / DEPTH_SCALE)[None].astype(np.float32)
    raise EvaluationError(f"target must be 'rgb' or 'depth', got {target!r}")


def format_table(results: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> str:
    """A text table of ``{method: summarize(...)}``: one row per method and shape."""

    def cell(value: Any, fmt: str) -> str:
        return "-" if value is None else format(value, fmt)

    header = (
        f"{'method':<30} {'shape':<13} {'n':>5} {'IoU':>6} {'loc':>6} {'centre cm':>10} {'yaw deg':>8} {'shape acc':>9}"
    )
    lines = [header, "-" * len(header)]
    for method, per_shape in results.items():
        for shape in sorted(per_shape, key=lambda s: (s != "all", s)):
            s = per_shape[shape]
            lines.append(
                f"{method:<30} {shape:<13} {s['n']:>5} {cell(s['iou'], '.3f'):>6} {cell(s['localization'], '.3f'):>6} "
                f"{cell(s['centre_error_cm_median'], '.2f'):>10} {cell(s['yaw_error_deg_median'], '.1f'):>8} "
                f"{cell(s['shape_accuracy'], '.3f'):>9}"
            )
    return "\n".join(lines)


def label_mask_iou(data: Any, rule: MaskRule, indices: Sequence[int] | np.ndarray) -> dict[str, float]:
    """Mean IoU of the rule's masks of the label images themselves against the label masks (the rule's ceiling)."""
    idx = np.asarray(indices, dtype=np.int64)
    rgb = [boombox_rs.iou(rule.mask_rgb(np.asarray(data.rgb[i])), np.asarray(data.mask[i])) for i in idx]
    depth = [boombox_rs.iou(rule.mask_depth_mm(np.asarray(data.depth[i])), np.asarray(data.mask[i])) for i in idx]
    return {"rgb": float(np.mean(rgb)), "depth": float(np.mean(depth))}


def to_json(value: Any) -> str:
    """JSON text of evaluation results (numpy scalars made plain)."""

    def plain(v: Any) -> Any:
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, np.ndarray):
            return v.tolist()
        raise TypeError(f"not JSON serializable: {type(v).__name__}")

    return json.dumps(value, indent=2, default=plain)


def predict(
    module: Any, data: Any, indices: Sequence[int] | np.ndarray, *, batch_size: int = 32, progress: bool = True
) -> Iterable[tuple[np.ndarray, np.ndarray]]:
    """(outputs [B, K, H, W], indices [B]) of a network in eval mode over the stored features of ``indices``."""
    idx = np.asarray(indices, dtype=np.int64)
    module.eval()
    bar = tqdm(total=len(idx), desc=f"predict {module.target}", unit="sample", disable=not progress, leave=False)
    with torch.no_grad():
        for start in range(0, len(idx), batch_size):
            chunk = idx[start : start + batch_size]
            features = torch.from_numpy(np.stack([np.asarray(data.features[i], dtype=np.float32) for i in chunk]))
            yield module(features).numpy(), chunk
            bar.update(len(chunk))
    bar.close()


def baseline_results(
    data: Any,
    train: Sequence[int] | np.ndarray,
    indices: Sequence[int] | np.ndarray,
    *,
    rule: MaskRule | None = None,
    evaluator: Evaluator | None = None,
    progress: bool = True,
) -> dict[str, list[dict[str, Any]]]:
    """Per-sample metrics of every baseline (``boombox.baselines``) fitted on ``train`` and scored on
    ``indices``; the mean images through ``rule`` (default: the training labels' midpoint rule)."""
    if rule is None:
        rule = MaskRule.from_manifest(data.manifest, **calibrate_thresholds(data, train))
    evaluator = evaluator if evaluator is not None else Evaluator(data)

    def mean_images() -> dict[str, np.ndarray]:
        return {f"mean image ({t})": rule.mask(mean_label(data, train, t)[None], t)[0] for t in ("rgb", "depth")}

    masks = baseline_masks(data, train, indices, mean_image_masks=mean_images)
    return baseline_records(evaluator, masks, indices, progress=progress)


def evaluate_runs(
    runs: Sequence[str | Any],
    data_root: str | Any,
    *,
    split: str = "test",
    batch_size: int = 32,
    baselines: bool = True,
    progress: bool = True,
    views: int | None = None,
) -> dict[str, Any]:
    """Scores the runs and the baselines on a split of the runs' data set. The pose runs together are one
    network, their ensemble on ``views`` views of the box as ``boombox export`` writes it (default
    ``boombox.pose_eval.DEFAULT_VIEWS``), its poses drawn and scored by ``boombox.pose_training.score_pose``;
    each of the paper's runs (RGB or depth) is scored through its mask rule. The baselines are those of
    ``boombox.baselines``. {"split", "samples", "data", "mask_rule" (the masks of the paper's networks and of
    the mean images), "label_mask_rule" and "label_mask_iou" (the labels' midpoint rule and its IoU on the
    label images), "results": {method: summary}, "records": {method: per-sample metrics}, and for a pose
    network "uncertainty" (``boombox.pose_eval.uncertainty_report``)}."""
    if not runs:
        raise EvaluationError("evaluate needs at least one run directory, got none")
    data = BoomboxData(data_root)
    infos = [read_run(r) for r in runs]
    first = infos[0]
    for info in infos:
        check_data(info, data)
        if any(not np.array_equal(info["split"][k], first["split"][k]) for k in ("train", "val", "test")):
            raise EvaluationError("the runs were trained on different splits; evaluate them one at a time")
    if split not in first["split"]:
        raise EvaluationError(f"split must be one of {sorted(first['split'])}, got {split!r}")
    indices, train = first["split"][split], first["split"]["train"]
    if len(indices) == 0:
        raise EvaluationError(f"the {split} split of the run is empty")
    evaluator = Evaluator(data)
    # The masks of the paper's networks and of the mean-image baselines: each threshold from the run of its
    # target, the labels' midpoints where no such run is given.
    label_rule = MaskRule.from_manifest(data.manifest, **calibrate_thresholds(data, train))
    rule = label_rule
    for info in infos:
        if info["target"] == "rgb":
            rule = dataclasses.replace(rule, rgb_threshold=float(info["mask_rule"]["rgb_threshold"]))
        elif info["target"] == "depth":
            rule = dataclasses.replace(rule, depth_threshold_mm=float(info["mask_rule"]["depth_threshold_mm"]))
    records: dict[str, list[dict[str, Any]]] = {}
    extra: dict[str, Any] = {}
    pose_runs = [(d, i) for d, i in zip(runs, infos, strict=True) if i["target"] == "pose"]
    if pose_runs:
        name, records[name], extra["uncertainty"] = evaluate_pose(
            [d for d, _ in pose_runs],
            [i for _, i in pose_runs],
            data,
            evaluator,
            indices,
            batch_size=batch_size,
            views=DEFAULT_VIEWS if views is None else views,
            progress=progress,
        )
    for run_dir, info in zip(runs, infos, strict=True):
        if info["target"] == "pose":
            continue
        module = load_module(best_checkpoint(run_dir))
        rule_i = MaskRule(**info["mask_rule"])
        name = f"network ({info['target']})"
        records[name] = []
        for output, chunk in predict(module, data, indices, batch_size=batch_size, progress=progress):
            records[name].extend(evaluator.score_batch(rule_i.mask(output, info["target"]), chunk))
    if baselines:
        records.update(baseline_results(data, train, indices, rule=rule, evaluator=evaluator, progress=progress))
    return {
        "split": split,
        "samples": int(len(indices)),
        "data": first["data"],
        "mask_rule": rule.to_dict(),
        "label_mask_rule": label_rule.to_dict(),
        "label_mask_iou": label_mask_iou(data, label_rule, indices),
        "results": {name: summarize(rs) for name, rs in records.items()},
        "records": records,
    } | extra
