"""Evaluation: the mask rule on the labels, boombox_rs.evaluate per sample with the Rust shape guess and yaw
period, the baselines, the pose network's ensemble with its uncertainty report and reliability figure, the
table, JSON and the command."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from fixtures_train import shared_dataset, shared_run

import boombox_rs
from boombox.baselines import (
    average_box,
    baseline_masks,
    block_mask,
    mean_footprint,
    nearest_neighbours,
    tdoa_points,
)
from boombox.cli import main
from boombox.data import BoomboxData
from boombox.evaluate import evaluate_runs, format_table, label_mask_iou, mean_label, summarize, to_json
from boombox.pose_eval import (
    calibrate,
    fit_variance_scale,
    format_uncertainty,
    plot_reliability,
    pose_ensemble,
    predict_pose,
    reliability,
    uncertainty_report,
)
from boombox.runs import read_run
from boombox.scoring import THRESHOLD_FRACTIONS, Evaluator, MaskRule, calibrate_thresholds

os.environ.setdefault("OMP_NUM_THREADS", "1")
torch.set_num_threads(1)

#: Every baseline of ``boombox.baselines``, as ``evaluate_runs`` names them.
BASELINES = [
    "centre of bin",
    "average box",
    "random training image",
    "nearest neighbour",
    "tdoa",
    "mean image (rgb)",
    "mean image (depth)",
]


def test_the_rule_calibrated_on_the_labels_reproduces_the_label_masks(data: BoomboxData) -> None:
    everything = np.arange(len(data))
    thresholds = calibrate_thresholds(data, everything)
    rule = MaskRule.from_manifest(data.manifest, **thresholds)
    ious = label_mask_iou(data, rule, everything)
    assert ious["rgb"] > 0.85 and ious["depth"] > 0.9, ious
    # A threshold far off (the floor's own noise, or beyond the block) does markedly worse.
    low = MaskRule.from_manifest(data.manifest, rgb_threshold=10.0, depth_threshold_mm=1.0)
    assert label_mask_iou(data, low, everything)["rgb"] < ious["rgb"] - 0.2
    # Network-output form and uint8 form give the same mask.
    image = np.asarray(data.rgb[0])
    as_output = image.transpose(2, 0, 1)[None].astype(np.float32) / 255.0
    np.testing.assert_array_equal(rule.mask(as_output, "rgb")[0], rule.mask_rgb(image))
    with pytest.raises(ValueError, match="target must be 'rgb' or 'depth', got 'ir'"):
        rule.mask(as_output, "ir")


def _first(data: BoomboxData, shape: str, standing: bool | None = None) -> int:
    """The first sample of ``shape`` (lying flat, or standing on its end when ``standing``)."""
    for i, s in enumerate(data.samples):
        face = s["truth"]["face_up"]
        if s["shape"] == shape and not s["truth"]["leaning"] and (standing is None or (face[1] == "x") == standing):
            return i
    raise AssertionError(f"the shared data set has no {shape} (standing {standing})")


def test_label_masks_score_perfectly_and_shapes_come_from_the_rust_guess(data: BoomboxData) -> None:
    everything = np.arange(len(data))
    evaluator = Evaluator(data)
    assert evaluator.blocks == data.box.blocks and evaluator.camera == data.box.camera
    records = [evaluator.score(np.asarray(data.mask[i]), int(i)) for i in everything]
    assert all(r["iou"] == 1.0 and r["localized"] for r in records)
    assert np.median([r["centre_error_cm"] for r in records]) < 0.5
    # The shape of a mask's rectangle, told by boombox_rs.guess_shape against the box's blocks.
    for r in records[:10]:
        pose = boombox_rs.pose_from_mask(np.asarray(data.mask[r["index"]]), camera=data.camera)
        guess = boombox_rs.guess_shape(pose["length"], pose["width"], blocks=data.box.blocks)
        assert r["shape_pred"] == guess["shape"]
    summary = summarize(records)
    assert summary["all"]["n"] == len(data) and summary["all"]["shape_accuracy"] > 0.7
    # The yaw period of each truth is the Rust one of its shape and face up: a cube's is a quarter turn
    # whatever face it rests on, a cuboid's a half turn lying and a quarter turn standing on its end.
    for i, s in enumerate(data.samples):
        want = boombox_rs.yaw_period(s["shape"], s["truth"]["face_up"], blocks=data.box.blocks)
        assert evaluator.truth(i)[1] == want
        assert evaluator.truth(i)[0] == pytest.approx({k: s["truth"][k] for k in ("x", "y", "yaw")})
    cubes = [i for i, s in enumerate(data.samples) if s["shape"] == "cube"]
    assert len({data.samples[i]["truth"]["face_up"] for i in cubes}) > 1
    assert all(evaluator.truth(i)[1] == pytest.approx(math.pi / 2) for i in cubes)
    assert evaluator.truth(_first(data, "large_cuboid", standing=False))[1] == pytest.approx(math.pi)
    assert evaluator.truth(_first(data, "small_cuboid", standing=False))[1] == pytest.approx(math.pi)
    assert evaluator.truth(_first(data, "small_cuboid", standing=True))[1] == pytest.approx(math.pi / 2)
    # An empty prediction is scored as missed.
    missed = evaluator.score(np.zeros_like(np.asarray(data.mask[0])), 0)
    assert missed["iou"] == 0.0 and not missed["detected"] and missed["shape_pred"] is None


def test_the_evaluator_reads_the_blocks_of_the_box_it_is_given(data: BoomboxData) -> None:
    # A box whose small cuboid has a square cross-section... of 5 x 5 cm: lying flat it is square too.
    square = boombox_rs.BoxDescription.from_dict(
        data.box.to_dict() | {"blocks": data.box.to_dict()["blocks"] | {"small_cuboid": [0.05, 0.05, 0.025]}}
    )
    lying = next(
        i for i, s in enumerate(data.samples) if s["shape"] == "small_cuboid" and s["truth"]["face_up"][1] == "z"
    )
    assert Evaluator(data).truth(lying)[1] == pytest.approx(math.pi)
    assert Evaluator(data, box=square).truth(lying)[1] == pytest.approx(math.pi / 2)


def test_without_a_truth_pose_the_label_mask_and_the_guessed_face_give_the_period(
    data: BoomboxData, tmp_path: Path
) -> None:
    # The same data set as a recording without truth would have it: samples with neither truth nor shape.
    root = tmp_path / "no_truth"
    root.mkdir()
    for name in ("features", "audio", "rgb", "depth", "mask"):
        (root / f"{name}.npy").symlink_to(data.root / f"{name}.npy")
    shutil.copy(data.root / "manifest.json", root / "manifest.json")
    (root / "samples.jsonl").write_text(
        "".join(json.dumps(s | {"truth": None, "shape": None}) + "\n" for s in data.samples)
    )
    recorded = BoomboxData(root)
    evaluator = Evaluator(recorded)
    cube, lying = _first(data, "cube"), _first(data, "large_cuboid", standing=False)
    for i, period in ((cube, math.pi / 2), (lying, math.pi)):
        pose, got = evaluator.truth(i)
        label = boombox_rs.pose_from_mask(np.asarray(data.mask[i]), camera=data.camera)
        assert got == pytest.approx(period) and pose == {k: pytest.approx(label[k]) for k in ("x", "y", "yaw")}
        truth = data.samples[i]["truth"]
        assert math.hypot(pose["x"] - truth["x"], pose["y"] - truth["y"]) < 0.005
        record = evaluator.score(np.asarray(data.mask[i]), i)
        assert record["iou"] == 1.0 and record["shape"] is None and record["shape_correct"] is None


def test_baselines(data: BoomboxData) -> None:
    train, held_out = np.arange(0, len(data), 2), np.arange(1, len(data), 2)
    length, width = mean_footprint(data, train)
    # The mean of cubes, small and large cuboids (2.5 x 2.5, 5 x 2.5 and 10 x 2.5 cm).
    assert 0.025 < length < 0.1 and 0.02 < width < 0.035
    centre = block_mask(data, 0.0, 0.0, 0.0, (length, width))
    ys, xs = np.nonzero(centre)
    assert abs(xs.mean() - 63.5) < 1.5 and abs(ys.mean() - 63.5) < 1.5 and 100 < centre.sum() < 2000
    drawn = boombox_rs.pose_from_mask(centre, camera=data.camera)
    assert drawn["length"] == pytest.approx(length, abs=0.003) and drawn["width"] == pytest.approx(width, abs=0.003)
    # A block drawn beyond the walls is kept on the floor, whole: its long side along x at yaw 0, along y
    # at a quarter turn.
    g = data.geometry
    for yaw, (half_x, half_y) in ((0.0, (length / 2, width / 2)), (math.pi / 2, (width / 2, length / 2))):
        corner = boombox_rs.pose_from_mask(block_mask(data, 1.0, -1.0, yaw, (length, width)), camera=data.camera)
        assert corner["x"] == pytest.approx(g.length / 2 - half_x, abs=0.005)
        assert corner["y"] == pytest.approx(-(g.width / 2 - half_y), abs=0.005)
        assert corner["length"] == pytest.approx(length, abs=0.004), yaw
    average = boombox_rs.pose_from_mask(average_box(data, train, (length, width)), camera=data.camera)
    truth = np.array([[data.samples[i]["truth"][k] for k in ("x", "y")] for i in train])
    assert average["x"] == pytest.approx(truth[:, 0].mean(), abs=0.003)
    assert average["y"] == pytest.approx(truth[:, 1].mean(), abs=0.003)
    # Each training sample's nearest neighbour among the training samples is itself.
    np.testing.assert_array_equal(nearest_neighbours(data, train, train[::-1]), train[::-1])
    nearest = nearest_neighbours(data, train, held_out)
    assert set(nearest) <= set(train)
    flat = np.asarray(data.features, dtype=np.float64).reshape(len(data), -1)
    k = 3
    distances = ((flat[train] - flat[held_out[k]]) ** 2).sum(axis=1)
    assert nearest[k] == train[np.argmin(distances)]
    # TDoA: on the floor, the wave speed fitted where the plate's bending waves travel.
    points, speed = tdoa_points(data, train, held_out)
    assert points.shape == (len(held_out), 2) and 20.0 < speed < 2000.0
    assert np.all(np.abs(points[:, 0]) <= g.length / 2) and np.all(np.abs(points[:, 1]) <= g.width / 2)
    masks = baseline_masks(data, train, held_out)
    assert list(masks) == BASELINES[:5]
    assert all(masks[name](0).shape == (128, 128) and masks[name](0).sum() > 0 for name in masks)
    mean_rgb, mean_depth = mean_label(data, train, "rgb"), mean_label(data, train, "depth")
    assert mean_rgb.shape == (3, 128, 128) and mean_depth.shape == (1, 128, 128)
    assert 0 < mean_rgb.min() and mean_rgb.max() <= 1 and 0 < mean_depth.min() and mean_depth.max() <= 1


def test_a_faint_blob_where_the_block_lies_is_found_below_the_midpoint(data: BoomboxData) -> None:
    everything = np.arange(len(data))
    rule = MaskRule.from_manifest(data.manifest, **calibrate_thresholds(data, everything))
    assert rule.at_fraction("rgb", 0.5) == rule and rule.at_fraction("depth", 0.5) == rule
    assert rule.at_fraction("rgb", 0.25).rgb_threshold == pytest.approx(0.5 * rule.rgb_threshold)
    assert rule.at_fraction("depth", 0.2).depth_threshold_mm == pytest.approx(0.4 * rule.depth_threshold_mm)
    assert rule.at_fraction("rgb", 0.2).depth_threshold_mm == rule.depth_threshold_mm
    # What an unsure network predicts: the label's block blended into the floor at p = 0.3.
    i = int(next(i for i in everything if np.asarray(data.mask[i]).sum() > 100))
    floor = np.asarray(data.manifest["background"]["rgb"], dtype=np.float32)
    label = np.asarray(data.rgb[i], dtype=np.float32)
    blob = np.where(np.asarray(data.mask[i])[..., None] > 0, 0.3 * label + 0.7 * floor, floor)
    output = (blob / 255.0).transpose(2, 0, 1)[None].astype(np.float32)
    truth = np.asarray(data.mask[i])
    assert rule.mask(output, "rgb").sum() < 0.1 * truth.sum()  # the midpoint sees next to nothing
    ious = [boombox_rs.iou(rule.at_fraction("rgb", f).mask(output, "rgb")[0], truth) for f in THRESHOLD_FRACTIONS]
    assert max(ious[:2]) > 0.85, ious  # 0.1 or 0.2 of the contrast find it
    for bad in (0.0, 1.0, -0.2):
        with pytest.raises(ValueError, match=f"a threshold fraction must lie in \\(0, 1\\), got {bad}"):
            rule.at_fraction("rgb", bad)
    with pytest.raises(ValueError, match="target must be 'rgb' or 'depth', got 'ir'"):
        rule.at_fraction("ir", 0.3)


def test_evaluate_runs_scores_networks_and_baselines_on_the_test_split(base: Path, tmp_path: Path) -> None:
    rgb, depth, pose = shared_run(base, "rgb"), shared_run(base, "depth"), shared_run(base, "pose")
    result = evaluate_runs([rgb, depth, pose], shared_dataset(base), progress=False)
    test = json.loads((rgb / "split.json").read_text())["indices"]["test"]
    assert result["samples"] == len(test) > 0
    methods = ["pose network (1 net, 2 views)", "network (rgb)", "network (depth)", *BASELINES]
    assert list(result["results"]) == methods
    for method in methods:
        assert result["results"][method]["all"]["n"] == len(test)
        assert [r["index"] for r in result["records"][method]] == test
    table = format_table(result["results"])
    assert all(m in table for m in methods) and "centre cm" in table
    assert len(table.splitlines()) == 2 + sum(len(s) for s in result["results"].values())
    # Each network is masked with its own run's rule; the label images with the labels' midpoints.
    rgb_run, depth_run = (json.loads((r / "run.json").read_text()) for r in (rgb, depth))
    assert result["mask_rule"]["rgb_threshold"] == rgb_run["mask_rule"]["rgb_threshold"]
    assert result["mask_rule"]["depth_threshold_mm"] == depth_run["mask_rule"]["depth_threshold_mm"]
    again = json.loads(to_json(result))
    assert again["label_mask_rule"] == rgb_run["label_mask_rule"]
    assert set(result["uncertainty"]) >= {"passes", "median_error_cm", "predicted variance"}
    assert again["results"]["centre of bin"]["all"]["iou"] == pytest.approx(
        result["results"]["centre of bin"]["all"]["iou"]
    )
    without = evaluate_runs([pose], shared_dataset(base), baselines=False, progress=False)
    assert list(without["results"]) == ["pose network (1 net, 2 views)"]
    other = tmp_path / "other"
    other.mkdir()
    (other / "run.json").write_text(json.dumps({"format_version": 1}))
    with pytest.raises(ValueError, match="missing split.json"):
        evaluate_runs([other], shared_dataset(base))
    with pytest.raises(ValueError, match="at least one run directory"):
        evaluate_runs([], shared_dataset(base))


@pytest.fixture(scope="module")
def pose_result(base: Path) -> dict:
    """The two pose runs (seeds 0 and 1, one split) evaluated as one ensemble on the default views."""
    return evaluate_runs(
        [shared_run(base, "pose"), shared_run(base, "pose", seed=1)], shared_dataset(base), progress=False
    )


def test_the_pose_ensemble_is_scored_from_its_drawn_poses(base: Path, data: BoomboxData, pose_result: dict) -> None:
    name = "pose network (2 nets, 2 views)"
    records = pose_result["records"][name]
    assert list(pose_result["results"]) == [name, *BASELINES]
    for r in records:
        assert 0.0 <= r["confidence"] <= 1.0 and 0.0 <= r["localization_probability"] <= 1.0
        assert r["sigma_cm"] > 0 and 0.0 <= r["shape_probability"] <= 1.0
        assert r["confidence"] == pytest.approx(r["localization_probability"] * r["shape_probability"], rel=1e-9)
        assert r["shape_pred"] in ("cube", "small_cuboid", "large_cuboid") and r["up_pred"] in ("+x", "+y", "+z")
        assert r["shape_correct"] == (r["shape_pred"] == data.samples[r["index"]]["shape"])
    # The same ensemble, rebuilt and calibrated on the validation split as export does it: its poses, drawn
    # by the Rust code, give these records.
    runs = [shared_run(base, "pose"), shared_run(base, "pose", seed=1)]
    infos = [read_run(r) for r in runs]
    ensemble = pose_ensemble(runs, infos, data.box, views=2)
    assert len(ensemble.members) == 2 and len(ensemble.views) == 2
    val, indices = infos[0]["split"]["val"], infos[0]["split"]["test"]
    scale = calibrate(ensemble, data, val, progress=False)
    assert scale == pytest.approx(pose_result["uncertainty"]["variance_scale"], rel=1e-6)
    assert ensemble.variance_scale == scale
    outputs, passes = predict_pose(ensemble, data, indices, progress=False)
    assert outputs.shape == (len(indices), 13) and passes.shape == (4, len(indices), 13)
    for output, i, r in zip(outputs, indices, records, strict=True):
        drawn = boombox_rs.render_pose(output, box=data.box)
        assert (r["x_pred"], r["y_pred"]) == pytest.approx((drawn["x"], drawn["y"]), abs=1e-6)
        assert r["sigma_cm"] == pytest.approx(100 * drawn["sigma_m"], rel=1e-5) and r["shape_pred"] == drawn["shape"]
        assert r["iou"] == pytest.approx(boombox_rs.iou(drawn["mask"], np.asarray(data.mask[i])), abs=1e-3)
    # The uncertainty report of these passes, with the scale fitted on the validation split's.
    _, val_passes = predict_pose(ensemble, data, val, progress=False)
    truth = np.array([[data.samples[int(i)]["truth"][k] for k in ("x", "y")] for i in indices])
    val_truth = np.array([[data.samples[int(i)]["truth"][k] for k in ("x", "y")] for i in val])
    report = uncertainty_report(passes, truth, records, val_passes=val_passes, val_truth_xy=val_truth)
    assert set(pose_result["uncertainty"]) == set(report) | {"variance_scale"}
    for source in ("predicted variance", "ensemble spread", "both"):
        for label in ("raw", "calibrated"):
            assert report[source][label] == pytest.approx(pose_result["uncertainty"][source][label], rel=1e-5)


def test_the_variance_scale_is_the_most_likely_one() -> None:
    # Eight passes that agree on every centre (no spread), each 3 cm off, with a predicted variance of
    # (1 cm)^2: the isotropic Gaussian most likely to give errors of 3 cm has 4.5 cm^2 per axis.
    rng = np.random.default_rng(0)
    n = 20
    angle = rng.uniform(0, 2 * math.pi, n)
    truth = rng.uniform(-0.05, 0.05, (n, 2))
    passes = np.zeros((8, n, 13))
    passes[:, :, 0] = truth[:, 0] + 0.03 * np.cos(angle)
    passes[:, :, 1] = truth[:, 1] + 0.03 * np.sin(angle)
    passes[:, :, 2] = 1e-4
    scale = fit_variance_scale(passes, truth)
    assert scale == pytest.approx(0.03**2 / 2 / 1e-4, rel=1e-9)
    assert fit_variance_scale(passes, truth, source="predicted variance") == pytest.approx(scale, rel=1e-12)

    def nll(s: float) -> float:
        var = s * 1e-4
        return float(np.mean(np.log(2 * math.pi * var) + 0.03**2 / (2 * var)))

    assert nll(scale) < min(nll(0.8 * scale), nll(1.25 * scale))
    with pytest.raises(ValueError, match="source must be"):
        fit_variance_scale(passes, truth, source="neither")


def test_the_uncertainty_report_scores_each_source_of_variance(base: Path, pose_result: dict) -> None:
    report = pose_result["uncertainty"]
    assert report["passes"] == 4 and report["median_error_cm"] > 0 and report["variance_scale"] > 0
    for source in ("predicted variance", "ensemble spread", "both"):
        assert set(report[source]) == {"raw", "calibrated"}
        assert report[source]["raw"]["scale"] == 1.0
        for r in report[source].values():
            assert r["median_sigma_cm"] > 0 and math.isfinite(r["nll"]) and r["scale"] > 0
            assert -1.0 <= r["spearman_sigma_error"] <= 1.0 and 0.0 <= r["localization_calibration_error"] <= 1.0
        # Calibrating scales sigma and nothing else: the ranks stay.
        raw, calibrated = report[source]["raw"], report[source]["calibrated"]
        assert calibrated["median_sigma_cm"] == pytest.approx(raw["median_sigma_cm"] * math.sqrt(calibrated["scale"]))
        assert calibrated["spearman_sigma_error"] == pytest.approx(raw["spearman_sigma_error"])
    # The bundle reports "both", calibrated.
    assert report["both"]["calibrated"]["scale"] == pytest.approx(report["variance_scale"])
    # "both" adds the spread to the predicted variance: never a smaller sigma.
    assert report["both"]["raw"]["median_sigma_cm"] >= report["predicted variance"]["raw"]["median_sigma_cm"]
    text = format_uncertainty(report)
    assert text.startswith("uncertainty of the centre (4 passes;") and len(text.splitlines()) == 2 + 6
    assert f"scale {report['variance_scale']:.3f}" in text.splitlines()[0]
    # One network on the box as it is: one pass, so no spread to speak of.
    alone = evaluate_runs([shared_run(base, "pose")], shared_dataset(base), baselines=False, views=1)
    assert list(alone["results"]) == ["pose network (1 net, 1 view)"]
    assert alone["uncertainty"]["passes"] == 1
    assert set(alone["uncertainty"]) == {"passes", "median_error_cm", "predicted variance", "variance_scale"}
    assert alone["uncertainty"]["predicted variance"]["calibrated"]["scale"] == pytest.approx(
        alone["uncertainty"]["variance_scale"]
    )
    assert len(format_uncertainty(alone["uncertainty"]).splitlines()) == 2 + 2


def _record(confidence: float, localized: bool, centre_cm: float | None) -> dict:
    return {"confidence": confidence, "localized": localized, "shape_correct": True, "centre_error_cm": centre_cm}


def test_reliability_bins_the_confidence_by_quantile() -> None:
    records = [_record(c / 10, c > 5, 10 * (1 - c / 10)) for c in range(1, 11)]
    records[0]["shape_correct"] = False  # a wrong shape is a wrong pose: the bin stays at 0
    records[9]["centre_error_cm"] = None  # nothing detected: left out of the median
    rows = reliability(records)
    assert [r["n"] for r in rows] == [2, 2, 2, 2, 2]
    assert [r["confidence"] for r in rows] == pytest.approx([0.15, 0.35, 0.55, 0.75, 0.95])
    assert [r["right"] for r in rows] == [0.0, 0.0, 0.5, 1.0, 1.0]
    assert [r["centre_error_cm_median"] for r in rows] == pytest.approx([8.5, 6.5, 4.5, 2.5, 1.0])
    assert [r["n"] for r in reliability(records, bins=2)] == [5, 5]


def test_the_reliability_figure_of_the_pose_ensemble(pose_result: dict, tmp_path: Path) -> None:
    records = pose_result["records"]["pose network (2 nets, 2 views)"]
    rows = reliability(records)
    assert sum(r["n"] for r in rows) == len(records)
    assert all(0.0 <= r["right"] <= 1.0 for r in rows)
    assert [r["confidence"] for r in rows] == sorted(r["confidence"] for r in rows)
    path = plot_reliability(records, tmp_path / "figures" / "reliability.png", title="pose network, test split")
    assert path == tmp_path / "figures" / "reliability.png"
    from PIL import Image

    with Image.open(path) as image:
        assert image.format == "PNG" and image.size == (1200, 504)  # 10 x 4.2 in at 120 dpi
        pixels = np.asarray(image.convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20  # axes, text and curves, not a blank page


def test_the_evaluate_command_prints_the_table_and_draws_the_figure(
    base: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    runs = [str(shared_run(base, "pose")), str(shared_run(base, "pose", seed=1))]
    plot, out = tmp_path / "reliability.png", tmp_path / "eval.json"
    args = ["evaluate", "--run", *runs, "--data", str(shared_dataset(base)), "--no-progress"]
    assert main([*args, "--plot", str(plot), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "test split:" in printed and "pose network (2 nets, 2 views)" in printed
    assert all(name in printed for name in BASELINES) and "uncertainty of the centre (4 passes" in printed
    assert f"wrote {plot}" in printed and f"wrote {out}" in printed
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads(out.read_text())["uncertainty"]["passes"] == 4
    assert main([*args, "--views", "1", "--no-baselines"]) == 0
    printed = capsys.readouterr().out
    assert "pose network (2 nets, 1 view)" in printed and "centre of bin" not in printed
