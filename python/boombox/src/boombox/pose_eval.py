"""Evaluating pose networks: the ensemble of pose runs as a bundle exports it, its poses drawn and scored
(``boombox.pose_training.score_pose``), how well its uncertainty is calibrated, and the reliability figure.

Uncertainty. A pose bundle reports, per drop, the variance of its centre: the mean of the variances the
passes predict (each network's Gaussian negative log-likelihood head, on each view of the box) plus the
spread of the passes' centres (the ensemble's disagreement), times one scale fitted on the validation
split (``fit_variance_scale``: the heads learn their variance on training drops seen through dropout, and
the averaged passes err less than any one pass). ``uncertainty_report`` scores each source alone and
their sum on held-out drops, raw and calibrated: the mean negative log-likelihood of the true centre
under the isotropic Gaussian (lower is better), the rank correlation of the predicted sigma with the
actual error, and the calibration of the localization probability derived from it (expected calibration
error over ten bins against the paper's localization success, lower is better).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from boombox.model.pose import PoseEnsemble, PoseNet, views_of
from boombox.pose_training import PoseModule, load_features, score_pose
from boombox.runs import RunError, best_checkpoint, load_module
from boombox.scoring import Evaluator
from boombox.timing import timing_inputs

#: Views of the box the shipped bundle runs its network on: it and its half turn. Four views score no
#: better on the held-out day (IoU 0.355 against 0.350) and take twice the time, over the service's
#: 5 ms budget (models/README.md).
DEFAULT_VIEWS = 2


def pose_ensemble(
    run_dirs: Sequence[Any], infos: Sequence[dict[str, Any]], box: Any, *, views: int = DEFAULT_VIEWS
) -> PoseEnsemble:
    """The ensemble of the best checkpoints of pose runs (BatchNorms folded) on ``views`` views of the box
    (``views_of``; more than one needs runs that trained on the box's mirrors), in eval mode: what
    ``boombox export`` writes."""
    if views > 1:
        for d, info in zip(run_dirs, infos, strict=True):
            if not float(info["options"].get("mirror", 0.0)) > 0:
                raise ValueError(f"{d} trained without the box's mirrors (mirror 0): run it on 1 view")
    return PoseEnsemble([_member(d) for d in run_dirs], views_of(box, views)).eval()


def _member(run_dir: Any) -> PoseNet:
    """The best network of a pose run, its BatchNorms folded."""
    module = load_module(best_checkpoint(run_dir))
    if not isinstance(module, PoseModule):
        raise RunError(f"{run_dir} is not a pose run: its best checkpoint holds one of the paper's networks")
    return module.net.fused()


def predict_pose(
    ensemble: PoseEnsemble, data: Any, indices: np.ndarray, *, batch_size: int = 64, progress: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """The ensemble's outputs [N, 13] and every pass's [P, N, 13] on the samples ``indices`` (with their
    timing inputs, ``boombox.timing``, where the members read them)."""
    frames = ensemble.frames
    outputs, passes = [], []
    bar = tqdm(total=len(indices), desc="predict pose", unit="sample", disable=not progress, leave=False)
    with torch.no_grad():
        for a in range(0, len(indices), batch_size):
            rows = np.asarray(indices[a : a + batch_size])
            x = load_features(data, rows, frames)
            t = torch.from_numpy(timing_inputs(data, rows)) if ensemble.timing else None
            outputs.append(ensemble(x, t).numpy())
            passes.append(ensemble.passes(x, t).numpy())
            bar.update(len(x))
    bar.close()
    return np.concatenate(outputs), np.concatenate(passes, axis=1)


def fit_variance_scale(passes: np.ndarray, truth_xy: np.ndarray, *, source: str = "both") -> float:
    """The factor s that makes the isotropic Gaussian of variance s * v (v: the passes' mean variance plus
    their centres' spread, or one ``source`` alone: "predicted variance", "ensemble spread") most likely
    for the true centres ``truth_xy`` [N, 2]: s = mean(e^2 / (2 v)) over the drops (e: the centre's error)."""
    err2 = ((passes[:, :, 0:2].mean(axis=0) - truth_xy) ** 2).sum(axis=1)
    var = _variance(passes, source)
    return float(np.mean(err2 / (2.0 * np.maximum(var, 1e-12))))


def _variance(passes: np.ndarray, source: str) -> np.ndarray:
    own = passes[:, :, 2].mean(axis=0)
    spread = passes[:, :, 0:2].var(axis=0).mean(axis=1) if passes.shape[0] > 1 else np.zeros_like(own)
    if source == "predicted variance":
        return own
    if source == "ensemble spread":
        return spread
    if source == "both":
        return own + spread
    raise ValueError(f"source must be 'predicted variance', 'ensemble spread' or 'both', got {source!r}")


def calibrate(ensemble: PoseEnsemble, data: Any, indices: np.ndarray, *, progress: bool = True) -> float:
    """Fits the ensemble's variance scale on the drops ``indices`` (a validation split) and sets it; the scale."""
    ensemble.set_variance_scale(1.0)
    _, passes = predict_pose(ensemble, data, indices, progress=progress)
    scale = fit_variance_scale(passes, _truth_xy(data, indices))
    ensemble.set_variance_scale(scale)
    return scale


def _truth_xy(data: Any, indices: np.ndarray) -> np.ndarray:
    return np.array([[data.samples[int(i)]["truth"][k] for k in ("x", "y")] for i in indices], dtype=np.float64)


def evaluate_pose(
    run_dirs: Sequence[Any],
    infos: Sequence[dict[str, Any]],
    data: Any,
    evaluator: Evaluator,
    indices: np.ndarray,
    *,
    batch_size: int = 64,
    views: int = DEFAULT_VIEWS,
    progress: bool = True,
) -> tuple[str, list[dict[str, Any]], dict[str, Any]]:
    """(the method's name, its per-sample records, its uncertainty report) of the pose runs' ensemble, its
    variance calibrated on the runs' validation split as ``boombox export`` calibrates it."""
    ensemble = pose_ensemble(run_dirs, infos, data.box, views=views)
    val = infos[0]["split"]["val"]
    _, val_passes = predict_pose(ensemble, data, val, batch_size=batch_size, progress=progress)
    ensemble.set_variance_scale(fit_variance_scale(val_passes, _truth_xy(data, val)))
    outputs, passes = predict_pose(ensemble, data, indices, batch_size=batch_size, progress=progress)
    records = [
        score_pose(evaluator, o, int(i), data.box)
        for o, i in zip(tqdm(outputs, desc="score pose", disable=not progress, leave=False), indices, strict=True)
    ]
    members, views = len(ensemble.members), len(ensemble.views)
    name = f"pose network ({members} net{'s' if members > 1 else ''}, {views} view{'s' if views > 1 else ''})"
    report = uncertainty_report(
        passes, _truth_xy(data, indices), records, val_passes=val_passes, val_truth_xy=_truth_xy(data, val)
    )
    return name, records, report | {"variance_scale": ensemble.variance_scale}


def _rank(v: np.ndarray) -> np.ndarray:
    r = np.empty(len(v))
    r[np.argsort(v, kind="stable")] = np.arange(len(v))
    return r


def _calibration_error(p: np.ndarray, hit: np.ndarray, bins: int = 10) -> float:
    """Expected calibration error: the count-weighted mean |mean p - hit rate| over equal-width bins of p."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(p, edges[1:-1]), 0, bins - 1)
    total = 0.0
    for b in range(bins):
        sel = which == b
        if sel.any():
            total += sel.sum() * abs(float(p[sel].mean()) - float(hit[sel].mean()))
    return total / len(p)


def uncertainty_report(
    passes: np.ndarray,
    truth_xy: np.ndarray,
    records: Sequence[dict[str, Any]],
    *,
    val_passes: np.ndarray | None = None,
    val_truth_xy: np.ndarray | None = None,
) -> dict[str, Any]:
    """How well each source of the centre's variance describes the actual errors (see the module doc):
    for "predicted variance", "ensemble spread" (with more than one pass) and "both" (the bundle's), the
    mean Gaussian NLL of the true centre, the Spearman correlation of sigma with the error, and the
    expected calibration error of the localization probability — as the passes give it ("raw") and, given a
    validation split's passes, with the scale fitted there ("calibrated", the scale beside it)."""
    centre = passes[:, :, 0:2].mean(axis=0)
    err = np.hypot(*(centre - truth_xy).T)
    radius = np.array([math.hypot(*_footprint(r)) / 2 for r in records])
    localized = np.array([bool(r["localized"]) for r in records], dtype=float)
    names = ["predicted variance"] + (["ensemble spread", "both"] if passes.shape[0] > 1 else [])
    out: dict[str, Any] = {"passes": int(passes.shape[0]), "median_error_cm": float(100 * np.median(err))}
    for name in names:
        scales = {"raw": 1.0}
        if val_passes is not None and val_truth_xy is not None:
            scales["calibrated"] = fit_variance_scale(val_passes, val_truth_xy, source=name)
        out[name] = {}
        for label, scale in scales.items():
            var = np.maximum(scale * _variance(passes, name), 1e-12)
            nll = np.log(2 * math.pi * var) + err**2 / (2 * var)
            p_loc = 1.0 - np.exp(-(radius**2) / (2 * var))
            out[name][label] = {
                "scale": scale,
                "median_sigma_cm": float(100 * np.median(np.sqrt(var))),
                "nll": float(nll.mean()),
                "spearman_sigma_error": float(np.corrcoef(_rank(np.sqrt(var)), _rank(err))[0, 1]),
                "localization_calibration_error": _calibration_error(p_loc, localized),
            }
    return out


def _footprint(record: dict[str, Any]) -> tuple[float, float]:
    return float(record["footprint_m"][0]), float(record["footprint_m"][1])


def reliability(records: Sequence[dict[str, Any]], bins: int = 5) -> list[dict[str, float]]:
    """The reliability curve of the confidence: per quantile bin of the confidence, its mean, the rate at
    which the pose was right (localized and of the right shape) and the median centre error (cm)."""
    conf = np.array([r["confidence"] for r in records])
    right = np.array([bool(r["localized"]) and bool(r["shape_correct"]) for r in records], dtype=float)
    err = np.array([np.nan if r["centre_error_cm"] is None else r["centre_error_cm"] for r in records])
    edges = np.quantile(conf, np.linspace(0, 1, bins + 1))
    which = np.clip(np.searchsorted(edges[1:-1], conf, side="right"), 0, bins - 1)
    rows = []
    for b in range(bins):
        sel = which == b
        if sel.any():
            rows.append(
                {
                    "n": int(sel.sum()),
                    "confidence": float(conf[sel].mean()),
                    "right": float(right[sel].mean()),
                    "centre_error_cm_median": float(np.nanmedian(err[sel])),
                }
            )
    return rows


def plot_reliability(records: Sequence[dict[str, Any]], path: str | Path, *, title: str) -> Path:
    """A PNG of the confidence against how often the pose was right (and the centre error), per bin."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = reliability(records)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.2))
    conf = [r["confidence"] for r in rows]
    a.plot([0, 1], [0, 1], color="0.7", lw=1, label="calibrated")
    a.plot(conf, [r["right"] for r in rows], "o-", label="observed", clip_on=False)
    for r in rows:
        # Labels stay inside the axes: left of the point near the right edge.
        right_edge = r["confidence"] > 0.85
        a.annotate(
            f"n={r['n']}",
            (r["confidence"], r["right"]),
            textcoords="offset points",
            xytext=(-6 if right_edge else 5, -12),
            ha="right" if right_edge else "left",
            fontsize=7,
        )
    a.set(
        xlabel="predicted confidence (bin mean)",
        ylabel="poses right (localized, shape right)",
        xlim=(0, 1.02),
        ylim=(0, 1.02),
    )
    a.legend(loc="upper left", fontsize=8)
    a.set_title("quintiles of the confidence", fontsize=8)
    b.plot(conf, [r["centre_error_cm_median"] for r in rows], "o-", color="tab:red", clip_on=False)
    b.set(xlabel="predicted confidence (bin mean)", ylabel="median centre error, cm", xlim=(0, 1.02))
    b.set_ylim(bottom=0)
    b.set_title(
        "the confidence is P(localized) x P(shape): a larger block is localized\nfarther off, so its error can be "
        "larger at a higher confidence",
        fontsize=7,
    )
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def format_uncertainty(report: dict[str, Any]) -> str:
    """A text table of ``uncertainty_report``: one row per source of the centre's variance and calibration."""
    lines = [
        f"uncertainty of the centre ({report['passes']} passes; median error {report['median_error_cm']:.2f} cm; "
        f"the bundle reports 'both', calibrated, scale {report.get('variance_scale', 1.0):.3f}):",
        f"  {'source':<20} {'':<10} {'scale':>6} {'median sigma cm':>15} {'NLL':>7} {'rank corr':>9} "
        f"{'loc. calib. err':>15}",
    ]
    for name in ("predicted variance", "ensemble spread", "both"):
        for label, r in report.get(name, {}).items():
            lines.append(
                f"  {name:<20} {label:<10} {r['scale']:>6.3f} {r['median_sigma_cm']:>15.2f} {r['nll']:>7.2f} "
                f"{r['spearman_sigma_error']:>9.2f} {r['localization_calibration_error']:>15.3f}"
            )
    return "\n".join(lines)
