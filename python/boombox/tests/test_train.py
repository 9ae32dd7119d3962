"""Training: a real 2-epoch run on a small simulated data set, its records, resume and determinism."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch
from fixtures_train import shared_dataset, shared_run

from boombox.data import BoomboxData
from boombox.evaluate import THRESHOLD_FRACTIONS
from boombox.train import TrainError, TrainOptions, read_run, train

os.environ.setdefault("OMP_NUM_THREADS", "1")
torch.set_num_threads(1)


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.getbasetemp()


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
    assert set(run["known_sizes"]) <= {"cube", "small_cuboid", "large_cuboid"}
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
    from boombox.train import BoomboxModule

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
    with pytest.raises(TrainError, match="needs the label masks"):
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
    with pytest.raises(TrainError, match="foreground weight 10.0, not 1.0"):
        train(TrainOptions(out=out, resume=True, **(common | {"epochs": 2, "foreground_weight": 1.0})))
    with pytest.raises(ValueError, match="foreground_weight must be at least 1, got 0.5"):
        TrainOptions(data=tmp_path, target="rgb", out=tmp_path, foreground_weight=0.5)
