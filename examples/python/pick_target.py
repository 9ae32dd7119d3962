"""A robot's side of the Boombox, with no ROS installed: subscribe to boomboxd's ROS 2 detections over
Zenoh (rmw_zenoh's wire format, ROS 2 Jazzy), decode them with rosbags, and print each pick target in
the robot's frame (the bin's `/tf_static` applied) as one JSON line.

    python examples/python/pick_target.py --connect tcp/127.0.0.1:7447 [--namespace /bin3] [--count 1]

boomboxd runs with `--zenoh tcp/127.0.0.1:7447` (a Zenoh router there: `zenohd`, or rmw_zenoh's
`ros2 run rmw_zenoh_cpp rmw_zenohd`). The detections are TRANSIENT_LOCAL, so a script started
after a drop gets the latest pick at once. Needs `pip install eclipse-zenoh rosbags`.
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import sys
import time
from typing import Any

import zenoh
import zenoh.ext
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

# vision_msgs 4.x (Jazzy); rosbags' ROS 2 stores have the other types.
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
DETECTIONS = "vision_msgs/msg/Detection3DArray"
TF = "tf2_msgs/msg/TFMessage"
# How long a detection waits for the bin's transform before it is printed in the bin frame, s.
TF_WAIT_S = 2.0


def typestore() -> Any:
    """ROS 2 Jazzy's types, with vision_msgs."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for name, text in VISION_MSGS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def key_expr(store: Any, domain: int, topic: str, type_name: str) -> str:
    """rmw_zenoh's key expression of a topic: domain, topic, DDS type name, RIHS01 type hash."""
    package, kind, name = type_name.split("/")
    dds = f"{package}::{kind}::dds_::{name}_"
    return f"{domain}/{topic.strip('/')}/{dds}/{store.hash_rihs01(type_name)}"


def yaw_of(q: Any) -> float:
    """The rotation about z of a quaternion that only turns about z."""
    return 2.0 * math.atan2(q.z, q.w)


def pick_target(detection: Any, bin_in_parent: tuple[float, float, float, float] | None, frame: str) -> dict:
    """A detection as a pick: the block's centre and yaw in the parent frame when the bin's
    transform is known (else in the bin frame), the gripper's opening (the block's short side), the
    shape and how far to trust it."""
    pose = detection.results[0].pose.pose
    hypothesis = detection.results[0].hypothesis
    x, y, z, yaw = pose.position.x, pose.position.y, pose.position.z, yaw_of(pose.orientation)
    if bin_in_parent is not None:
        bx, by, bz, byaw = bin_in_parent
        c, s = math.cos(byaw), math.sin(byaw)
        x, y, z, yaw = bx + c * x - s * y, by + s * x + c * y, bz + z, yaw + byaw
    size = detection.bbox.size
    return {
        "frame_id": frame,
        "event": detection.id,
        "shape": hypothesis.class_id,
        "confidence": hypothesis.score,
        "x": x,
        "y": y,
        "z": z,
        "yaw": math.remainder(yaw, math.pi),
        "grip_width": min(size.x, size.y),
        "trust": "pick" if hypothesis.score >= 0.3 else "look with a camera first",
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connect", action="append", default=[], help="Zenoh endpoint (repeatable)")
    parser.add_argument("--domain", type=int, default=0, help="ROS_DOMAIN_ID of boomboxd's [ros]")
    parser.add_argument("--namespace", default="", help="boomboxd's [ros] namespace, e.g. /bin3")
    parser.add_argument("--count", type=int, default=0, help="exit after this many picks (0: run on)")
    parser.add_argument("--timeout", type=float, default=0.0, help="give up after this many seconds without one")
    args = parser.parse_args(argv)

    store = typestore()
    config = zenoh.Config()
    config.insert_json5("mode", '"client"' if args.connect else '"peer"')
    if args.connect:
        config.insert_json5("connect/endpoints", json.dumps(args.connect))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    # As a TRANSIENT_LOCAL subscription of rmw_zenoh: ask the publishers' caches for what they hold.
    history = zenoh.ext.HistoryConfig(detect_late_publishers=True)
    samples: queue.Queue = queue.Queue()
    subscribers = [
        zenoh.ext.declare_advanced_subscriber(
            session,
            key_expr(store, args.domain, topic, type_name),
            lambda s, t=type_name: samples.put((t, bytes(s.payload.to_bytes()))),
            history=history,
        )
        for topic, type_name in [(f"{args.namespace}/boombox/detections", DETECTIONS), ("/tf_static", TF)]
    ]
    bin_in_parent = None
    frame = "boombox"
    picks = 0
    # Detections that came before the bin's transform wait for it a moment (both come at once from
    # the publishers' caches, in either order).
    pending: list[Any] = []
    tf_deadline = 0.0
    try:
        while args.count == 0 or picks < args.count:
            wait = args.timeout or None
            if pending:
                wait = max(0.0, tf_deadline - time.monotonic())
            try:
                type_name, payload = samples.get(timeout=wait)
            except queue.Empty:
                if not pending:
                    print(f"no detection within {args.timeout} s", file=sys.stderr)
                    return 1
                type_name, payload = None, b""
            if type_name == TF:
                for t in store.deserialize_cdr(payload, TF).transforms:
                    if t.child_frame_id == "boombox":
                        tr, rot = t.transform.translation, t.transform.rotation
                        bin_in_parent = (tr.x, tr.y, tr.z, yaw_of(rot))
                        frame = t.header.frame_id
            elif type_name == DETECTIONS:
                if not pending:
                    tf_deadline = time.monotonic() + TF_WAIT_S
                pending.extend(store.deserialize_cdr(payload, DETECTIONS).detections)
            if pending and (bin_in_parent is not None or time.monotonic() >= tf_deadline):
                for detection in pending[: (args.count - picks) if args.count else None]:
                    print(json.dumps(pick_target(detection, bin_in_parent, frame)), flush=True)
                    picks += 1
                pending.clear()
    finally:
        for s in subscribers:
            s.undeclare()
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
