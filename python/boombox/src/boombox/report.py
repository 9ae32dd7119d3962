"""The results page (``boombox report``): ``README.md`` and its PNG figures from what ``boombox
experiment`` (``experiment.json``, ``ablations.json``) and ``boombox transfer`` (``transfer.json``)
wrote. Every table is mean ± SEM over the seeds; every figure's caption says the command that made
its numbers, the data fingerprint, the epochs and how long it took.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from boombox.experiment import MAIN, METRICS, write_json

#: Column titles of the metrics.
TITLES = {
    "iou": "IoU",
    "localization": "localization",
    "centre_error_cm_median": "centre cm",
    "yaw_error_deg_median": "yaw °",
    "shape_accuracy": "shape acc",
}
#: Decimals of each metric in the tables.
DECIMALS = {"iou": 3, "localization": 3, "centre_error_cm_median": 2, "yaw_error_deg_median": 1, "shape_accuracy": 3}
#: The split names on the page.
SPLIT_TITLES = {"random": "random 80/10/10 split (the paper's)", "day": "held-out day"}


class ReportError(ValueError):
    """Inputs the report cannot be made from."""


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def cell(value: Mapping[str, Any] | None, metric: str) -> str:
    """``mean ± sem`` of one aggregated metric ("-" where there is none)."""
    if value is None or value.get("mean") is None or (isinstance(value["mean"], float) and math.isnan(value["mean"])):
        return "-"
    d = DECIMALS[metric]
    text = f"{value['mean']:.{d}f}"
    return text if value.get("sem") is None else f"{text} ± {value['sem']:.{d}f}"


def table(rows: Mapping[str, Mapping[str, Any]], *, shape: str = "all", bold: str | None = None) -> str:
    """A Markdown table of ``{method: {shape: {metric: mean_sem}}}`` rows."""
    head = "| method | " + " | ".join(TITLES[m] for m in METRICS) + " | seeds |"
    lines = [head, "|" + "---|" * (len(METRICS) + 2)]
    for method, shapes in rows.items():
        s = shapes.get(shape)
        if s is None:
            continue
        seeds = max((s[m]["n"] for m in METRICS if isinstance(s.get(m), dict)), default=0)
        name = f"**{method}**" if method == bold else method
        lines.append(f"| {name} | " + " | ".join(cell(s.get(m), m) for m in METRICS) + f" | {seeds} |")
    return "\n".join(lines)


def _methods(split: Mapping[str, Any]) -> dict[str, Any]:
    """The main table's methods of a split: the network, its retrained variants (not the one-shape and
    data-scale ones, which have their own sections) and the baselines, in that order."""
    rows: dict[str, Any] = {}
    for variant, v in split.items():
        if variant.startswith(("shape ", "train ")):
            continue
        for method, shapes in v["summary"].items():
            if variant == MAIN or method == variant:
                rows[method] = shapes
    return dict(sorted(rows.items(), key=lambda kv: (kv[0] != MAIN, kv[0] not in split)))


def beats_baselines(variants: Mapping[str, Any]) -> list[str]:
    """The ways the main network does not beat a baseline of its split on mean IoU, localization (higher)
    or centre error (lower): empty where it beats them all."""
    rows = variants[MAIN]["summary"]
    net = rows[MAIN]["all"]
    misses = []
    for method, shapes in rows.items():
        if method == MAIN:
            continue
        base = shapes["all"]
        for metric, higher in (("iou", True), ("localization", True), ("centre_error_cm_median", False)):
            a, b = net[metric]["mean"], base[metric]["mean"]
            if b is None:
                continue
            if a is None or (a <= b if higher else a >= b):
                misses.append(f"{TITLES[metric]} against {method}")
    return misses


def _caption(command: str | None, fingerprint: str, epochs: Any, seconds: float | None, extra: str = "") -> str:
    took = "" if seconds is None else f"; took {seconds / 60:.1f} min"
    cmd = f"`{command}`" if command else "(command not recorded)"
    return f"*{cmd}; data {fingerprint[:16]}; {epochs} epochs{took}{extra}.*"


def bar_chart(splits: Mapping[str, Mapping[str, Any]], path: Path) -> Path:
    """Bars of IoU, localization and centre error per method and split, with SEM error bars."""
    plt = _plt()
    metrics = ("iou", "localization", "centre_error_cm_median")
    fig, axes = plt.subplots(len(splits), 3, figsize=(13, 3.6 * len(splits)), squeeze=False)
    for row, (split, variants) in enumerate(splits.items()):
        rows = _methods(variants)
        names = [n for n in rows if "mean image" not in n]
        for col, metric in enumerate(metrics):
            ax = axes[row][col]
            means = [rows[n]["all"][metric]["mean"] or 0.0 for n in names]
            sems = [rows[n]["all"][metric]["sem"] or 0.0 for n in names]
            colours = ["tab:blue" if n in variants else "0.6" for n in names]
            ax.barh(range(len(names)), means, xerr=sems, color=colours, capsize=3)
            ax.set_yticks(range(len(names)), names if col == 0 else [""] * len(names), fontsize=8)
            ax.invert_yaxis()
            ax.set_title(f"{SPLIT_TITLES.get(split, split)}: {TITLES[metric]}", fontsize=9)
            ax.grid(axis="x", alpha=0.3)
    fig.suptitle("pose network (blue) against the baselines (grey): mean ± SEM over seeds", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def _save(fig: Any, path: Path, *, dpi: int = 110) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    _plt().close(fig)
    return path


def shape_transfer(split: Mapping[str, Any], path: Path) -> tuple[Path, list[str]] | None:
    """A heat map of the IoU of each one-shape model (rows) on each test shape (columns), with the mixed
    model's row; None without ``shape`` variants."""
    models = [v for v in split if v.startswith("shape ")]
    if not models:
        return None
    plt = _plt()
    shapes = sorted({s for s in split[MAIN]["summary"][MAIN] if s != "all"})
    rows = [*models, MAIN]
    grid = np.array(
        [[split[m]["summary"][m].get(s, {}).get("iou", {}).get("mean") or 0.0 for s in shapes] for m in rows]
    )
    fig, ax = plt.subplots(figsize=(6, 3.2))
    im = ax.imshow(grid, cmap="viridis", vmin=0, vmax=max(0.05, float(grid.max())))
    for i in range(len(rows)):
        for j in range(len(shapes)):
            ax.text(
                j, i, f"{grid[i, j]:.3f}", ha="center", va="center", color="w" if grid[i, j] < grid.max() * 0.6 else "k"
            )
    ax.set_xticks(range(len(shapes)), [f"test:\n{s}" for s in shapes], fontsize=8)
    ax.set_yticks(
        range(len(rows)), [("trained on " + m[6:]) if m != MAIN else "mixed shapes" for m in rows], fontsize=8
    )
    fig.colorbar(im, ax=ax, label="IoU")
    ax.set_title("shape transfer (held-out day, mean over seeds)", fontsize=9)
    fig.tight_layout()
    return _save(fig, path), shapes


def training_curves(runs: Sequence[tuple[str, Path]], path: Path) -> Path:
    """Validation IoU and training loss per epoch of runs (label, run dir), read from their CSV logs."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.8))
    for label, run in runs:
        logs = sorted((run / "csv").glob("version_*/metrics.csv"))
        if not logs:
            continue
        val: dict[int, float] = {}
        loss: dict[int, float] = {}
        for log in logs:
            with log.open() as f:
                for row in csv.DictReader(f):
                    e = int(row["epoch"])
                    if row.get("val_iou"):
                        val[e] = float(row["val_iou"])
                    if row.get("train_loss_epoch"):
                        loss[e] = float(row["train_loss_epoch"])
        a.plot(sorted(val), [val[e] for e in sorted(val)], label=label)
        b.plot(sorted(loss), [loss[e] for e in sorted(loss)], label=label)
    a.set(xlabel="epoch", ylabel="validation IoU")
    b.set(xlabel="epoch", ylabel="training loss (epoch mean)")
    a.legend(fontsize=7)
    a.grid(alpha=0.3)
    b.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def scale_points(split: Mapping[str, Any], source: str) -> list[tuple[int, Any, str]]:
    """(training drops, the scores over seeds, ``source``) of a split's ``train N`` variants and main run."""
    points = []
    for variant, v in split.items():
        if variant.startswith("train ") or variant == MAIN:
            n = int(np.mean([s["train_samples"] for s in v["seeds"].values()]))
            points.append((n, v["summary"][variant]["all"], source))
    return points


def same_test_days(split: Mapping[str, Any], other: Mapping[str, Any]) -> None:
    """Raises ``ReportError`` unless each seed of ``other``'s main run holds out the day and the number of
    test drops that ``split``'s does (the condition for one curve over both)."""
    ours, theirs = split[MAIN]["seeds"], other[MAIN]["seeds"]
    if set(ours) != set(theirs):
        raise ReportError(f"the scale experiment's seeds {sorted(theirs)} differ from the experiment's {sorted(ours)}")
    for seed in ours:
        a, b = ours[seed], theirs[seed]
        na, nb = (x["results"][MAIN]["all"]["n"] for x in (a, b))
        if a["test"] != b["test"] or na != nb:
            raise ReportError(
                f"seed {seed}: the scale experiment holds out {b['test']} ({nb} drops), the experiment "
                f"{a['test']} ({na} drops); run it with --held-out-days naming the experiment's days"
            )


def data_scale(points: Sequence[tuple[int, Any, str]], path: Path) -> Path | None:
    """IoU and centre error against training drops (``scale_points``; each source its own marker)."""
    if len(points) < 2:
        return None
    points = sorted(points, key=lambda p: p[0])
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    ns = [p[0] for p in points]
    for ax, metric in ((a, "iou"), (b, "centre_error_cm_median")):
        means = [p[1][metric]["mean"] for p in points]
        sems = [p[1][metric]["sem"] or 0.0 for p in points]
        ax.plot(ns, means, color="tab:blue", lw=1)
        for k, source in enumerate(dict.fromkeys(p[2] for p in points)):
            pick = [i for i, p in enumerate(points) if p[2] == source]
            ax.errorbar(
                [ns[i] for i in pick],
                [means[i] for i in pick],
                yerr=[sems[i] for i in pick],
                marker="os^"[k % 3],
                ls="none",
                capsize=3,
                color="tab:blue",
                label=source,
            )
        ax.set_xscale("log")
        ax.set_xticks(ns, [f"{n:,}" for n in ns], fontsize=7)
        ax.minorticks_off()
        ax.set(xlabel="training drops", ylabel=TITLES[metric])
        ax.grid(alpha=0.3)
    if len({p[2] for p in points}) > 1:
        a.legend(fontsize=7)
    fig.suptitle("held-out day: scores against training drops (mean ± SEM over seeds)", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def _mean_of(v: Any) -> float:
    """A number, or the mean of a ``mean_sem`` record (merged over seeds)."""
    return float(v["mean"]) if isinstance(v, Mapping) else float(v)


def _pm(v: Any, fmt: str) -> str:
    """A number, or a ``mean_sem`` record as 'mean ± SEM'."""
    if not isinstance(v, Mapping):
        return format(float(v), fmt)
    if v["mean"] is None:
        return "-"
    return format(v["mean"], fmt) + ("" if v["sem"] is None else " ± " + format(v["sem"], fmt.lstrip("+")))


def shift_plot(shifts: Mapping[str, Any], path: Path, *, seeds: int) -> Path:
    """The predicted centre's move along each pair's axis against the shift: the mean over the seeds'
    networks with its SEM over them (the SEM over the drops where one seed's network is given)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.8))
    for name, pair in shifts["pairs"].items():
        rows = pair["rows"]
        means = [r["move_cm_mean"] for r in rows]
        ax.errorbar(
            [_mean_of(r["shift_ms"]) for r in rows],
            [_mean_of(m) for m in means],
            yerr=[
                (m["sem"] or 0.0) if isinstance(m, Mapping) else r["move_cm_sem"]
                for m, r in zip(means, rows, strict=True)
            ],
            marker="o",
            capsize=3,
            label=f"{name} (+: towards {pair['towards']}, along {pair['axis']})",
        )
    ax.axhline(0, color="0.6", lw=1)
    ax.set(xlabel="shift of each mic of the pair, ms", ylabel="mean move of the predicted centre, cm")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    drops = shifts["drops"]
    drops = sum(drops) if isinstance(drops, list) else drops * seeds
    ax.set_title(f"channel shifts at test time ({seeds} networks, {drops} held-out drops in all)", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def tsne_plot(embedding: Mapping[str, Any], path: Path) -> Path:
    """The t-SNE of the hidden layer, hue = the true centre's angle, saturation = its distance from the centre."""
    from matplotlib.colors import hsv_to_rgb

    plt = _plt()
    xy = np.asarray(embedding["embedding"])
    x, y = np.asarray(embedding["x"]), np.asarray(embedding["y"])
    hue = (np.arctan2(y, x) / (2 * np.pi)) % 1.0
    dist = np.hypot(x, y)
    sat = np.clip(dist / max(float(dist.max()), 1e-9), 0, 1)
    colours = hsv_to_rgb(np.stack([hue, sat, np.full_like(hue, 0.9)], axis=1))
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.4), gridspec_kw={"width_ratios": [2.2, 1]})
    a.scatter(xy[:, 0], xy[:, 1], c=colours, s=10, edgecolors="0.3", linewidths=0.2)
    a.set_xticks([])
    a.set_yticks([])
    a.set_title(f"t-SNE of the last hidden layer ({embedding['hidden_units']} units), held-out drops", fontsize=9)
    b.scatter(x * 100, y * 100, c=colours, s=10, edgecolors="0.3", linewidths=0.2)
    b.set_aspect("equal")
    b.set(xlabel="x cm", ylabel="y cm")
    b.set_title("the same drops' true centres in the bin (the key)", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def qualitative_grid(run: Path, data_root: Path, indices: Sequence[int], path: Path, *, views: int) -> Path:
    """Rows of drops: their features (four mics), the predicted and the true RGB and depth."""
    import torch

    import boombox_rs
    from boombox.data import BoomboxData
    from boombox.pose_eval import pose_ensemble
    from boombox.pose_training import load_features
    from boombox.runs import read_run

    plt = _plt()
    data = BoomboxData(data_root)
    ensemble = pose_ensemble([run], [read_run(run)], data.box, views=views)
    idx = np.asarray(indices, dtype=np.int64)
    with torch.no_grad():
        outputs = ensemble(load_features(data, idx, ensemble.frames)).numpy()
    titles = ["features (mics 0-3, first 32 frames)", "predicted RGB", "true RGB", "predicted depth", "true depth"]
    fig, axes = plt.subplots(len(idx), 5, figsize=(12, 2.4 * len(idx)), squeeze=False)
    for r, (i, out) in enumerate(zip(idx, outputs, strict=True)):
        drawn = boombox_rs.render_pose(np.ascontiguousarray(out, dtype=np.float32), box=data.box)
        feats = np.asarray(data.features[int(i)])[:, :, : ensemble.frames]
        panels = [
            np.concatenate(list(feats[:, ::-1, :]), axis=1),
            drawn["rgb"],
            np.asarray(data.rgb[int(i)]),
            drawn["depth"],
            np.asarray(data.depth[int(i)]),
        ]
        # Depth shown over the readings (the camera's missing pixels read 0).
        seen = np.concatenate([np.ravel(p[p > 0]) for p in (panels[3], panels[4])])
        lo, hi = (float(np.percentile(seen, 0.5)), float(np.percentile(seen, 99.5))) if seen.size else (0.0, 1.0)
        for c, img in enumerate(panels):
            ax = axes[r][c]
            if c == 0:
                ax.imshow(img, cmap="magma", aspect="auto", vmin=0, vmax=1)
            elif c in (3, 4):
                ax.imshow(img, cmap="viridis_r", vmin=lo, vmax=hi)
            else:
                ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(titles[c], fontsize=8)
        s = data.samples[int(i)]
        axes[r][0].set_ylabel(f"{s['shape']}\n{s['session']}", fontsize=7)
    fig.tight_layout()
    # The camera's images are noisy, which PNG keeps at full size: a lower resolution keeps the page light.
    return _save(fig, path, dpi=64)


def _held_out(run: Path) -> np.ndarray:
    from boombox.runs import read_run

    return read_run(run)["split"]["test"]


def make_report(
    experiment: Path,
    out: Path,
    *,
    transfer: Path | None = None,
    scale: Path | None = None,
    command: str | None = None,
) -> Path:
    """Writes ``OUT/README.md`` and its figures; the page's path. ``scale``: an experiment on a larger data
    set of the same box holding out the same days, whose runs extend the data-scale curve."""
    exp_file = experiment / "experiment.json"
    if not exp_file.exists():
        raise ReportError(f"{exp_file} does not exist: run `boombox experiment --out {experiment}` first")
    exp = json.loads(exp_file.read_text())
    abl_file = experiment / "ablations.json"
    ablations = json.loads(abl_file.read_text()) if abl_file.exists() else None
    fingerprint = exp["data"]["data_fingerprint"]
    epochs = exp["options"]["epochs"]
    seeds = exp["options"]["seeds"]
    figures = out / "figures"
    out.mkdir(parents=True, exist_ok=True)

    def seconds(variant: Mapping[str, Any]) -> float:
        return float(sum((s.get("train_s") or 0.0) + (s.get("evaluate_s") or 0.0) for s in variant["seeds"].values()))

    lines = [
        "# Results",
        "",
        "The paper's comparisons on the project's own (simulated) data: the pose network against the baselines on "
        "the paper's random split and on a held-out day, variants and ablations that show what the network "
        "listens to, and a box the model never heard. Every table is mean ± SEM (standard error of the mean) "
        f"over seeds {', '.join(map(str, seeds))}; each seed draws its own split (the held-out day: seed k holds "
        "out the (k+1)-th last day). Centre and yaw errors are medians over the test drops, then averaged over "
        "seeds; IoU is of the drawn block's mask against the label's, localization the paper's criterion.",
        "",
        f"Data: {exp['data']['samples']:,} drops of {exp['data']['days']} simulated days (data fingerprint "
        f"`{fingerprint[:16]}`). Compute: the 2-core development machine, no GPU; every run trains **{epochs} "
        "epochs** (the shipped model trains 40 on twice the days; `models/README.md`), so these numbers sit "
        "below the shipped model's. The paper's image networks need an accelerator for their 150 epochs and "
        "were not trained for this page: their rows are absent, not zero.",
        "",
        "Reproduce: `make results` (the commands below, in order).",
        "",
    ]
    for split, variants in exp["splits"].items():
        main = variants[MAIN]
        lines += [
            f"## {SPLIT_TITLES.get(split, split).capitalize()}",
            "",
            f"Test drops per seed: {', '.join(str(s['results'][MAIN]['all']['n']) for s in main['seeds'].values())}"
            + (
                "; held-out days " + ", ".join(str(s["test"][0]) for s in main["seeds"].values())
                if split == "day"
                else ""
            )
            + f"; training drops per seed: {', '.join(str(s['train_samples']) for s in main['seeds'].values())}.",
            "",
            table(_methods(variants), bold=MAIN),
            "",
        ]
        misses = beats_baselines(variants)
        lines += [
            "The pose network beats every baseline on IoU, localization and centre error on this split."
            if not misses
            else "The pose network does **not** beat every baseline: " + "; ".join(misses) + ".",
            "",
        ]
        shapes = sorted(s for s in main["summary"][MAIN] if s != "all")
        lines += [
            "By shape (the mixed-shape network):",
            "",
            table({f"{MAIN}: {s}": {"all": main["summary"][MAIN][s]} for s in shapes}),
            "",
        ]
    bars = bar_chart(exp["splits"], figures / "main_bars.png")
    total = sum(seconds(v) for s in exp["splits"].values() for v in s.values())
    lines += [
        f"![bars]({bars.relative_to(out)})",
        "",
        _caption(exp.get("command"), fingerprint, epochs, total, " in all, every run's training and scoring summed"),
        "",
    ]

    # Shape models and transfer.
    for split, variants in exp["splits"].items():
        found = shape_transfer(variants, figures / f"shape_transfer_{split}.png")
        if found is None:
            continue
        path, shapes = found
        lines += [
            f"## One model per shape and shape transfer ({SPLIT_TITLES.get(split, split)})",
            "",
            "Each one-shape model trains and validates on one shape's drops only; its test split keeps every shape, so "
            "the diagonal is the one-shape model on its own shape and the rest is how it transfers.",
            "",
        ]
        rows = {}
        for v in [k for k in variants if k.startswith("shape ")] + [MAIN]:
            for s in shapes:
                rows[f"{'mixed' if v == MAIN else 'only ' + v[6:]} → test {s}"] = {"all": variants[v]["summary"][v][s]}
        lines += [table(rows), "", f"![shape transfer]({path.relative_to(out)})", ""]
        lines += [
            _caption(
                exp.get("command"),
                fingerprint,
                epochs,
                sum(seconds(variants[k]) for k in variants if k.startswith("shape ")),
            ),
            "",
        ]

    # Data scale.
    bigger = json.loads((scale / "experiment.json").read_text()) if scale is not None else None
    for split, variants in exp["splits"].items():
        points = scale_points(variants, f"{exp['data']['days']} days")
        more = (bigger or {}).get("splits", {}).get(split)
        if more is not None and bigger is not None:
            same_test_days(variants, more)
            points += scale_points(more, f"{bigger['data']['days']} days")
        scale_path = data_scale(points, figures / f"data_scale_{split}.png")
        if scale_path is None:
            continue
        lines += [f"## Data scale ({SPLIT_TITLES.get(split, split)})", ""]
        if more is not None and bigger is not None:
            lines += [
                f"Beyond the {exp['data']['days']} days, a data set of {bigger['data']['days']} days of the same box "
                "(its first days the same simulated days) holds out the same test day per seed, so every point is "
                "scored on the same test drops.",
                "",
            ]
        lines += [
            table({f"{n:,} training drops ({src})": {"all": p} for n, p, src in sorted(points, key=lambda q: q[0])}),
            "",
        ]
        (n_a, a, _), (n_b, b, _) = sorted(points, key=lambda q: q[0])[-2:]
        d_iou = b["iou"]["mean"] - a["iou"]["mean"]
        d_cm = b["centre_error_cm_median"]["mean"] - a["centre_error_cm_median"]["mean"]
        lines += [
            f"The last step, from {n_a:,} to {n_b:,} training drops, changes the IoU by {d_iou:+.3f} and the centre "
            f"error by {d_cm:+.2f} cm.",
            "",
            f"![data scale]({scale_path.relative_to(out)})",
            "",
        ]
        took = sum(seconds(variants[k]) for k in variants if k.startswith("train ") or k == MAIN)
        lines += [_caption(exp.get("command"), fingerprint, epochs, took, "; the largest point is the main run"), ""]
        if more is not None and bigger is not None:
            took = sum(seconds(more[k]) for k in more if k.startswith("train ") or k == MAIN)
            lines += [
                _caption(bigger.get("command"), bigger["data"]["data_fingerprint"], bigger["options"]["epochs"], took),
                "",
            ]

    # Ablations.
    if ablations is not None:
        lines += ["## Ablations", ""]
        for split, part in ablations["splits"].items():
            n = len(part["runs"])
            lines += [
                f"### {SPLIT_TITLES.get(split, split).capitalize()} ({n} seeds' networks, each on its own test split; "
                "mean ± SEM over the seeds)",
                "",
            ]
            lines += [
                "**Swapping opposite microphones at test time** (one network, one view, so that no symmetry is built "
                "in): scored against the original truth and against the mirrored truth, and how far the "
                "mirrored-back centre lies from the unswapped prediction (0 cm: the network is mirror-equivariant).",
                "",
                "| network | swap | mirror | IoU vs original truth | IoU vs mirrored truth | centre cm vs mirrored "
                "| mirrored back vs unswapped, cm |",
                "|---|---|---|---|---|---|---|",
            ]
            for net, swaps in part["mic swaps"].items():
                u = swaps["unswapped"]
                lines.append(
                    f"| {net} | none | - | {_pm(u['iou'], '.3f')} | - | {_pm(u['centre_error_cm_median'], '.2f')} | 0 |"
                )
                for name, sw in swaps["swaps"].items():
                    lines.append(
                        f"| {net} | {name} | {sw['mirror']} | {_pm(sw['original truth']['iou'], '.3f')} | "
                        f"{_pm(sw['mirrored truth']['iou'], '.3f')} | "
                        f"{_pm(sw['mirrored truth']['centre_error_cm_median'], '.2f')} | "
                        f"{_pm(sw['mirrored back vs unswapped, cm (median)'], '.2f')} |"
                    )
            lines.append("")
            shift = part["channel shifts"]
            path = shift_plot(shift, figures / f"channel_shifts_{split}.png", seeds=n)
            lines += [
                "**Shifting channels at test time** (the features recomputed from the stored audio; the shipped form "
                f"of the network, {shift['views']} views): one mic of an opposite pair delayed, the other advanced.",
                "",
                "| pair | shift samples | ms | move along the axis, cm (+: towards the advanced mic) "
                "| off the axis, cm | IoU |",
                "|---|---|---|---|---|---|",
            ]
            for name, pair in shift["pairs"].items():
                for r in pair["rows"]:
                    lines.append(
                        f"| {name} | {r['shift']} | {_mean_of(r['shift_ms']):.1f} | {_pm(r['move_cm_mean'], '+.2f')} | "
                        f"{_pm(r['off_axis_cm_mean'], '.2f')} | {_pm(r['scores']['iou'], '.3f')} |"
                    )
            lines += ["", f"![channel shifts]({path.relative_to(out)})", ""]
            tsne = tsne_plot(part["t-SNE"], figures / f"tsne_{split}.png")
            lines += [
                f"**t-SNE of the last hidden layer** of seed {part['t-SNE seed']}'s network (perplexity "
                f"{part['t-SNE']['perplexity']:.0f}; colour: hue = the true centre's angle about the bin's centre, "
                "saturation = its distance from it).",
                "",
                f"![t-SNE]({tsne.relative_to(out)})",
                "",
                f"*`boombox experiment` (ablations of {', '.join(part['runs'])}); data {fingerprint[:16]}; {epochs} "
                f"epochs; took {part['seconds'] / 60:.1f} min.*",
                "",
            ]

    # Qualitative grid and training curves of the first seed.
    first = str(seeds[0])
    for split, variants in exp["splits"].items():
        run = Path(variants[MAIN]["seeds"][first]["run"])
        test = _held_out(run)
        pick = test[np.linspace(0, len(test) - 1, 6).astype(int)]
        path = qualitative_grid(
            run, Path(exp["data"]["root"]), pick, figures / f"qualitative_{split}.png", views=exp["options"]["views"]
        )
        lines += [
            f"## Qualitative: {SPLIT_TITLES.get(split, split)} (seed {first}, six test drops evenly spaced)",
            "",
            f"![qualitative]({path.relative_to(out)})",
            "",
            f"*Drawn by `boombox report` from {run} (its poses rendered by `boombox_rs.render_pose`, the truth "
            f"the camera's images); data {fingerprint[:16]}; {epochs} epochs.*",
            "",
        ]
    curves = [
        (f"{split}, seed {s}", Path(v["run"]))
        for split, vs in exp["splits"].items()
        for s, v in vs[MAIN]["seeds"].items()
    ]
    path = training_curves(curves, figures / "training_curves.png")
    lines += [
        "## Training curves",
        "",
        f"![training curves]({path.relative_to(out)})",
        "",
        _caption(exp.get("command"), fingerprint, epochs, total),
        "",
    ]

    if transfer is not None:
        day = exp["splits"].get("day", {}).get(MAIN, {}).get("summary", {}).get(MAIN)
        lines += _transfer_section(transfer, out, figures, own_day=day)
    if command:
        lines += ["---", "", f"This page: `{command}`.", ""]
    page = out / "README.md"
    write_json(page, "\n".join(lines))
    return page


def _mean(rows: Mapping[str, Any], name: str, metric: str) -> float | None:
    value = rows.get(name, {}).get("all", {}).get(metric, {}).get("mean")
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else float(value)


def transfer_findings(t: Mapping[str, Any], own_day: Mapping[str, Any] | None = None) -> list[str]:
    """The unseen box's measurements in sentences: the gaps, what self-calibration and fine-tuning do
    (mean IoU and median centre error over seeds; ``own_day``: box 0's network on its own held-out day)."""
    new, unseen = t["new_box"], t["all_boxes"]

    def compare(rows_a: Mapping[str, Any], a: str, rows_b: Mapping[str, Any], b: str) -> str | None:
        ia, ib = _mean(rows_a, a, "iou"), _mean(rows_b, b, "iou")
        ca, cb = _mean(rows_a, a, "centre_error_cm_median"), _mean(rows_b, b, "centre_error_cm_median")
        if ia is None or ib is None or ca is None or cb is None:
            return None
        return (
            f"IoU {ia:.3f} against {ib:.3f} ({ia - ib:+.3f}), centre {ca:.2f} against {cb:.2f} cm ({ca - cb:+.2f} cm)"
        )

    found = []
    pairs = [
        (new, "box-0 model", new, "own model", "The model of box 0 on the new box, against the new box's own model"),
        (new, "all-box model", new, "own model", "The all-box model on the new box, against the new box's own model"),
        (new, "box-0 model", new, "centre of bin", "The model of box 0 on the new box, against the centre of the bin"),
    ]
    if own_day is not None:
        pairs.insert(
            2,
            (
                unseen,
                "unseen boxes",
                {"box 0": own_day},
                "box 0",
                "The gap: the all-box model on the unseen boxes, against box 0's model on box 0's own held-out day",
            ),
        )
    from boombox.transfer import CALIBRATIONS, TIMED, UNMIRRORED

    for rows, name, where in (
        (unseen, "unseen boxes", "on the unseen boxes"),
        (new, "all-box model", "on the new box"),
    ):
        pairs += [
            (
                rows,
                UNMIRRORED.format(name),
                rows,
                name,
                f"The all-box model trained without the box's mirrors {where} (against the default, mirrored)",
            ),
            (
                rows,
                TIMED.format(name),
                rows,
                UNMIRRORED.format(name),
                f"The timing branch {where} (against the same network without it, both unmirrored)",
            ),
        ]
    for calibration in CALIBRATIONS:
        for rows, name, where in (
            (new, "all-box model", "the all-box model on the new box"),
            (new, "box-0 model", "the box-0 model on the new box"),
            (unseen, "unseen boxes", "the all-box model on the unseen boxes"),
        ):
            pairs.append(
                (
                    rows,
                    f"{name}, self-calibrated ({calibration})",
                    rows,
                    name,
                    f"Self-calibration ({calibration}) of {where} (calibrated against as it is)",
                )
            )
    for rows_a, a, rows_b, b, text in pairs:
        said = compare(rows_a, a, rows_b, b)
        if said is not None:
            found.append(f"- {text}: {said}.")
    curve = t.get("finetune", {})
    if "0" in curve and len(curve) > 1:
        base = curve["0"]
        for n in [k for k in curve if k != "0"]:
            said = compare(curve[n], "fine-tuned", base, "fine-tuned")
            if said is not None:
                found.append(f"- Fine-tuning on {n} labelled drops, against none: {said}.")
    return found


def _calibration_lines(calibrations: Mapping[str, Any]) -> list[str]:
    """What self-calibration found per box (mean over the runs calibrated): the wave speed's ratio to the
    training data's and the gains (dB) per channel."""
    lines = []
    for name, kinds in calibrations.items():
        per_box: dict[str, dict[str, list[Any]]] = {}
        for kind, key in (("wave speed", "speed_ratio"), ("gains", "gains_db")):
            for boxes in kinds.get(kind, {}).values():
                for box, found in boxes.items():
                    per_box.setdefault(box, {}).setdefault(key, []).append(found[key])
        parts = []
        for box, found in per_box.items():
            said = [f"box {box}:"]
            if found.get("speed_ratio"):
                said.append(f"wave speed x {np.mean(found['speed_ratio']):.3f}")
            if found.get("gains_db"):
                gains = np.mean(np.asarray(found["gains_db"], dtype=float), axis=0)
                said.append("gains " + " / ".join(f"{g:+.1f}" for g in gains) + " dB")
            parts.append(" ".join(said))
        if parts:
            lines.append(f"- Self-calibration of {name} found (mean over its runs): " + "; ".join(parts) + ".")
    return [*lines, ""] if lines else []


def _transfer_section(
    transfer: Path, out: Path, figures: Path, *, own_day: Mapping[str, Any] | None = None
) -> list[str]:
    t = json.loads((transfer / "transfer.json").read_text())
    new = t["new_box"]
    rows = {k: v for k, v in new.items() if isinstance(v, dict)}
    fp = t["new_box_data"]["data_fingerprint"]
    epochs = t["options"]["epochs"]
    lines = [
        "## A box never heard in training",
        "",
        f"The new box's held-out day {new['test_day']} ({new['test_drops']} drops; its other days, "
        f"{new['labelled_pool']} labelled training drops, are the pool its own model and fine-tuning draw from). "
        f"The all-box model trains on {t['all_boxes']['train_samples']:,} drops of other simulated boxes "
        "(sensors, materials and mic placement drawn per box seed). Self-calibration, from the new box's own "
        "unlabelled test drops against 2,000 of the model's training drops: *gains*, each channel's gain matched "
        "to the training data's median level; *wave speed*, the audio time-scaled (the service's resampler) so "
        "that the spread (interquartile range) of the first impact's GCC-PHAT delays across the opposite mic "
        "pairs matches the training data's; *both*. *No mirror*: the all-box model trained without the box's "
        "mirrored copies (one view); *timing branch*: the same with the mic pairs' GCC-PHAT delays and peaks as a "
        "second input (`boombox train --timing`).",
        "",
        table(rows),
        "",
        f"Unseen box seeds {', '.join(map(str, t['all_boxes']['test_boxes']))}, all their days:",
        "",
        table({k: v for k, v in t["all_boxes"].items() if isinstance(v, dict)}),
        "",
        *_calibration_lines(t.get("calibrations", {})),
        "What the measurements say (means over seeds):",
        "",
        *transfer_findings(t, own_day),
        "",
    ]
    curve = t.get("finetune", {})
    if curve:
        plt = _plt()
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
        for kind, colour in (("fine-tuned", "tab:blue"), ("from scratch", "tab:orange")):
            ns = [int(n) for n in curve if kind in curve[n]]
            for ax, metric in ((a, "iou"), (b, "centre_error_cm_median")):
                means = [curve[str(n)][kind]["all"][metric]["mean"] for n in ns]
                sems = [curve[str(n)][kind]["all"][metric]["sem"] or 0.0 for n in ns]
                ax.errorbar(ns, means, yerr=sems, marker="o", capsize=3, color=colour, label=kind)
        for ax, metric in ((a, "iou"), (b, "centre_error_cm_median")):
            own = rows["own model"]["all"][metric]["mean"]
            ax.axhline(own, color="tab:green", ls="--", label=f"own model ({new['labelled_pool']} drops)")
            ax.set(xlabel="labelled drops of the new box", ylabel=TITLES[metric])
            ax.set_xscale("symlog", linthresh=25)
            ticks = sorted(int(n) for n in curve)
            ax.set_xticks(ticks, [str(n) for n in ticks])
            ax.minorticks_off()
            ax.grid(alpha=0.3)
        a.legend(fontsize=7)
        fig.suptitle("fine-tuning the all-box model on N labelled drops of the new box (mean ± SEM)", fontsize=9)
        fig.tight_layout()
        path = _save(fig, figures / "finetune.png")
        table_rows = {}
        for n, kinds in curve.items():
            for kind, v in kinds.items():
                table_rows[f"N = {n}, {kind}"] = v
        lines += [
            "Fine-tuning curve (N = 0 is the all-box model as it is):",
            "",
            table(table_rows),
            "",
            f"![fine-tuning]({path.relative_to(out)})",
            "",
        ]
    lines += [
        _caption(
            t.get("command"),
            fp,
            epochs,
            t.get("train_s"),
            f" training its {len(t['options']['seeds'])} x (4 + {2 * len(t['options']['finetune'])}) runs; "
            f"fine-tuning {t['options']['finetune_epochs']} epochs; its last pass (scoring, reusing the runs) "
            f"{(t.get('elapsed_s') or 0.0) / 60:.1f} min",
        ),
        "",
    ]
    return lines
