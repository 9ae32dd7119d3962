"""Export of a trained network to one ONNX file carrying the bundle metadata the service reads.

The file has one input ``features`` [1, C, n_mels, frames] float32 and one output ``image``
[1, K, 128, 128] (K = 3 for RGB, 1 for depth; values in [0, 1], depth in mm / depth scale), the
network in eval mode (BatchNorm with its running statistics). Its ``metadata_props`` hold one key,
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
from pathlib import Path
from typing import Any

import numpy as np
import torch

import boombox_rs
from boombox.data import BoomboxData
from boombox.evaluate import DEFAULT_DEPTH_THRESHOLD_MM, DEFAULT_RGB_THRESHOLD, DEPTH_SCALE

log = logging.getLogger(__name__)

#: The ONNX opset the exporter targets (>= 17 as the service requires).
OPSET = 18


class ExportError(ValueError):
    """A run that cannot be exported, or an exported file that does not match PyTorch."""


def _export(net: torch.nn.Module, example: torch.Tensor, path: Path) -> str:
    """Writes ``net`` to ``path`` as one ONNX file; the name of the exporter that did it."""
    kwargs: dict[str, Any] = {"input_names": ["features"], "output_names": ["image"], "opset_version": OPSET}
    try:
        torch.onnx.export(net, (example,), str(path), dynamo=True, external_data=False, optimize=True, **kwargs)
        return "dynamo"
    except Exception as err:  # the new exporter failed: say so and use the legacy one
        log.warning("torch.onnx.export(dynamo=True) failed (%s); using the legacy TorchScript exporter", err)
        torch.onnx.export(net, (example,), str(path), dynamo=False, do_constant_folding=True, **kwargs)
        return "legacy"


def bundle_document(
    run: dict[str, Any], manifest: dict[str, Any], input_shape: list[int], output_shape: list[int]
) -> str:
    """The ``boombox.bundle`` JSON of a run on its data set, validated by ``boombox_rs.bundle_metadata``."""
    bundle_metadata = getattr(boombox_rs, "bundle_metadata", None)
    if bundle_metadata is None:
        raise ExportError("this boombox_rs has no bundle_metadata(); rebuild the wheel from a tree that has it")
    result = run.get("result", {})
    metrics = {k: float(v) for k, v in result.get("metrics", {}).items() if k.startswith("val_")}
    if result.get("best_val_iou") is not None:
        metrics["best_val_iou"] = float(result["best_val_iou"])
    doc = {
        "output": run["target"],
        "feature_config": manifest["feature_config"],
        "feature_fingerprint": manifest["feature_fingerprint"],
        "detector_config": manifest["detector_config"],
        "camera": manifest["camera"],
        "geometry": manifest["geometry"],
        "background": {
            "rgb": [float(c) for c in manifest["background"]["rgb"]],
            "depth_mm": float(manifest["background"]["depth_mm"]),
        },
        "mask_thresholds": {
            "rgb": float(run["mask_rule"]["rgb_threshold"]),
            "depth_mm": float(run["mask_rule"]["depth_threshold_mm"]),
        },
        "depth_scale": float(run.get("depth_scale", DEPTH_SCALE)),
        "input_shape": input_shape,
        "output_shape": output_shape,
        "training": {
            "data_fingerprint": manifest["data_fingerprint"],
            "epochs": int(result.get("epochs", 0)),
            "train_samples": int(run["train_samples"]),
            "metrics": metrics,
        },
    }
    return bundle_metadata(doc)


def check_onnx(path: Path, net: torch.nn.Module, features: np.ndarray, *, tolerance: float = 1e-4) -> float:
    """Max abs difference between onnxruntime and PyTorch over ``features`` [N, C, M, F]; an error above
    ``tolerance``."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    worst = 0.0
    with torch.no_grad():
        for sample in features:
            x = np.ascontiguousarray(sample[None], dtype=np.float32)
            (got,) = session.run(["image"], {"features": x})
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
    run_dir: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    data_root: str | os.PathLike[str] | None = None,
    check_samples: int = 8,
    tolerance: float = 1e-4,
) -> dict[str, Any]:
    """Exports a run's best network to ``out`` (one .onnx file); {"path", "exporter", "max_abs_diff",
    "input_shape", "output_shape", "checkpoint"}."""
    from boombox.train import best_checkpoint, check_data, load_module, read_run

    run = read_run(run_dir)
    root = data_root or run["data"].get("root")
    if root is None:
        raise ExportError(f"{run_dir}/run.json does not name its data set; pass the data set directory")
    data = BoomboxData(root)
    check_data(run, data)
    checkpoint = best_checkpoint(run_dir)
    net = load_module(checkpoint).net.eval()
    c, m, f = (int(s) for s in data.features.shape[1:])
    input_shape = [1, c, m, f]
    camera = data.manifest["camera"]
    output_shape = [1, net.out_channels, int(camera["height_px"]), int(camera["width"])]
    picks = run["split"]["test"] if len(run["split"]["test"]) else run["split"]["val"]
    features = np.stack([np.asarray(data.features[i], dtype=np.float32) for i in picks[:check_samples]])
    with torch.no_grad():
        produced = list(net(torch.from_numpy(features[:1])).shape)
    if produced != output_shape:
        raise ExportError(f"the network makes images of shape {produced}, the bundle needs {output_shape}")
    document = bundle_document(run, data.manifest, input_shape, output_shape)
    exporter, diff = write_bundle(net, features, document, out, tolerance=tolerance)
    return {
        "path": str(out),
        "exporter": exporter,
        "opset": OPSET,
        "max_abs_diff": diff,
        "input_shape": input_shape,
        "output_shape": output_shape,
        "checkpoint": str(checkpoint),
    }


def write_bundle(
    net: torch.nn.Module,
    features: np.ndarray,
    document: str,
    out: str | os.PathLike[str],
    *,
    tolerance: float = 1e-4,
) -> tuple[str, float]:
    """Exports ``net`` to ``out`` as one ONNX file carrying ``document`` (the ``boombox.bundle`` JSON),
    checked against PyTorch on ``features`` [N, C, M, F]; (the exporter used, the max abs difference)."""
    import onnx

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        raw = Path(tmp) / "model.onnx"
        with torch.no_grad():
            exporter = _export(net, torch.from_numpy(features[:1]), raw)
        model = onnx.load(str(raw), load_external_data=True)
        onnx.checker.check_model(model)
        inputs = [i.name for i in model.graph.input]
        outputs = [o.name for o in model.graph.output]
        if inputs != ["features"] or outputs != ["image"]:
            raise ExportError(
                f"the exported graph has inputs {inputs} and outputs {outputs}, expected ['features'] and ['image']"
            )
        del model.metadata_props[:]
        entry = model.metadata_props.add()
        entry.key, entry.value = boombox_rs.BUNDLE_METADATA_KEY, document
        buffer = io.BytesIO()
        onnx.save_model(model, buffer)
        staged = Path(tmp) / "bundle.onnx"
        staged.write_bytes(buffer.getvalue())
        diff = check_onnx(staged, net, features, tolerance=tolerance)
        staged.replace(out)
    return exporter, diff


def export_untrained(out: str | os.PathLike[str], *, seed: int = 0) -> list[Path]:
    """``out``/boombox_rgb.onnx and boombox_depth.onnx: the paper's networks with untrained (seeded)
    weights and the bundle metadata of the default features, detector, camera and box — for testing
    and timing a deployment before a model is trained. Their predictions mean nothing."""
    from boombox.model import EncoderDecoder

    out = Path(out)
    features = boombox_rs.FeatureConfig()
    camera = boombox_rs.CameraModel()
    background = boombox_rs.background(camera=camera)
    rgb = np.asarray(background["rgb"], dtype=np.float64).reshape(-1, 3).mean(axis=0)
    depth = float(np.median(np.asarray(background["depth"])))
    shape = [1, features.channels, features.n_mels, features.frames]
    x = np.random.default_rng(seed).random((2, *shape[1:]), dtype=np.float32)
    for target, k in (("rgb", 3), ("depth", 1)):
        torch.manual_seed(seed)
        net = EncoderDecoder(in_channels=features.channels, target=target).eval()
        document = boombox_rs.bundle_metadata(
            {
                "output": target,
                "feature_config": features.to_dict(),
                "feature_fingerprint": features.fingerprint(),
                "detector_config": boombox_rs.DetectorConfig().to_dict(),
                "camera": camera.to_dict(),
                "geometry": boombox_rs.BoxGeometry().to_dict(),
                "background": {"rgb": [float(c) for c in rgb], "depth_mm": depth},
                "mask_thresholds": {"rgb": DEFAULT_RGB_THRESHOLD, "depth_mm": DEFAULT_DEPTH_THRESHOLD_MM},
                "depth_scale": DEPTH_SCALE,
                "input_shape": shape,
                "output_shape": [1, k, camera.height_px, camera.width],
                "training": {"data_fingerprint": "untrained", "epochs": 0, "train_samples": 0, "metrics": {}},
            }
        )
        write_bundle(net, x, document, out / f"boombox_{target}.onnx")
    return [out / "boombox_rgb.onnx", out / "boombox_depth.onnx"]
