"""Training: real 2-epoch runs (the pose network and the paper's) on a small simulated data set, their
records, logs, resume and determinism."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch
from fixtures_train import shared_dataset, shared_run

import boombox_rs
from boombox.data import BoomboxData
from boombox.paper_training import BoomboxModule
from boombox.pose_training import PoseModule
from boombox.runs import best_checkpoint, load_module, read_run
from boombox.scoring import THRESHOLD_FRACTIONS
from boombox.train import RECIPES, TrainError, TrainOptions, train

os.environ.setdefault("OMP_NUM_THREADS", "1")
torch.set_num_threads(1)


def test_run_records_split_checkpoints_and_logs(base: Path) -> None:
    out = shared_run(base, "rgb")
    run = read_run(out)
    data = BoomboxData(shared_dataset(base))
    split = run["split"]
    # 80/10/10 of the samples, disjoint and complete.
    assert sum(len(v) for v in split.values()) == len(data)
    assert len(np.intersect1d(split["train"], split["test"])) == 0
    assert run["data"]["data_fingerprint"] == data.manifest["data_fingerprint"]
    result = run["result"]
    assert result["epochs"] == 2 and result["train_samples"] == len(split["train"])
    assert 0.0 <= result["best_val_iou"] <= 1.0 and result["best_epoch"] in (0, 1)
    assert (out / result["best_checkpoint"]).exists()
    # last.ckpt is the last epoch's, whether or not that epoch was the best.
    last = torch.load(out / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    n = len(split["train"])
    steps = n // 8 + (n % 8 > 1)  # batch 8, a last batch of one sample dropped
    assert last["epoch"] == 1 and last["global_step"] == 2 * steps
    # The labels' rule was calibrated from the labels: between the floor's noise and the block.
    labels, fraction = run["label_mask_rule"], result["mask_threshold_fraction"]
    assert 30 < labels["rgb_threshold"] < 100 and 8 < labels["depth_threshold_mm"] < 20
    # The network's rule: the labels' at the fraction of the contrast best on validation at the best epoch.
    assert fraction in THRESHOLD_FRACTIONS
    assert run["mask_rule"] == labels | {"rgb_threshold": pytest.approx(2 * fraction * labels["rgb_threshold"])}
    best = torch.load(out / result["best_checkpoint"], map_location="cpu", weights_only=False)
    assert best["mask_threshold_fraction"] == fraction
    # The module's collaborators are constructor arguments, but not hyperparameters.
    assert not {"evaluator", "rule", "masks"} & set(best["hyper_parameters"])
    assert run["arch"] == "paper" and run["target"] == "rgb" and "known_sizes" not in run
    assert run["box"] == data.box.to_dict() and run["depth_scale"] == 430.0
    rows = list(csv.DictReader(open(next((out / "csv").glob("version_*/metrics.csv")))))
    epochs_with_iou = {r["epoch"] for r in rows if r.get("val_iou")}
    assert epochs_with_iou == {"0", "1"}
    assert any(r.get("val_localization") for r in rows) and any(r.get("val_centre_cm") for r in rows)
    # val_iou is the best of the thresholds scored, so never below the midpoint's.
    scored = [r for r in rows if r.get("val_iou")]
    assert all(float(r["val_iou"]) >= float(r["val_iou_midpoint"]) for r in scored)
    logged = {round(float(r["val_threshold_fraction"]), 6) for r in scored}  # logged as float32
    assert logged <= set(THRESHOLD_FRACTIONS), logged
    assert list((out / "tensorboard").glob("version_*/events.out.tfevents.*"))


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return torch.load(path, map_location="cpu", weights_only=False)["state_dict"]


def test_seeded_runs_are_identical_and_resume_continues(
    base: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    data = shared_dataset(base)
    monkeypatch.chdir(tmp_path)  # run directories given relative, as on the command line
    tmp_path = Path(".")
    common = {"data": data, "target": "depth", "epochs": 1, "batch_size": 8, "max_train_samples": 16, "progress": False}
    a = train(TrainOptions(out=tmp_path / "a", **common))
    train(TrainOptions(out=tmp_path / "b", **common))
    wa, wb = _weights(tmp_path / "a/checkpoints/last.ckpt"), _weights(tmp_path / "b/checkpoints/last.ckpt")
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    assert a["train_samples"] == 16

    with pytest.raises(TrainError, match="already holds a run"):
        train(TrainOptions(out=tmp_path / "a", **common))
    resumed = train(TrainOptions(out=tmp_path / "a", resume=True, **(common | {"epochs": 2})))
    assert resumed["epochs"] == 2
    assert (
        resumed["best_checkpoint"].startswith("checkpoints/best-")
        and resumed["last_checkpoint"] == "checkpoints/last.ckpt"
    )
    ckpt = torch.load(tmp_path / "a/checkpoints/last.ckpt", map_location="cpu", weights_only=False)
    first = torch.load(tmp_path / "b/checkpoints/last.ckpt", map_location="cpu", weights_only=False)
    assert ckpt["global_step"] == 2 * first["global_step"] == 4  # 16 samples, batch 8: 2 steps an epoch
    wr = ckpt["state_dict"]
    assert any(not torch.equal(wa[k], wr[k]) for k in wa)  # it trained on from the first epoch's weights
    with pytest.raises(TrainError, match="--resume needs"):
        train(TrainOptions(out=tmp_path / "c", resume=True, **common))


def test_bad_options_state_the_value(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="epochs must be at least 1, got 0"):
        TrainOptions(data=tmp_path, target="rgb", out=tmp_path, epochs=0)
    with pytest.raises(ValueError, match="target must be one of .*got 'gray'"):
        TrainOptions(data=tmp_path, target="gray", out=tmp_path)
    with pytest.raises(ValueError, match="split must be .*got 'day'"):
        TrainOptions(data=tmp_path, target="rgb", out=tmp_path, split="day")


def test_run_json_is_plain_json(base: Path) -> None:
    run = json.loads((shared_run(base, "rgb") / "run.json").read_text())
    assert run["target"] == "rgb" and run["options"]["augment"] is None


def test_foreground_weight_weighs_the_block_pixels() -> None:
    label = torch.zeros(1, 3, 2, 2)
    output = torch.zeros(1, 3, 2, 2)
    output[0, :, 0, 0] = 1.0  # wrong by 1 on one pixel (the block's), right on three
    module = BoomboxModule(target="rgb", foreground_weight=7.0)
    assert module.loss(output, label).item() == pytest.approx(0.25)  # the recipe: the plain mean
    block = torch.zeros(1, 1, 2, 2)
    block[0, 0, 0, 0] = 1.0
    # One pixel of weight 7 against three of weight 1: 7 / 10 of the error.
    assert module.loss(output, label, 1.0 + 6.0 * block).item() == pytest.approx(0.7)
    depth = BoomboxModule(target="depth", foreground_weight=7.0)
    d_label = torch.tensor([[[[0.5, 0.0], [0.5, 0.5]]]])  # one pixel without a reading
    d_out = torch.tensor([[[[0.7, 9.0], [0.5, 0.5]]]])
    assert depth.loss(d_out, d_label, 1.0 + 6.0 * block).item() == pytest.approx(7 * 0.2 / 9)
    with pytest.raises(RuntimeError, match="needs the label masks"):
        module.pixel_weights(torch.tensor([0]), output)


def test_foreground_weighted_run_records_its_weight_and_resumes_only_with_it(base: Path, tmp_path: Path) -> None:
    common = {
        "data": shared_dataset(base),
        "target": "rgb",
        "epochs": 1,
        "batch_size": 8,
        "max_train_samples": 16,
        "progress": False,
        "foreground_weight": 10.0,
    }
    out = tmp_path / "fg"
    result = train(TrainOptions(out=out, **common))
    assert result["epochs"] == 1 and read_run(out)["options"]["foreground_weight"] == 10.0
    with pytest.raises(TrainError, match="trains with foreground_weight 10.0, not 1.0"):
        train(TrainOptions(out=out, resume=True, **(common | {"epochs": 2, "foreground_weight": 1.0})))
    with pytest.raises(ValueError, match="foreground_weight must be at least 1, got 0.5"):
        TrainOptions(data=tmp_path, target="rgb", out=tmp_path, foreground_weight=0.5)


# --- the pose network ---


def _csv_rows(out: Path) -> list[dict[str, str]]:
    with open(next((out / "csv").glob("version_*/metrics.csv"))) as f:
        return list(csv.DictReader(f))


def test_pose_run_records_its_arch_box_and_pose_metrics(base: Path) -> None:
    out = shared_run(base, "pose")
    run = read_run(out)
    data = BoomboxData(shared_dataset(base))
    assert run["arch"] == "pose" and run["target"] == "pose"
    assert run["box"] == data.box.to_dict() and boombox_rs.BoxDescription.from_dict(run["box"]) == data.box
    # A pose network has no mask rule: its masks are drawn from its poses.
    assert "mask_rule" not in run and "label_mask_rule" not in run
    options = run["options"]
    # The pose recipe where the fixture says nothing (it sets epochs and batch size), its own options recorded.
    assert options["lr"] == RECIPES["pose"]["lr"] == 2e-3 and options["epochs"] == 2 and options["batch_size"] == 8
    assert (options["frames"], options["width"], options["hidden"], options["mirror"]) == (32, 24, 256, 0.5)
    assert options["split_seed"] == 0
    result = run["result"]
    assert result["epochs"] == 2 and result["train_samples"] == len(run["split"]["train"])
    assert 0.0 <= result["best_val_iou"] <= 1.0 and result["best_epoch"] in (0, 1)
    assert result["mask_threshold_fraction"] is None
    metrics = result["metrics"]
    assert 0.0 <= metrics["val_localization"] <= 1.0 and 0.0 <= metrics["val_shape_accuracy"] <= 1.0
    assert 0.0 < metrics["val_centre_cm_median"] < 30.0  # inside the bin's 26 x 15.5 cm floor
    module = load_module(best_checkpoint(out))
    assert isinstance(module, PoseModule) and not module.training
    assert module.net.frames == 32 and module.hparams.width == 24
    assert not {"targets", "evaluator", "box", "views"} & set(module.hparams)
    assert module.targets is None and module.evaluator is None and module.views == []
    rows = _csv_rows(out)
    validated = [r for r in rows if r.get("val_iou")]
    assert {r["epoch"] for r in validated} == {"0", "1"}
    for r in validated:
        assert 0.0 <= float(r["val_iou"]) <= 1.0 and 0.0 <= float(r["val_localization"]) <= 1.0
        assert float(r["val_centre_cm_median"]) > 0 and float(r["val_centre_cm"]) > 0
        assert float(r["val_loss"]) == float(r["val_loss"])  # not NaN
    assert any(r.get("train_loss_step") for r in rows) and any(r.get("train_centre_loss") for r in rows)
    assert list((out / "tensorboard").glob("version_*/events.out.tfevents.*"))


def test_pose_runs_of_two_seeds_share_their_split_but_not_their_weights(base: Path) -> None:
    a, b = shared_run(base, "pose"), shared_run(base, "pose", seed=1)
    ra, rb = read_run(a), read_run(b)
    assert all(np.array_equal(ra["split"][k], rb["split"][k]) for k in ("train", "val", "test"))
    assert rb["options"]["seed"] == 1 and rb["options"]["split_seed"] == 0
    wa, wb = _weights(a / "checkpoints/last.ckpt"), _weights(b / "checkpoints/last.ckpt")
    assert wa.keys() == wb.keys() and any(not torch.equal(wa[k], wb[k]) for k in wa)


def test_pose_runs_are_seeded_and_resume_only_with_the_same_network(base: Path, tmp_path: Path) -> None:
    common = {
        "data": shared_dataset(base),
        "target": "pose",
        "epochs": 1,
        "batch_size": 8,
        "max_train_samples": 16,
        "progress": False,
    }
    first = train(TrainOptions(out=tmp_path / "a", **common))
    train(TrainOptions(out=tmp_path / "b", **common))
    wa, wb = _weights(tmp_path / "a/checkpoints/last.ckpt"), _weights(tmp_path / "b/checkpoints/last.ckpt")
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    assert first["train_samples"] == 16 and first["epochs"] == 1
    # A resumed run keeps the options that shape its network.
    with pytest.raises(TrainError, match="trains with width 24, not 16"):
        train(TrainOptions(out=tmp_path / "a", resume=True, **(common | {"epochs": 2, "width": 16})))
    with pytest.raises(TrainError, match="trains with frames 32, not 24"):
        train(TrainOptions(out=tmp_path / "a", resume=True, **(common | {"epochs": 2, "frames": 24})))
    with pytest.raises(TrainError, match="trains target 'pose', not 'rgb'"):
        train(TrainOptions(out=tmp_path / "a", resume=True, **(common | {"epochs": 2, "target": "rgb"})))
    resumed = train(TrainOptions(out=tmp_path / "a", resume=True, **(common | {"epochs": 2})))
    assert resumed["epochs"] == 2
    ckpt = torch.load(tmp_path / "a/checkpoints/last.ckpt", map_location="cpu", weights_only=False)
    assert ckpt["epoch"] == 1 and ckpt["global_step"] == 4  # 16 samples, batch 8: 2 steps an epoch
    # The one-cycle schedule was planned again over the longer run, and went on from the step it reached.
    (schedule,) = ckpt["lr_schedulers"]
    assert schedule["total_steps"] == 4 and schedule["last_epoch"] == 4
    assert any(not torch.equal(wa[k], ckpt["state_dict"][k]) for k in wa)


def test_pose_options_are_checked(base: Path, tmp_path: Path) -> None:
    pose = TrainOptions(data=tmp_path, target="pose", out=tmp_path)
    assert pose.arch == "pose" and (pose.epochs, pose.batch_size, pose.lr) == (40, 64, 2e-3)
    paper = TrainOptions(data=tmp_path, target="depth", out=tmp_path)
    assert paper.arch == "paper" and (paper.epochs, paper.batch_size, paper.lr) == (150, 32, 1e-3)
    with pytest.raises(TrainError, match="--augment and --foreground-weight are options of the paper's networks"):
        TrainOptions(data=tmp_path, target="pose", out=tmp_path, foreground_weight=2.0)
    with pytest.raises(TrainError, match="width must be at least 1, got 0"):
        TrainOptions(data=tmp_path, target="pose", out=tmp_path, width=0)
    with pytest.raises(TrainError, match="dropout must lie in \\[0, 1\\).*got dropout 1.0"):
        TrainOptions(data=tmp_path, target="pose", out=tmp_path, dropout=1.0)
    with pytest.raises(TrainError, match="frames 129: the data set's features have 128 frames"):
        train(TrainOptions(data=shared_dataset(base), target="pose", out=tmp_path / "long", frames=129, progress=False))
