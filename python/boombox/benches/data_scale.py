"""The data-scale curve of the pose network: one network (seed 0, the recipe's defaults, one split) trained
on seeded subsets of a data set's training drops and scored on its held-out test day, on the box's views
a bundle runs (``boombox.pose_eval.DEFAULT_VIEWS``); a table, a JSON and a figure. A benchmark, not a test.

    .venv/bin/python python/boombox/benches/data_scale.py --data DATA [--sizes 1575 3150 0]
        [--runs out/data_scale] [--test session_019] [--png out/data_scale/data_scale.png]

A size of 0 is every training drop. A run already complete in ``--runs`` (``n<size>/``) is reused;
the others are trained with ``boombox train`` on one CPU thread each, two at a time. ``--also RUN``
adds finished runs of other data sets with the same test day (a larger simulation); every run is
scored on the data set its run.json records.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")


def trained(run: Path) -> bool:
    """Whether ``run`` holds a finished training run."""
    path = run / "run.json"
    return path.exists() and "result" in json.loads(path.read_text())


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", type=Path, required=True, help="the data set (from `boombox dataset`)")
    p.add_argument("--sizes", type=int, nargs="+", default=[1575, 3150, 0], help="training drops (0: all)")
    p.add_argument("--runs", type=Path, default=Path("out/data_scale"), help="where the runs are kept")
    p.add_argument("--test", default="session_019", help="the held-out test day (default session_019)")
    p.add_argument("--epochs", type=int, default=40, help="epochs of each run (default 40)")
    p.add_argument("--png", type=Path, default=None, help="the figure (default RUNS/data_scale.png)")
    p.add_argument("--also", type=Path, nargs="*", default=[], help="finished runs of other data sets to add")
    args = p.parse_args()
    t0 = time.perf_counter()
    runs = {n: args.runs / f"n{n}" for n in args.sizes}
    todo = [n for n, run in runs.items() if not trained(run)]
    boombox = [sys.executable, "-m", "boombox.cli", "train", "--data", str(args.data), "--split", "session"]
    boombox += ["--test", args.test, "--seed", "0", "--split-seed", "0", "--epochs", str(args.epochs)]
    boombox += ["--threads", "1", "--no-progress"]
    for a in range(0, len(todo), 2):
        jobs = []
        for n in todo[a : a + 2]:
            run = runs[n]
            extra = ["--max-train-samples", str(n)] if n > 0 else []
            resume = ["--resume"] if (run / "checkpoints" / "last.ckpt").exists() else []
            args.runs.mkdir(parents=True, exist_ok=True)
            log = open(args.runs / f"n{n}.log", "w")  # noqa: SIM115
            jobs.append(
                (n, log, subprocess.Popen([*boombox, "--out", str(run), *extra, *resume], stdout=log, stderr=log))
            )
        for n, log, job in jobs:
            if job.wait() != 0:
                print(f"training on {n} drops failed: see {args.runs / f'n{n}.log'}", file=sys.stderr)
                return 1
            log.close()
    from boombox.evaluate import evaluate_runs

    rows = []
    for run in [*runs.values(), *args.also]:
        record = json.loads((run / "run.json").read_text())
        result = evaluate_runs([run], record["data"]["root"], split="test", baselines=False, progress=False)
        name = next(k for k in result["results"] if k.startswith("pose network"))
        summary = result["results"][name]["all"]
        rows.append(
            {"train_samples": record["train_samples"], "run": str(run), "data": record["data"]["key"]} | summary
        )
    rows.sort(key=lambda r: r["train_samples"])
    print(f"{'training drops':>14} {'IoU':>6} {'loc':>6} {'centre cm':>10} {'yaw deg':>8} {'shape acc':>9}")
    for r in rows:
        print(
            f"{r['train_samples']:>14} {r['iou']:>6.3f} {r['localization']:>6.3f} {r['centre_error_cm_median']:>10.2f} "
            f"{r['yaw_error_deg_median']:>8.1f} {r['shape_accuracy']:>9.3f}"
        )
    print(f"({rows[0]['n']} held-out drops of {args.test}; {time.perf_counter() - t0:.0f} s)")
    args.runs.mkdir(parents=True, exist_ok=True)
    (args.runs / "data_scale.json").write_text(json.dumps(rows, indent=2))
    png = args.png or args.runs / "data_scale.png"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [r["train_samples"] for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    for ax, key, label in (
        (axes[0], "centre_error_cm_median", "median centre error, cm"),
        (axes[1], "localization", "localization (paper's criterion)"),
        (axes[2], "iou", "IoU of the drawn mask"),
    ):
        ax.plot(x, [r[key] for r in rows], "o-")
        ax.set_xscale("log")
        ax.set_xticks(x, [str(v) for v in x])
        ax.minorticks_off()
        ax.set(xlabel="training drops", ylabel=label)
        ax.grid(alpha=0.3)
    fig.suptitle(f"pose network (1 net, 2 views, {args.epochs} epochs) on held-out {args.test}", fontsize=9)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
