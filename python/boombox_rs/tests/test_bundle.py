"""Model bundle metadata: Python writes through the Rust definition the service reads."""

import json

import pytest

import boombox_rs as bb


def metadata(output: str = "rgb") -> dict:
    """A valid document of the given output kind: a pose network's or one of the paper's image networks."""
    features = bb.FeatureConfig()
    box = bb.BoxDescription()
    doc = {
        "output": output,
        "feature_config": features.to_dict(),
        "feature_fingerprint": features.fingerprint(),
        "detector_config": bb.DetectorConfig().to_dict(),
        "box": box.to_dict(),
        "input_shape": [1, *features.feature_shape],
        "training": {"data_fingerprint": "ab12", "epochs": 3, "train_samples": 64, "metrics": {"val_iou": 0.25}},
    }
    if output == "pose":
        return doc | {
            "pose_layout": list(bb.POSE_ENTRIES),
            "output_shape": [1, len(bb.POSE_ENTRIES)],
            "training": doc["training"] | {"members": 2, "views": 2},
        }
    return doc | {
        "mask_thresholds": {"rgb": 60.0, "depth_mm": 12.0},
        "depth_scale": 430.0,
        "output_shape": [1, 3 if output == "rgb" else 1, box.camera.height_px, box.camera.width],
    }


def test_round_trip_adds_the_format_version() -> None:
    for output in ("pose", "rgb", "depth"):
        text = bb.bundle_metadata(metadata(output))
        back = bb.read_bundle_metadata(text)
        assert back["format_version"] == bb.BUNDLE_FORMAT_VERSION
        want = json.loads(json.dumps(metadata(output)))
        want["training"].setdefault("members", 1)
        want["training"].setdefault("views", 1)
        assert {k: v for k, v in back.items() if k != "format_version"} == want
    assert bb.BUNDLE_METADATA_KEY == "boombox.bundle"


def test_a_fingerprint_of_other_features_is_refused() -> None:
    m = metadata()
    m["feature_fingerprint"] = bb.FeatureConfig(n_mels=64).fingerprint()
    with pytest.raises(bb.ConfigError, match="feature_fingerprint"):
        bb.bundle_metadata(m)


def test_shapes_and_unknown_keys_are_refused() -> None:
    m = metadata("depth")
    m["output_shape"] = [1, 3, 128, 128]
    with pytest.raises(bb.ConfigError, match=r"output_shape.*\[1, 1, 128, 128\]"):
        bb.bundle_metadata(m)
    m = metadata("pose")
    m["output_shape"] = [1, 12]
    with pytest.raises(bb.ConfigError, match=r"output_shape.*\[1, 13\]"):
        bb.bundle_metadata(m)
    m = metadata()
    m["training"]["learning_rate"] = 1e-3
    with pytest.raises(bb.ConfigError, match="learning_rate"):
        bb.bundle_metadata(m)
    m = metadata()
    m["background"] = {"rgb": [180.0, 170.0, 150.0], "depth_mm": 420.0}  # format 1 kept it beside the box
    with pytest.raises(bb.ConfigError, match="unknown field `background`"):
        bb.bundle_metadata(m)


def test_each_output_kind_has_only_its_own_fields() -> None:
    m = metadata("pose") | {"depth_scale": 430.0}
    with pytest.raises(bb.ConfigError, match="depth_scale.*only image networks"):
        bb.bundle_metadata(m)
    m = metadata("rgb") | {"pose_layout": list(bb.POSE_ENTRIES)}
    with pytest.raises(bb.ConfigError, match="pose_layout.*only pose networks"):
        bb.bundle_metadata(m)
    m = metadata("pose")
    del m["pose_layout"]
    with pytest.raises(bb.ConfigError, match="pose_layout.*missing"):
        bb.bundle_metadata(m)


def test_another_format_version_says_so() -> None:
    doc = json.loads(bb.bundle_metadata(metadata()))
    doc["format_version"] = bb.BUNDLE_FORMAT_VERSION + 1
    with pytest.raises(bb.ConfigError, match=f"format_version is {bb.BUNDLE_FORMAT_VERSION + 1}, expected 2"):
        bb.read_bundle_metadata(json.dumps(doc))
