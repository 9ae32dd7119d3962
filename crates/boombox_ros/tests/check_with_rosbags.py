"""Cross-check: read the CDR of boombox_ros's messages with rosbags' ROS 2 Jazzy typestore.

Usage: check_with_rosbags.py DIR

DIR holds what the Rust test (tests/rosbags.rs) wrote: manifest.json ({"messages": [{"stem",
"type"}], "hashes": [[distro, type, hash]]}), and per message STEM.cdr (the bytes of
boombox_ros::to_cdr) and STEM.json (the values, fields in the Rust struct's order). For each
message: rosbags deserializes the CDR, every field (names and order too) is compared with the
JSON, rosbags serializes the message again and the bytes must equal the Rust bytes. Every hash of
the Rust table must equal rosbags' hash_rihs01. Exits non-zero naming the first mismatch.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

# vision_msgs 4.x (Jazzy), which rosbags' stores do not hold: its .msg files.
VISION_MSGS = {
    "vision_msgs/msg/ObjectHypothesis": "string class_id\nfloat64 score\n",
    "vision_msgs/msg/ObjectHypothesisWithPose": (
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n"
    ),
    "vision_msgs/msg/BoundingBox3D": "geometry_msgs/Pose center\ngeometry_msgs/Vector3 size\n",
    "vision_msgs/msg/Detection3D": (
        "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
        "vision_msgs/BoundingBox3D bbox\nstring id\n"
    ),
    "vision_msgs/msg/Detection3DArray": "std_msgs/Header header\nvision_msgs/Detection3D[] detections\n",
}
STORES = {"jazzy": Stores.ROS2_JAZZY}


def typestore(distro: str):
    store = get_typestore(STORES[distro])
    types = {}
    for name, text in VISION_MSGS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def compare(path: str, decoded, expected) -> None:
    """Raises AssertionError at the first field of `decoded` (rosbags) that is not `expected` (JSON)."""
    if dataclasses.is_dataclass(decoded):
        names = [f.name for f in dataclasses.fields(decoded) if not f.name.startswith("__")]
        assert isinstance(expected, dict), f"{path}: expected a message, the JSON has {expected!r}"
        assert names == list(expected), f"{path}: rosbags' fields {names}, the Rust fields {list(expected)}"
        for name in names:
            compare(f"{path}.{name}", getattr(decoded, name), expected[name])
    elif hasattr(decoded, "tolist"):  # numpy arrays: uint8[] and float64[36]
        compare(path, decoded.tolist(), expected)
    elif isinstance(decoded, list):
        assert isinstance(expected, list), f"{path}: rosbags has a list, the JSON has {expected!r}"
        assert len(decoded) == len(expected), f"{path}: rosbags has {len(decoded)} items, the JSON {len(expected)}"
        for i, (d, e) in enumerate(zip(decoded, expected, strict=True)):
            compare(f"{path}[{i}]", d, e)
    else:
        assert type(decoded) is type(expected) or (
            isinstance(decoded, (int, float)) and isinstance(expected, (int, float)) and not isinstance(decoded, bool)
        ), f"{path}: rosbags has {decoded!r} ({type(decoded).__name__}), the JSON {expected!r}"
        assert decoded == expected, f"{path}: rosbags decoded {decoded!r}, the Rust value is {expected!r}"


def main() -> int:
    folder = Path(sys.argv[1])
    manifest = json.loads((folder / "manifest.json").read_text())
    store = typestore("jazzy")
    for entry in manifest["messages"]:
        stem, type_name = entry["stem"], entry["type"]
        raw = (folder / f"{stem}.cdr").read_bytes()
        expected = json.loads((folder / f"{stem}.json").read_text())
        decoded = store.deserialize_cdr(raw, type_name)
        compare(type_name, decoded, expected)
        again = bytes(store.serialize_cdr(decoded, type_name))
        if again != raw:
            pairs = enumerate(zip(again, raw, strict=False))
            at = next((i for i, (a, b) in pairs if a != b), min(len(again), len(raw)))
            print(
                f"{type_name}: rosbags re-serializes {len(again)} bytes, Rust wrote {len(raw)}; "
                f"first difference at byte {at}: rosbags {again[at : at + 8].hex()} Rust {raw[at : at + 8].hex()}"
            )
            return 1
        print(f"{type_name}: {len(raw)} bytes, fields and bytes equal")

    stores = {"jazzy": store}
    for distro, type_name, rust_hash in manifest["hashes"]:
        if distro not in stores:
            stores[distro] = typestore(distro)
        hash_ = stores[distro].hash_rihs01(type_name)
        if hash_ != rust_hash:
            print(f"{distro} {type_name}: rosbags' RIHS01 is {hash_}, the Rust table has {rust_hash}")
            return 1
    print(f"{len(manifest['hashes'])} type hashes equal")
    print("check_with_rosbags: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
