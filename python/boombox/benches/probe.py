"""The learnability probe: how much of where a block came to rest the simulated audio carries, told
by two fixed, cheap probes trained on simulated drops and scored on a held-out day. A benchmark for
the simulator (run it before and after a change to its physics), not a test and not a target.

    .venv/bin/python python/boombox/benches/probe.py [--sessions 5] [--drops 315] [--seed 0]
    make probe

Box ``--seed``'s days 0 .. S-1 are simulated and built into a data set (``boombox dataset
--simulate``, cached under ``--cache``); the last day is held out, the others train (a fifth of their
drops, at random, picks the ridge penalty and the CNN's epoch).

- ``ridge``: per channel and mel band, the mean, standard deviation and maximum over time of the
  log-mel features (4 x 128 x 3 numbers), standardised on the training drops; ridge regression
  (closed form) to x, y and the yaw as (cos 2yaw, sin 2yaw, cos 4yaw, sin 4yaw), and one-vs-rest
  ridge to the shape.
- ``cnn``: the pose network (``boombox.model.pose.PoseNet``: the first 32 frames, a convolutional trunk
  that keeps the channel, mel and time layout until its head), trained with its loss and mirrored views
  (``pose_loss``, ``mirrors``) by AdamW, its best validation epoch kept, and decoded with the service's
  code (``boombox_rs.render_pose``): what a shipped model can use of the audio.
- ``centre``: the bin centre and the training drops' mean footprint, for scale.

Each prediction is drawn as a block of the predicted shape at the predicted pose (``boombox_rs.render``)
and scored as the training code scores a network (``boombox.scoring.Evaluator``): median centre error
(cm), localization (the paper's criterion), median yaw error (deg, modulo the block's symmetry) and
shape accuracy. The ridge's yaw is read from the (cos 4, sin 4) pair for a predicted cube, (cos 2, sin 2)
otherwise. Torch runs on one thread.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import boombox_rs

SHAPES = ("cube", "small_cuboid", "large_cuboid")
BLOCK_HEIGHT = 0.025


def build(args: argparse.Namespace) -> Path:
    """Simulates and builds the data set (cached); its folder."""
    cmd = [sys.executable, "-m", "boombox.cli", "dataset", "--simulate", str(args.sessions), "--seed", str(args.seed)]
    cmd += ["--drops", str(args.drops), "--out", str(args.cache), "--quiet"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    print(out.strip())
    line = next(line for line in out.splitlines() if line.startswith("data set: "))
    return Path(line.removeprefix("data set: ").strip())


def pooled(features: np.ndarray, chunk: int = 256) -> np.ndarray:
    """Mean, standard deviation and maximum over time of each channel and mel band: [N, C * M * 3]."""
    rows = []
    for a in range(0, len(features), chunk):
        f = np.asarray(features[a : a + chunk], dtype=np.float64)
        rows.append(np.concatenate([f.mean(-1), f.std(-1), f.max(-1)], axis=-1).reshape(len(f), -1))
    return np.concatenate(rows)


def targets(data: Any, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Regression targets [N, 6] (x, y, cos 2yaw, sin 2yaw, cos 4yaw, sin 4yaw) and shape classes [N]."""
    reg, cls = [], []
    for i in idx:
        t = data.samples[int(i)]["truth"]
        yaw = float(t["yaw"])
        reg.append([t["x"], t["y"], math.cos(2 * yaw), math.sin(2 * yaw), math.cos(4 * yaw), math.sin(4 * yaw)])
        cls.append(SHAPES.index(data.samples[int(i)]["shape"]))
    return np.asarray(reg), np.asarray(cls)


def ridge_fit(x: np.ndarray, y: np.ndarray, lam: float) -> np.ndarray:
    """Ridge weights [D + 1, K] (the last row: the intercept, not penalised) of standardised x."""
    xb = np.hstack([x, np.ones((len(x), 1))])
    penalty = lam * np.eye(xb.shape[1])
    penalty[-1, -1] = 0.0
    return np.linalg.solve(xb.T @ xb + penalty, xb.T @ y)


def ridge_predict(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.hstack([x, np.ones((len(x), 1))]) @ w


def decode(reg: np.ndarray, shape: np.ndarray) -> list[tuple[float, float, float, str]]:
    """(x, y, yaw, shape name) of each prediction."""
    out = []
    for r, s in zip(reg, shape, strict=True):
        name = SHAPES[int(s)]
        yaw = math.atan2(r[5], r[4]) / 4 if name == "cube" else math.atan2(r[3], r[2]) / 2
        out.append((float(r[0]), float(r[1]), yaw, name))
    return out


def probe_ridge(xtr: np.ndarray, ytr: np.ndarray, ctr: np.ndarray, xte: np.ndarray, seed: int) -> tuple[Any, dict]:
    """Ridge with the penalty that gives the lowest validation position error; predictions on xte."""
    mu, sd = xtr.mean(0), xtr.std(0) + 1e-6
    xtr, xte = (xtr - mu) / sd, (xte - mu) / sd
    onehot = np.eye(len(SHAPES))[ctr]
    rng = np.random.default_rng(seed)
    val = rng.random(len(xtr)) < 0.2
    best = None
    for lam in np.logspace(0, 5, 11) * xtr.shape[1] / 100:
        w = ridge_fit(xtr[~val], ytr[~val], lam)
        err = np.median(np.hypot(*(ridge_predict(w, xtr[val])[:, :2] - ytr[val, :2]).T))
        if best is None or err < best[0]:
            best = (err, lam)
    assert best is not None
    lam = best[1]
    w = ridge_fit(xtr, ytr, lam)
    wc = ridge_fit(xtr, onehot, lam)
    reg = ridge_predict(w, xte)
    shape = ridge_predict(wc, xte).argmax(1)
    return decode(reg, shape), {"lambda": float(lam), "val_position_error_cm": float(100 * best[0])}


def probe_cnn(data: Any, train: np.ndarray, test: np.ndarray, args: argparse.Namespace) -> tuple[Any, dict]:
    """The pose network trained on ``train`` (a fifth of it, at random, picks the epoch); its drawn masks
    of ``test``."""
    import torch

    from boombox.model.pose import PoseNet, PoseTargets, mirror_batch, mirrors, pose_loss
    from boombox.pose_training import load_features

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    box = data.box
    net = PoseNet(in_channels=data.features.shape[1], n_mels=data.features.shape[2])
    targets = PoseTargets.of(data.samples, box)
    views = mirrors(box)
    rng = np.random.default_rng(args.seed)
    val_mask = rng.random(len(train)) < 0.2
    fit, val = train[~val_mask], train[val_mask]
    features = {
        part: load_features(data, idx, net.frames) for part, idx in (("fit", fit), ("val", val), ("test", test))
    }
    steps = args.cnn_epochs * (len(fit) // 64)
    opt = torch.optim.AdamW(net.parameters(), lr=2e-3, weight_decay=1e-4)
    schedule = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=2e-3, total_steps=max(steps, 1), pct_start=0.15)

    def outputs(part: str) -> np.ndarray:
        net.eval()
        with torch.no_grad():
            return net.bundle_output(net(features[part])).numpy()

    best: tuple[float, int, dict] | None = None
    t0 = time.perf_counter()
    for epoch in range(args.cnn_epochs):
        net.train()
        order = rng.permutation(len(fit))
        for a in range(0, len(order) - 63, 64):
            rows = order[a : a + 64]
            x, t = features["fit"][rows], targets.batch(fit[rows])
            flip_x, flip_y = torch.rand(len(rows)) < 0.5, torch.rand(len(rows)) < 0.5
            for view in views[1:]:
                x, t = mirror_batch(x, t, view, (flip_x == view.flip_x) & (flip_y == view.flip_y))
            loss = pose_loss(net(x), t, net.position_scale)["loss"]
            opt.zero_grad()
            loss.backward()
            opt.step()
            schedule.step()
        xy = outputs("val")[:, :2]
        err = float(np.median(np.hypot(*(xy - targets.xy[val]).T)))
        print(
            f"  cnn epoch {epoch + 1}/{args.cnn_epochs}: validation position error {100 * err:.1f} cm "
            f"({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
        if best is None or err < best[0]:
            best = (err, epoch + 1, {k: v.clone() for k, v in net.state_dict().items()})
    assert best is not None
    net.load_state_dict(best[2])
    masks = [
        np.asarray(boombox_rs.render_pose(np.ascontiguousarray(o), box=box)["mask"], dtype=np.uint8)
        for o in outputs("test")
    ]
    info = {
        "epochs": args.cnn_epochs,
        "best_epoch": best[1],
        "val_position_error_cm": 100 * best[0],
        "train_s": time.perf_counter() - t0,
    }
    return masks, info


def score(
    data: Any,
    test: np.ndarray,
    poses: list[tuple[float, float, float, str]] | None = None,
    masks: list[np.ndarray] | None = None,
) -> dict:
    """The evaluator's summary over the held-out drops of the blocks drawn at ``poses``, or of ``masks``
    (one per drop, or one for every drop); the shapes of masks are told by the box's blocks."""
    from boombox.evaluate import summarize
    from boombox.scoring import Evaluator

    camera, geometry = data.camera, data.geometry
    evaluator = Evaluator(data)
    half = (geometry.length / 2 - 0.02, geometry.width / 2 - 0.02)
    records = []
    for k, i in enumerate(test):
        if poses is None:
            assert masks is not None
            mask = masks[k] if len(masks) == len(test) else masks[0]
        else:
            x, y, yaw, shape = poses[k]
            x, y = float(np.clip(x, -half[0], half[0])), float(np.clip(y, -half[1], half[1]))
            q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
            images = boombox_rs.render(
                [x, y, BLOCK_HEIGHT / 2], q, shape, noise=False, camera=camera, geometry=geometry
            )
            mask = np.asarray(images["mask"], dtype=np.uint8)
        records.append(evaluator.score(mask, int(i)))
    return summarize(records)["all"]


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--sessions", type=int, default=5, help="days simulated; the last is held out (default 5)")
    p.add_argument("--drops", type=int, default=315, help="drops per day (default 315)")
    p.add_argument("--seed", type=int, default=0, help="the box, and the probes' random state (default 0)")
    p.add_argument("--cnn-epochs", type=int, default=30, help="pose network epochs (default 30)")
    p.add_argument("--cache", type=Path, default=Path("out/probe"), help="data set cache (default out/probe)")
    p.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = p.parse_args()
    if args.sessions < 2:
        p.error(f"--sessions {args.sessions}: expected at least 2 (one is held out)")
    from boombox.baselines import block_mask, mean_footprint
    from boombox.data import BoomboxData, split_indices

    t0 = time.perf_counter()
    data = BoomboxData(build(args))
    test_day = args.sessions - 1
    parts = split_indices(data, how="session", test=[test_day], fractions=(1.0, 0.0, 0.0))
    train = np.concatenate([parts["train"], parts["val"]])
    test = parts["test"]
    print(
        f"probe: box {args.seed}, days 0..{test_day - 1} train ({len(train)} drops), day {test_day} held out "
        f"({len(test)} drops); built in {time.perf_counter() - t0:.0f} s",
        flush=True,
    )
    ytr, ctr = targets(data, train)
    feats = pooled(data.features[np.sort(np.concatenate([train, test]))])
    order = {int(i): k for k, i in enumerate(np.sort(np.concatenate([train, test])))}
    xtr = feats[[order[int(i)] for i in train]]
    xte = feats[[order[int(i)] for i in test]]

    results: dict[str, Any] = {"settings": vars(args) | {"cache": str(args.cache), "json": str(args.json)}}
    t = time.perf_counter()
    poses, info = probe_ridge(xtr, ytr, ctr, xte, args.seed)
    results["ridge"] = score(data, test, poses=poses) | info | {"seconds": time.perf_counter() - t}
    t = time.perf_counter()
    masks, info = probe_cnn(data, train, test, args)
    results["cnn"] = score(data, test, masks=masks) | info | {"seconds": time.perf_counter() - t}
    centre = block_mask(data, 0.0, 0.0, 0.0, mean_footprint(data, train))
    results["centre"] = score(data, test, masks=[centre])

    print(f"\n{'probe':<8} {'centre err cm':>13} {'localization':>12} {'yaw err deg':>11} {'shape acc':>9} {'IoU':>6}")
    for name in ("ridge", "cnn", "centre"):
        r = results[name]

        def cell(v: Any, fmt: str, width: int) -> str:
            return f"{v:{width}{fmt}}" if v is not None else f"{'-':>{width}}"

        print(
            f"{name:<8} {cell(r['centre_error_cm_median'], '.1f', 13)} {cell(r['localization'], '.3f', 12)} "
            f"{cell(r['yaw_error_deg_median'], '.1f', 11)} {cell(r['shape_accuracy'], '.3f', 9)} "
            f"{cell(r['iou'], '.3f', 6)}"
        )
    print(f"({len(test)} held-out drops; total {time.perf_counter() - t0:.0f} s)")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
