"""Test-time ablations of a trained pose run: what its network listens to.

- ``mic_swaps``: the features of opposite mics swapped (0<->2 is the box's mirror image in x, 1<->3 in
  y, both a half turn), the single network on one view; each scored against the original truth and
  against the mirrored truth (the prediction mirrored back and scored against the original label: the
  camera looks down at the floor's centre, so the mirrored label is the label mirrored), and how far the
  mirrored-back centre lies from the unswapped prediction (0 for a mirror-equivariant network).
- ``channel_shifts``: one mic of an opposite pair delayed by ``s`` samples and the other advanced by
  ``s`` (the features recomputed from the stored audio by ``boombox_rs.log_mel_batch``): how far, and
  which way along the pair's axis, the predicted centre moves. Delaying channel 0 (the wall at -x) and
  advancing channel 2 (+x) sounds like a drop nearer +x: a network that reads the arrival times moves
  its centre towards +x.
- ``hidden_embedding``: the network's last hidden layer of held-out drops, embedded in 2-D by t-SNE
  (scikit-learn), with the drops' true centres to colour it by.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

import boombox_rs
from boombox.model.pose import PoseEnsemble, mirrors, unmirror
from boombox.pose_eval import pose_ensemble
from boombox.pose_training import load_features, score_pose
from boombox.runs import read_run
from boombox.scoring import Evaluator

#: The shifts of ``channel_shifts``, samples (at 44.1 kHz: 0, 5.7, 11.3 and 22.7 ms).
SHIFTS = (0, 250, 500, 1000)
#: The opposite pairs of the default mic layout and the axis each lies along.
PAIRS = ((0, 2, "x"), (1, 3, "y"))


def _predict(ensemble: PoseEnsemble, features: torch.Tensor, batch_size: int = 256) -> np.ndarray:
    with torch.no_grad():
        return np.concatenate(
            [ensemble(features[a : a + batch_size]).numpy() for a in range(0, len(features), batch_size)]
        )


def _summary(evaluator: Evaluator, outputs: np.ndarray, indices: np.ndarray, box: Any) -> dict[str, float]:
    records = [score_pose(evaluator, o, int(i), box) for o, i in zip(outputs, indices, strict=True)]
    centres = [r["centre_error_cm"] for r in records if r["centre_error_cm"] is not None]
    return {
        "iou": float(np.mean([r["iou"] for r in records])),
        "localization": float(np.mean([r["localized"] for r in records])),
        "centre_error_cm_median": float(np.median(centres)) if centres else float("nan"),
        "shape_accuracy": float(np.mean([bool(r["shape_correct"]) for r in records])),
    }


def _swap_name(channels: Sequence[int]) -> str:
    pairs = sorted({tuple(sorted((c, int(o)))) for c, o in enumerate(channels) if c != o})
    return ", ".join(f"{a}<->{b}" for a, b in pairs)


def mic_swaps(run: str | Path, data: Any, indices: np.ndarray) -> dict[str, Any]:
    """The swaps of opposite mics (see the module doc) on the drops ``indices``: per swap, the scores
    against the original and the mirrored truth and the median distance (cm) of the mirrored-back centre
    from the unswapped prediction; and the unswapped scores."""
    box = data.box
    ensemble = pose_ensemble([run], [read_run(run)], box, views=1)
    evaluator = Evaluator(data)
    features = load_features(data, np.asarray(indices), ensemble.frames)
    base = _predict(ensemble, features)
    out: dict[str, Any] = {"drops": int(len(indices)), "unswapped": _summary(evaluator, base, indices, box)}
    out["swaps"] = {}
    for view in mirrors(box)[1:]:
        swapped = _predict(ensemble, features[:, list(view.channels)])
        back = unmirror(torch.from_numpy(swapped), view.flip_x, view.flip_y).numpy()
        moved = 100.0 * np.hypot(*(back[:, 0:2] - base[:, 0:2]).T)
        out["swaps"][_swap_name(view.channels)] = {
            "mirror": "x and y (half turn)" if view.flip_x and view.flip_y else ("x" if view.flip_x else "y"),
            "original truth": _summary(evaluator, swapped, indices, box),
            "mirrored truth": _summary(evaluator, back, indices, box),
            "mirrored back vs unswapped, cm (median)": float(np.median(moved)),
        }
    return out


def shifted_windows(audio: np.ndarray, margin: int, window: int, a: int, b: int, shift: int) -> np.ndarray:
    """The event windows [N, C, window] of stored audio [N, C, window + 2 margin] with channel ``a``
    delayed by ``shift`` samples and channel ``b`` advanced by as many (``shift`` <= ``margin``)."""
    if not 0 <= shift <= margin:
        raise ValueError(f"shift must lie in 0 ..= the stored margin {margin} samples, got {shift}")
    out = np.ascontiguousarray(audio[:, :, margin : margin + window])
    out[:, a] = audio[:, a, margin - shift : margin - shift + window]
    out[:, b] = audio[:, b, margin + shift : margin + shift + window]
    return out


def channel_shifts(
    run: str | Path,
    data: Any,
    indices: np.ndarray,
    *,
    shifts: Sequence[int] = SHIFTS,
    views: int = 2,
    chunk: int = 128,
) -> dict[str, Any]:
    """Per opposite pair and shift (see the module doc): the mean and SEM of the predicted centre's move
    along the pair's axis (cm, + towards the advanced mic's wall), the mean move off it, and the scores."""
    box = data.box
    config = data.feature_config
    ensemble = pose_ensemble([run], [read_run(run)], box, views=views)
    evaluator = Evaluator(data)
    margin, window = data.audio_margin, config.window_samples
    idx = np.asarray(indices)
    out: dict[str, Any] = {"drops": int(len(idx)), "views": views, "sample_rate": config.sample_rate, "pairs": {}}
    reference: np.ndarray | None = None
    walls = [str(m["wall"]) for m in box.mics.to_dict()["mics"]]
    for a, b, axis in PAIRS:
        if not (walls[a].endswith(axis) and walls[b].endswith(axis) and walls[a] != walls[b]):
            raise ValueError(
                f"channels {a} and {b} must sit on opposite walls across {axis}, got {walls[a]}, {walls[b]}"
            )
        rows = []
        for shift in shifts:
            preds = []
            for start in range(0, len(idx), chunk):
                audio = np.asarray(data.audio[idx[start : start + chunk]])
                windows = shifted_windows(audio, margin, window, a, b, int(shift))
                features = boombox_rs.log_mel_batch(windows, config)[:, :, :, : ensemble.frames]
                preds.append(_predict(ensemble, torch.from_numpy(np.ascontiguousarray(features))))
            pred = np.concatenate(preds)
            if reference is None:
                if shift != 0:
                    raise ValueError(f"shifts must start at 0 (the reference), got {list(shifts)}")
                reference = pred
            along, across = (0, 1) if axis == "x" else (1, 0)
            # + towards the wall of the advanced mic b (its wall's sign along the axis).
            sign = 1.0 if walls[b].startswith("plus") else -1.0
            move = 100.0 * sign * (pred[:, along] - reference[:, along])
            off = 100.0 * np.abs(pred[:, across] - reference[:, across])
            rows.append(
                {
                    "shift": int(shift),
                    "shift_ms": 1000.0 * shift / config.sample_rate,
                    "move_cm_mean": float(move.mean()),
                    "move_cm_sem": float(move.std(ddof=1) / np.sqrt(len(move))) if len(move) > 1 else 0.0,
                    "off_axis_cm_mean": float(off.mean()),
                    "scores": _summary(evaluator, pred, idx, box),
                }
            )
        out["pairs"][f"{a} delayed, {b} advanced"] = {"axis": axis, "towards": f"the wall of mic {b}", "rows": rows}
    return out


def hidden_embedding(run: str | Path, data: Any, indices: np.ndarray, *, seed: int = 0) -> dict[str, Any]:
    """The t-SNE (2-D, perplexity min(30, N/4), PCA start, seeded) of the best network's last hidden layer
    on the drops ``indices``, with their true centres and shapes."""
    from sklearn.manifold import TSNE

    ensemble = pose_ensemble([run], [read_run(run)], data.box, views=1)
    net = ensemble.nets[0]
    features = load_features(data, np.asarray(indices), net.frames)
    with torch.no_grad():
        hidden = np.concatenate([net.hidden(features[a : a + 256]).numpy() for a in range(0, len(features), 256)])
    perplexity = float(min(30.0, max(2.0, len(indices) / 4)))
    xy = TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=seed).fit_transform(hidden)
    truth = [data.samples[int(i)]["truth"] for i in indices]
    return {
        "embedding": xy.astype(float).tolist(),
        "x": [float(t["x"]) for t in truth],
        "y": [float(t["y"]) for t in truth],
        "shape": [str(data.samples[int(i)]["shape"]) for i in indices],
        "hidden_units": int(hidden.shape[1]),
        "perplexity": perplexity,
    }
