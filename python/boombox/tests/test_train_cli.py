"""The whole chain through the commands: ``boombox dataset --simulate`` (64 drops of box 0), ``train`` (2
epochs; the pose network by default, the paper's with ``--arch paper --target``), ``evaluate`` (with the
pose network's reliability figure), ``export`` (with its onnxruntime check)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import onnx
import pytest

import boombox_rs
from boombox.cli import main


def _boombox(*args: str) -> subprocess.CompletedProcess:
    env = os.environ | {"OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, "-m", "boombox.cli", *args], capture_output=True, text=True, env=env, timeout=600
    )


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A data set built by ``boombox dataset --simulate``."""
    cache = tmp_path_factory.mktemp("cli") / "cache"
    built = _boombox("dataset", "--simulate", "1", "--seed", "0", "--drops", "64", "--out", str(cache), "--quiet")
    assert built.returncode == 0, built.stderr[-3000:]
    data = Path(next(line for line in built.stdout.splitlines() if line.startswith("data set: "))[len("data set: ") :])
    assert (data / "manifest.json").is_file() and json.loads((data / "manifest.json").read_text())["counts"][
        "samples"
    ] > 50
    return data


def test_paper_dataset_train_evaluate_export(data: Path, tmp_path: Path) -> None:
    run = tmp_path / "rgb"
    trained = _boombox(
        "train",
        "--data",
        str(data),
        "--arch",
        "paper",
        "--target",
        "rgb",
        "--out",
        str(run),
        "--epochs",
        "2",
        "--batch-size",
        "8",
        "--augment",
        "gain",
        "noise=-60",
        "--no-progress",
    )
    assert trained.returncode == 0, trained.stderr[-3000:]
    assert "best val IoU" in trained.stdout and "last checkpoint (for --resume)" in trained.stdout
    assert "mask threshold at" in trained.stdout
    record = json.loads((run / "run.json").read_text())
    assert record["options"]["augment"]["gain_db"] == 3.0 and record["arch"] == "paper"
    assert record["options"]["lr"] == 1e-3  # the paper's recipe

    # A bare --target implies the paper's networks.
    again = _boombox("train", "--data", str(data), "--target", "rgb", "--out", str(run), "--epochs", "2")
    assert again.returncode == 2 and "already holds a run" in again.stderr

    out_json = tmp_path / "eval.json"
    evaluated = _boombox("evaluate", "--run", str(run), "--data", str(data), "--json", str(out_json), "--no-progress")
    assert evaluated.returncode == 0, evaluated.stderr[-3000:]
    for method in ("network (rgb)", "centre of bin", "average box", "nearest neighbour", "tdoa"):
        assert method in evaluated.stdout, method
    assert "uncertainty of the centre" not in evaluated.stdout  # no pose network here
    assert set(json.loads(out_json.read_text())["results"]) >= {"network (rgb)", "mean image (rgb)"}
    no_plot = _boombox("evaluate", "--run", str(run), "--data", str(data), "--plot", str(tmp_path / "r.png"))
    assert no_plot.returncode == 2 and "--plot draws the pose network's reliability: give a pose run" in no_plot.stderr

    onnx_path = tmp_path / "rgb.onnx"
    exported = _boombox("export", "--run", str(run), "--out", str(onnx_path))
    assert exported.returncode == 0, exported.stderr[-3000:]
    assert onnx_path.exists() and "max abs diff" in exported.stdout and "[1, 3, 128, 128]" in exported.stdout


def test_pose_dataset_train_evaluate_export(data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = [tmp_path / "pose0", tmp_path / "pose1"]
    for seed, run in enumerate(runs):
        trained = _boombox(
            "train",
            "--data",
            str(data),
            "--out",
            str(run),
            "--epochs",
            "2",
            "--batch-size",
            "16",
            "--seed",
            str(seed),
            "--split-seed",
            "0",
            "--no-progress",
        )
        assert trained.returncode == 0, trained.stderr[-3000:]
        assert "best val IoU" in trained.stdout and "mask threshold" not in trained.stdout
        record = json.loads((run / "run.json").read_text())
        assert record["arch"] == "pose" and record["target"] == "pose" and record["options"]["lr"] == 2e-3
    # A refusal ends with its message and status 2 (run in this process: nothing is trained).
    resume = ["train", "--data", str(data), "--out", str(runs[0]), "--epochs", "3", "--width", "16", "--resume"]
    assert main(resume) == 2 and "trains with width 24, not 16" in capsys.readouterr().err

    plot = tmp_path / "reliability.png"
    out_json = tmp_path / "eval.json"
    evaluated = _boombox(
        "evaluate",
        "--run",
        *map(str, runs),
        "--data",
        str(data),
        "--plot",
        str(plot),
        "--json",
        str(out_json),
        "--no-progress",
    )
    assert evaluated.returncode == 0, evaluated.stderr[-3000:]
    assert "pose network (2 nets, 2 views)" in evaluated.stdout and "tdoa" in evaluated.stdout
    assert "uncertainty of the centre (4 passes" in evaluated.stdout
    for source in ("predicted variance", "ensemble spread", "both"):
        assert source in evaluated.stdout, source
    assert f"wrote {plot}" in evaluated.stdout and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    result = json.loads(out_json.read_text())
    assert result["uncertainty"]["passes"] == 4 and "pose network (2 nets, 2 views)" in result["results"]

    onnx_path = tmp_path / "boombox_pose.onnx"
    exported = _boombox("export", "--run", *map(str, runs), "--out", str(onnx_path))
    assert exported.returncode == 0, exported.stderr[-3000:]
    assert "[1, 13] (2 network(s) x 2 view(s))" in exported.stdout
    model = onnx.load(str(onnx_path))
    bundle = boombox_rs.read_bundle_metadata({p.key: p.value for p in model.metadata_props}["boombox.bundle"])
    assert bundle["output"] == "pose" and bundle["training"]["members"] == 2 and bundle["training"]["views"] == 2
    single = _boombox("export", "--run", str(runs[0]), "--out", str(tmp_path / "one.onnx"), "--views", "1")
    assert single.returncode == 0, single.stderr[-3000:]
    model = onnx.load(str(tmp_path / "one.onnx"))
    bundle = boombox_rs.read_bundle_metadata({p.key: p.value for p in model.metadata_props}["boombox.bundle"])
    assert bundle["training"]["members"] == 1 and bundle["training"]["views"] == 1


def test_train_names_the_network_it_needs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    common = ["train", "--data", str(tmp_path), "--out", str(tmp_path / "run")]
    assert main([*common, "--arch", "paper"]) == 2
    assert "boombox train: --arch paper needs --target rgb or depth" in capsys.readouterr().err
    assert main([*common, "--arch", "pose", "--target", "rgb"]) == 2
    assert "boombox train: --target rgb names an image of the paper's networks, not of --arch pose" in (
        capsys.readouterr().err
    )
    assert not (tmp_path / "run").exists()
