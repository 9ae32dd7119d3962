"""Export: one ONNX file with the bundle metadata, matching PyTorch under onnxruntime — a pose run or an
ensemble of pose runs (one graph of every network on every view of the box), or one of the paper's runs."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from fixtures_train import shared_run

import boombox_rs
from boombox.data import BoomboxData
from boombox.export import ExportError, check_onnx, export_run, export_untrained
from boombox.model.pose import POSE_LAYOUT, PoseEnsemble, views_of
from boombox.pose_eval import calibrate
from boombox.runs import best_checkpoint, load_module

os.environ.setdefault("OMP_NUM_THREADS", "1")
torch.set_num_threads(1)


def _session(path: Path) -> ort.InferenceSession:
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def _bundle(model: onnx.ModelProto) -> dict:
    props = {p.key: p.value for p in model.metadata_props}
    assert list(props) == [boombox_rs.BUNDLE_METADATA_KEY]
    return boombox_rs.read_bundle_metadata(props[boombox_rs.BUNDLE_METADATA_KEY])


def _dims(model: onnx.ModelProto) -> list[list[int]]:
    return [[d.dim_value for d in v.type.tensor_type.shape.dim] for v in (model.graph.input[0], model.graph.output[0])]


@pytest.mark.parametrize("seeds", [(0,), (0, 1)], ids=["one run", "two runs"])
def test_pose_runs_export_as_one_graph(seeds: tuple[int, ...], base: Path, data: BoomboxData, tmp_path: Path) -> None:
    runs = [shared_run(base, "pose", seed=s) for s in seeds]
    out = tmp_path / "boombox_pose.onnx"
    result = export_run(runs if len(runs) > 1 else runs[0], out)
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # a single file, no external data
    assert result["max_abs_diff"] <= 1e-4 and result["exporter"] in ("dynamo", "legacy")
    assert (result["members"], result["views"]) == (len(runs), 2) and result["output_shape"] == [1, 13]
    assert result["variance_scale"] > 0

    model = onnx.load(str(out))
    assert model.opset_import[0].version >= 17
    assert [model.graph.input[0].name, model.graph.output[0].name] == ["features", "pose"]
    assert _dims(model) == [[1, 4, 128, 128], [1, 13]]
    bundle = _bundle(model)
    assert bundle["format_version"] == boombox_rs.BUNDLE_FORMAT_VERSION == 2
    assert bundle["output"] == "pose" and bundle["pose_layout"] == list(POSE_LAYOUT) == boombox_rs.POSE_ENTRIES
    assert "mask_thresholds" not in bundle and "depth_scale" not in bundle
    assert bundle["box"] == data.box.to_dict() and bundle["feature_fingerprint"] == data.manifest["feature_fingerprint"]
    assert bundle["detector_config"] == data.detector_config.to_dict()
    training = bundle["training"]
    assert (training["members"], training["views"]) == (len(runs), 2)
    assert training["data_fingerprint"] == data.manifest["data_fingerprint"] and training["epochs"] == 2
    assert training["metrics"]["variance_scale"] == pytest.approx(result["variance_scale"])
    # The validation metrics are the members' mean.
    records = [json.loads((r / "run.json").read_text())["result"] for r in runs]
    assert training["metrics"]["val_iou"] == pytest.approx(np.mean([r["metrics"]["val_iou"] for r in records]))

    # The file alone is the ensemble of the best checkpoints on the box and its half turn, its variance scaled
    # by the scale fitted on the validation split, on samples it was not checked on.
    split = json.loads((runs[0] / "split.json").read_text())["indices"]
    members = [load_module(best_checkpoint(r)).net.fused() for r in runs]
    ensemble = PoseEnsemble(members, views_of(data.box, 2)).eval()
    assert calibrate(ensemble, data, np.asarray(split["val"]), progress=False) == pytest.approx(
        result["variance_scale"], rel=1e-6
    )
    session = _session(out)
    for i in split["train"][:3]:
        x = np.asarray(data.features[i], dtype=np.float32)[None]
        (got,) = session.run(["pose"], {"features": x})
        with torch.no_grad():
            want = ensemble(torch.from_numpy(x)).numpy()
        assert got.shape == (1, 13) and np.max(np.abs(got - want)) <= 1e-4
        # What the service reads of it: a pose on the floor, probabilities that sum to one.
        decoded = boombox_rs.decode_pose(got[0], box=data.box)
        assert decoded["shape"] in ("cube", "small_cuboid", "large_cuboid") and 0 <= decoded["confidence"] <= 1
        assert np.sum(got[0, 7:10]) == pytest.approx(1.0, abs=1e-5) and got[0, 2] > 0


def test_a_pose_run_exports_without_its_mirrors(base: Path, tmp_path: Path) -> None:
    result = export_run(shared_run(base, "pose"), tmp_path / "plain.onnx", views=1)
    assert (result["members"], result["views"]) == (1, 1)
    assert _bundle(onnx.load(str(tmp_path / "plain.onnx")))["training"]["views"] == 1


@pytest.mark.parametrize("target", ["rgb", "depth"])
def test_a_paper_run_exports_one_checked_image_network(
    target: str, base: Path, data: BoomboxData, tmp_path: Path
) -> None:
    run_dir = shared_run(base, target)
    out = tmp_path / f"{target}.onnx"
    result = export_run(run_dir, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]
    assert result["max_abs_diff"] <= 1e-4 and (result["members"], result["views"]) == (1, 1)

    model = onnx.load(str(out))
    k = 3 if target == "rgb" else 1
    assert [model.graph.input[0].name, model.graph.output[0].name] == ["features", "image"]
    assert _dims(model) == [[1, 4, 128, 128], [1, k, 128, 128]]
    bundle = _bundle(model)
    assert bundle["output"] == target and "pose_layout" not in bundle
    assert bundle["feature_fingerprint"] == data.manifest["feature_fingerprint"]
    assert bundle["training"]["data_fingerprint"] == data.manifest["data_fingerprint"]
    run = json.loads((run_dir / "run.json").read_text())
    assert bundle["training"]["epochs"] == 2 and bundle["training"]["train_samples"] == run["train_samples"]
    assert (bundle["training"]["members"], bundle["training"]["views"]) == (1, 1)
    # Masked as the evaluation masks it: the run's thresholds, the labels' empty floor, the depth scale.
    assert bundle["mask_thresholds"] == {
        "rgb": pytest.approx(run["mask_rule"]["rgb_threshold"]),
        "depth_mm": pytest.approx(run["mask_rule"]["depth_threshold_mm"]),
    }
    assert bundle["depth_scale"] == 430.0
    assert bundle["box"]["background"]["depth_mm"] == pytest.approx(data.manifest["background"]["depth_mm"])
    assert bundle["box"]["background"]["rgb"] == pytest.approx(data.manifest["background"]["rgb"])

    # The file alone reproduces the checkpoint's eval-mode network on a real sample.
    x = np.asarray(data.features[int(run["result"]["train_samples"]) % len(data)], dtype=np.float32)[None]
    (got,) = _session(out).run(["image"], {"features": x})
    with torch.no_grad():
        want = load_module(best_checkpoint(run_dir)).net(torch.from_numpy(x)).numpy()
    assert np.max(np.abs(got - want)) <= 1e-4


def test_runs_that_make_no_one_bundle_are_refused(base: Path, tmp_path: Path) -> None:
    pose, rgb = shared_run(base, "pose"), shared_run(base, "rgb")
    with pytest.raises(ExportError, match=r"only as a pose ensemble; these train \['pose', 'rgb'\]"):
        export_run([pose, rgb], tmp_path / "mixed.onnx")
    with pytest.raises(ExportError, match=r"these train \['depth', 'rgb'\]"):
        export_run([rgb, shared_run(base, "depth")], tmp_path / "images.onnx")
    with pytest.raises(ExportError, match="at least one run directory"):
        export_run([], tmp_path / "none.onnx")
    assert not list(tmp_path.iterdir())


def test_a_mismatching_file_is_refused(base: Path, data: BoomboxData, tmp_path: Path) -> None:
    run_dir = shared_run(base, "rgb")
    out = tmp_path / "rgb.onnx"
    export_run(run_dir, out)
    other = load_module(best_checkpoint(run_dir)).net
    with torch.no_grad():
        for p in other.parameters():
            p.add_(0.01)
    with pytest.raises(ExportError, match="onnxruntime and PyTorch differ by .* more than the allowed 0.0001"):
        check_onnx(out, other.eval(), np.asarray(data.features[:2], dtype=np.float32))


def test_untrained_bundles_of_both_archs(tmp_path: Path) -> None:
    (pose,) = export_untrained(tmp_path / "pose")
    assert pose == tmp_path / "pose" / "boombox_pose.onnx"
    model = onnx.load(str(pose))
    assert _dims(model) == [[1, 4, 128, 128], [1, 13]] and model.graph.output[0].name == "pose"
    bundle = _bundle(model)
    assert bundle["output"] == "pose" and bundle["training"]["data_fingerprint"] == "untrained"
    assert (bundle["training"]["members"], bundle["training"]["views"]) == (1, 2)
    assert bundle["box"] == boombox_rs.BoxDescription().to_dict()
    assert bundle["feature_fingerprint"] == boombox_rs.FeatureConfig().fingerprint()
    x = np.random.default_rng(1).random((1, 4, 128, 128), dtype=np.float32)
    (out,) = _session(pose).run(["pose"], {"features": x})
    assert out.shape == (1, 13) and np.all(np.isfinite(out))

    paths = export_untrained(tmp_path / "paper", arch="paper")
    assert [p.name for p in paths] == ["boombox_rgb.onnx", "boombox_depth.onnx"]
    for path, target, k in zip(paths, ("rgb", "depth"), (3, 1), strict=True):
        model = onnx.load(str(path))
        assert _dims(model) == [[1, 4, 128, 128], [1, k, 128, 128]] and model.graph.output[0].name == "image"
        bundle = _bundle(model)
        assert bundle["output"] == target and bundle["mask_thresholds"] == {"rgb": 63.0, "depth_mm": 12.4}
    with pytest.raises(ExportError, match="arch must be 'pose' or 'paper', got 'tdoa'"):
        export_untrained(tmp_path / "other", arch="tdoa")
