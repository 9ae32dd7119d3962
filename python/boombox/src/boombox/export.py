"""Export of a trained network to one ONNX file carrying the bundle metadata the service reads.

The file has one input ``features`` [1, C, n_mels, frames] float32 and one output: ``pose`` [1, 13] for the
pose network (the entries of ``boombox.model.pose.POSE_LAYOUT``, named in the bundle; an ensemble of pose
runs with the box's mirrored views is one graph), or ``image`` [1, K, 128, 128] for the paper's (K = 3 for
RGB, 1 for depth; values in [0, 1], depth in mm / depth scale); in eval mode (BatchNorm with its running
statistics). Its ``metadata_props`` hold one key,
``boombox.bundle``: the JSON ``boombox_rs.bundle_metadata`` writes (the Rust serde type is the single
definition). The exporter is PyTorch's dynamo-based ``torch.onnx.export(dynamo=True)``, falling back to
the legacy TorchScript exporter only if that fails (the result says which). Before it returns, the file
is run with onnxruntime on real features of the data set and compared with PyTorch: a max abs
difference above ``tolerance`` (1e-4) is an error.
"""

from __future__ import annotations

import io
import logging
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

import boombox_rs
from boombox.data import BoomboxData
from boombox.model import EncoderDecoder, Target
from boombox.model.pose import POSE_LAYOUT, PoseEnsemble, PoseNet, views_of
from boombox.paper_training import BoomboxModule
from boombox.pose_eval import DEFAULT_VIEWS, calibrate, pose_ensemble
from boombox.runs import best_checkpoint, check_data, load_module, read_run
from boombox.scoring import DEFAULT_DEPTH_THRESHOLD_MM, DEFAULT_RGB_THRESHOLD, DEPTH_SCALE

log = logging.getLogger(__name__)

#: The ONNX opset the exporter targets (>= 17 as the service requires).
OPSET = 18


class ExportError(ValueError):
    """A run that cannot be exported, or an exported file that does not match PyTorch."""


def _export(net: torch.nn.Module, example: torch.Tensor, path: Path, output: str) -> str:
    """Writes ``net`` to ``path`` as one ONNX file with the output named ``output``; the name of the exporter
    that did it."""
    kwargs: dict[str, Any] = {"input_names": ["features"], "output_names": [output], "opset_version": OPSET}
    try:
        torch.onnx.export(net, (example,), str(path), dynamo=True, external_data=False, optimize=True, **kwargs)
        return "dynamo"
    except Exception as err:  # the new exporter failed: say so and use the legacy one
        log.warning("torch.onnx.export(dynamo=True) failed (%s); using the legacy TorchScript exporter", err)
        torch.onnx.export(net, (example,), str(path), dynamo=False, do_constant_folding=True, **kwargs)
        return "legacy"


def bundle_document(
    runs: list[dict[str, Any]],
    manifest: dict[str, Any],
    input_shape: list[int],
    output_shape: list[int],
    *,
    views: int = 1,
    variance_scale: float | None = None,
) -> str:
    """The ``boombox.bundle`` JSON of one network (the paper's) or an ensemble (pose networks, each run on
    ``views`` views of the box, the centre's variance scaled by ``variance_scale``) trained on one data set,
    validated by ``boombox_rs.bundle_metadata``: the training metrics are the members' validation metrics,
    averaged, and the variance scale."""
    first = runs[0]
    results = [r.get("result", {}) for r in runs]
    names = sorted({k for r in results for k in r.get("metrics", {}) if k.startswith("val_")})
    metrics = {k: float(np.mean([r["metrics"][k] for r in results if k in r.get("metrics", {})])) for k in names}
    best = [r["best_val_iou"] for r in results if r.get("best_val_iou") is not None]
    if best:
        metrics["best_val_iou"] = float(np.mean(best))
    if variance_scale is not None:
        metrics["variance_scale"] = float(variance_scale)
    box = dict(manifest["box"])
    doc: dict[str, Any] = {
        "output": first["target"],
        "feature_config": manifest["feature_config"],
        "feature_fingerprint": manifest["feature_fingerprint"],
        "detector_config": manifest["detector_config"],
        "box": box,
        "input_shape": input_shape,
        "output_shape": output_shape,
        "training": {
            "data_fingerprint": manifest["data_fingerprint"],
            "epochs": int(max(r.get("epochs", 0) for r in results)),
            "train_samples": int(first["train_samples"]),
            "members": len(runs),
            "views": views,
            "metrics": metrics,
        },
    }
    if first["target"] == "pose":
        doc["pose_layout"] = list(POSE_LAYOUT)
    else:
        # An image network is masked against the empty floor its labels showed (a recording's measured one).
        box["background"] = {
            "rgb": [float(c) for c in manifest["background"]["rgb"]],
            "depth_mm": float(manifest["background"]["depth_mm"]),
        }
        doc["mask_thresholds"] = {
            "rgb": float(first["mask_rule"]["rgb_threshold"]),
            "depth_mm": float(first["mask_rule"]["depth_threshold_mm"]),
        }
        doc["depth_scale"] = float(first.get("depth_scale", DEPTH_SCALE))
    return boombox_rs.bundle_metadata(doc)


def check_onnx(
    path: Path, net: torch.nn.Module, features: np.ndarray, *, tolerance: float = 1e-4, output: str = "image"
) -> float:
    """Max abs difference between onnxruntime and PyTorch over ``features`` [N, C, M, F] of the output named
    ``output``; an error above ``tolerance``."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    worst = 0.0
    with torch.no_grad():
        for sample in features:
            x = np.ascontiguousarray(sample[None], dtype=np.float32)
            (got,) = session.run([output], {"features": x})
            want = net(torch.from_numpy(x)).numpy()
            if got.shape != want.shape:
                raise ExportError(f"onnxruntime output shape {got.shape}, PyTorch's is {want.shape}")
            worst = max(worst, float(np.max(np.abs(got - want))))
    if not worst <= tolerance:
        raise ExportError(
            f"onnxruntime and PyTorch differ by {worst:.3g} (max abs), more than the allowed {tolerance:g}"
        )
    return worst


def export_run(
    run_dir: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    *,
    data_root: str | os.PathLike[str] | None = None,
    check_samples: int = 8,
    tolerance: float = 1e-4,
    views: int | None = None,
) -> dict[str, Any]:
    """Exports a run's best network to ``out`` (one .onnx file) — or, given several pose runs on one data set
    and split, their ensemble (``boombox.model.pose.PoseEnsemble``: every member on every view of the box,
    ``views`` views of the box, ``boombox.pose_eval.DEFAULT_VIEWS`` by default; BatchNorms folded). {"path", "exporter",
    "max_abs_diff", "input_shape", "output_shape", "checkpoints", "members", "views"}."""
    dirs = [run_dir] if isinstance(run_dir, (str, os.PathLike)) else list(run_dir)
    if not dirs:
        raise ExportError("export needs at least one run directory, got none")
    runs = [read_run(d) for d in dirs]
    targets = sorted({r["target"] for r in runs})
    if len(runs) > 1 and targets != ["pose"]:
        raise ExportError(f"several runs make one bundle only as a pose ensemble; these train {targets}")
    for d, r in zip(dirs[1:], runs[1:], strict=True):
        if r["data"]["data_fingerprint"] != runs[0]["data"]["data_fingerprint"]:
            raise ExportError(f"{d} was trained on another data set than {dirs[0]}: one bundle, one data set")
    root = data_root or runs[0]["data"].get("root")
    if root is None:
        raise ExportError(f"{dirs[0]}/run.json does not name its data set; pass the data set directory")
    data = BoomboxData(root)
    for r in runs:
        check_data(r, data)
    checkpoints = [best_checkpoint(d) for d in dirs]
    c, m, f = (int(v) for v in data.features.shape[1:])
    input_shape = [1, c, m, f]
    picks = runs[0]["split"]["test"] if len(runs[0]["split"]["test"]) else runs[0]["split"]["val"]
    features = np.stack([np.asarray(data.features[i], dtype=np.float32) for i in picks[:check_samples]])
    variance_scale: float | None = None  # the pose ensemble's; an image network has none
    if targets == ["pose"]:
        ensemble = pose_ensemble(dirs, runs, data.box, views=DEFAULT_VIEWS if views is None else views)
        if ensemble.timing:
            raise ExportError(
                f"{dirs[0]} reads {ensemble.timing} timing inputs besides the features (--timing); the bundle's "
                "input is the features alone"
            )
        variance_scale = calibrate(ensemble, data, runs[0]["split"]["val"], progress=False)
        net: torch.nn.Module = ensemble
        output, output_shape, n_views = "pose", [1, len(POSE_LAYOUT)], len(ensemble.views)
    else:
        module = load_module(checkpoints[0])
        if not isinstance(module, BoomboxModule):
            raise ExportError(f"{checkpoints[0]} holds a pose network, but {dirs[0]}/run.json names {targets[0]}")
        image_net = module.net.eval()
        net = image_net
        camera = data.manifest["camera"]
        output, output_shape, n_views = (
            "image",
            [1, image_net.out_channels, int(camera["height_px"]), int(camera["width"])],
            1,
        )
    with torch.no_grad():
        produced = list(net(torch.from_numpy(features[:1])).shape)
    if produced != output_shape:
        raise ExportError(f"the network gives an output of shape {produced}, the bundle needs {output_shape}")
    document = bundle_document(
        runs, data.manifest, input_shape, output_shape, views=n_views, variance_scale=variance_scale
    )
    exporter, diff = write_bundle(net, features, document, out, tolerance=tolerance, output=output)
    return {
        "path": str(out),
        "exporter": exporter,
        "opset": OPSET,
        "max_abs_diff": diff,
        "variance_scale": variance_scale,
        "input_shape": input_shape,
        "output_shape": output_shape,
        "checkpoints": [str(c) for c in checkpoints],
        "members": len(runs),
        "views": n_views,
    }


def write_bundle(
    net: torch.nn.Module,
    features: np.ndarray,
    document: str,
    out: str | os.PathLike[str],
    *,
    tolerance: float = 1e-4,
    output: str = "image",
) -> tuple[str, float]:
    """Exports ``net`` to ``out`` as one ONNX file carrying ``document`` (the ``boombox.bundle`` JSON), its
    output named ``output`` ("image" or "pose"), checked against PyTorch on ``features`` [N, C, M, F]; (the
    exporter used, the max abs difference)."""
    import onnx

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        raw = Path(tmp) / "model.onnx"
        with torch.no_grad():
            exporter = _export(net, torch.from_numpy(features[:1]), raw, output)
        model = onnx.load(str(raw), load_external_data=True)
        onnx.checker.check_model(model)
        inputs = [i.name for i in model.graph.input]
        outputs = [o.name for o in model.graph.output]
        if inputs != ["features"] or outputs != [output]:
            raise ExportError(
                f"the exported graph has inputs {inputs} and outputs {outputs}, expected ['features'] and [{output!r}]"
            )
        del model.metadata_props[:]
        entry = model.metadata_props.add()
        entry.key, entry.value = boombox_rs.BUNDLE_METADATA_KEY, document
        buffer = io.BytesIO()
        onnx.save_model(model, buffer)
        staged = Path(tmp) / "bundle.onnx"
        staged.write_bytes(buffer.getvalue())
        diff = check_onnx(staged, net, features, tolerance=tolerance, output=output)
        staged.replace(out)
    return exporter, diff


def export_untrained(out: str | os.PathLike[str], *, seed: int = 0, arch: str = "pose") -> list[Path]:
    """Bundles with untrained (seeded) weights and the metadata of the default features, detector and box,
    for testing and timing a deployment before a model is trained (their predictions mean nothing):
    ``out``/boombox_pose.onnx (``arch`` "pose": one ``PoseNet``, BatchNorms folded, on the shipped bundle's views
    of the box), or the paper's
    ``out``/boombox_rgb.onnx and boombox_depth.onnx (``arch`` "paper")."""
    out = Path(out)
    features = boombox_rs.FeatureConfig()
    box = boombox_rs.BoxDescription()
    shape = [1, features.channels, features.n_mels, features.frames]
    x = np.random.default_rng(seed).random((2, *shape[1:]), dtype=np.float32)
    camera = box.camera
    common = {
        "feature_config": features.to_dict(),
        "feature_fingerprint": features.fingerprint(),
        "detector_config": boombox_rs.DetectorConfig().to_dict(),
        "box": box.to_dict(),
        "input_shape": shape,
    }
    untrained = {"data_fingerprint": "untrained", "epochs": 0, "train_samples": 0, "metrics": {}}
    torch.manual_seed(seed)
    if arch == "pose":
        views = views_of(box, DEFAULT_VIEWS)
        member = PoseNet(in_channels=features.channels, n_mels=features.n_mels).fused()
        ensemble = PoseEnsemble([member], views).eval()
        document = boombox_rs.bundle_metadata(
            common
            | {
                "output": "pose",
                "pose_layout": list(POSE_LAYOUT),
                "output_shape": [1, len(POSE_LAYOUT)],
                "training": untrained | {"members": 1, "views": len(views)},
            }
        )
        write_bundle(ensemble, x, document, out / "boombox_pose.onnx", output="pose")
        return [out / "boombox_pose.onnx"]
    if arch != "paper":
        raise ExportError(f"arch must be 'pose' or 'paper', got {arch!r}")
    paths = []
    images: tuple[tuple[Target, int], ...] = (("rgb", 3), ("depth", 1))
    for target, k in images:
        net = EncoderDecoder(in_channels=features.channels, target=target).eval()
        document = boombox_rs.bundle_metadata(
            common
            | {
                "output": target,
                "mask_thresholds": {"rgb": DEFAULT_RGB_THRESHOLD, "depth_mm": DEFAULT_DEPTH_THRESHOLD_MM},
                "depth_scale": DEPTH_SCALE,
                "output_shape": [1, k, camera.height_px, camera.width],
                "training": untrained,
            }
        )
        write_bundle(net, x, document, out / f"boombox_{target}.onnx")
        paths.append(out / f"boombox_{target}.onnx")
    return paths
