"""boomboxd's robot outputs, on loopback only, against the reference implementations:

- an in-process Zenoh router (eclipse-zenoh) that `boomboxd run --source sim --zenoh ...` connects to;
- a subscriber on the key expression rmw_zenoh would use, built here from rosbags' own RIHS01 hash
  (a wrong hash in boomboxd's table and nothing arrives), receives the Detection3DArray of each
  simulated drop; rosbags' CDR deserialiser decodes it to the pose boomboxd printed, and the sample
  carries rmw_zenoh's attachment (sequence number, source time, GID);
- the node's and the publishers' liveliness tokens are rmw_zenoh's (`@ros2_lv/...`);
- a subscriber that connects late (an advanced subscriber asking the publishers' caches, as an
  rmw_zenoh TRANSIENT_LOCAL subscription does) still gets the latest pick, and so does the robot-side
  example, in the robot's frame through `/tf_static`;
- the fleet's keys: the JSON pose under boombox/<site>/<bin>/pose, `get("boombox/**/pose")` answered
  by the bin's queryable, and its liveliness token.
"""

from __future__ import annotations

import json
import math
import queue
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh
import zenoh.ext

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples" / "python"))
import pick_target  # noqa: E402

MODELS = ROOT / "models"
BIN_POSITION = (1.5, -0.25, 0.8)
BIN_YAW = math.pi / 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def router() -> Iterator[tuple[Any, str]]:
    """An in-process Zenoh router on a free loopback port, and its endpoint."""
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    yield session, endpoint
    session.close()


@pytest.fixture(scope="module")
def store() -> Any:
    return pick_target.typestore()


def _start(
    boomboxd: Path, endpoint: str, tmp_path: Path, drops: int, realtime: bool, ros: bool = True
) -> subprocess.Popen:
    config = tmp_path / "boomboxd.toml"
    config.write_text(
        f"[ros]\nenabled = {str(ros).lower()}\nbin_position = [{', '.join(map(str, BIN_POSITION))}]\n"
        f'bin_yaw = {BIN_YAW}\n[fleet]\nsite = "lab"\nbin = "bin7"\n'
    )
    assert (MODELS / "boombox_pose.onnx").exists(), "the shipped pose bundle is in models/"
    cmd = [boomboxd, "run", "--source", "sim:0:1", "--drops", str(drops), "--model", MODELS, "--zenoh", endpoint]
    cmd += ["--config", config] + (["--realtime"] if realtime else [])
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    return err


def _predicted(line: dict) -> dict:
    assert line["predicted"] is not None, line
    return line["predicted"]


class Printed:
    """The JSON lines a running boomboxd printed, by onset, read on as far as asked."""

    def __init__(self, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        self._stdout = proc.stdout
        self.events: dict[str, dict] = {}

    def next(self) -> dict:
        line = json.loads(self._stdout.readline())
        self.events[str(line["onset_ns"])] = line
        return line

    def event(self, onset: str, at_most: int = 10) -> dict:
        """The event of `onset`, reading up to `at_most` more lines for it."""
        for _ in range(at_most):
            if onset in self.events:
                break
            self.next()
        assert onset in self.events, (onset, sorted(self.events))
        return self.events[onset]


def test_a_simulated_drop_reaches_a_ros_subscriber_as_cdr_that_rosbags_decodes(
    router: tuple[Any, str], store: Any, boomboxd: Path, tmp_path: Path
) -> None:
    session, endpoint = router
    key = pick_target.key_expr(store, 0, "/boombox/detections", pick_target.DETECTIONS)
    samples: queue.Queue = queue.Queue()
    subscriber = session.declare_subscriber(
        key, lambda s: samples.put((bytes(s.payload.to_bytes()), bytes(s.attachment.to_bytes()), time.time_ns()))
    )
    tokens: queue.Queue = queue.Queue()
    liveliness = session.liveliness().declare_subscriber("@ros2_lv/**", lambda s: tokens.put(str(s.key_expr)))
    # Real time, so that the subscriptions are in place before the first drop is heard.
    proc = _start(boomboxd, endpoint, tmp_path, drops=3, realtime=True)
    assert proc.stdout is not None
    lines = [json.loads(line) for line in proc.stdout]
    err = _stop(proc)
    assert proc.returncode == 0, err
    assert len(lines) == 3, err
    got = [samples.get(timeout=10) for _ in lines]
    for line, (payload, attachment, received_ns) in zip(lines, got, strict=True):
        message = store.deserialize_cdr(payload, pick_target.DETECTIONS)
        assert message.header.frame_id == "boombox"
        (detection,) = message.detections
        predicted = _predicted(line)
        assert detection.id == str(line["onset_ns"])
        hypothesis = detection.results[0].hypothesis
        assert (hypothesis.class_id, hypothesis.score) == (predicted["shape"], predicted["confidence"])
        pose = detection.results[0].pose.pose
        assert (pose.position.x, pose.position.y) == (predicted["x"], predicted["y"])
        assert 2 * math.atan2(pose.orientation.z, pose.orientation.w) == pytest.approx(predicted["yaw"], abs=1e-12)
        assert (detection.bbox.size.x, detection.bbox.size.y) == (predicted["length"], predicted["width"])
        assert detection.bbox.center == pose
        # rmw_zenoh's attachment: sequence number, source time (ns since the epoch), GID.
        sequence = int.from_bytes(attachment[0:8], "little", signed=True)
        source_ns = int.from_bytes(attachment[8:16], "little", signed=True)
        assert len(attachment) == 33 and attachment[16] == 16, attachment.hex()
        assert 0 <= received_ns - source_ns < 10e9
        assert sequence == lines.index(line) + 1
    tokens_seen = set()
    while not tokens.empty():
        tokens_seen.add(tokens.get())
    node = [t for t in tokens_seen if "/NN/" in t]
    assert len(node) == 1 and node[0].startswith("@ros2_lv/0/") and node[0].endswith("/0/0/NN/%/%/boomboxd"), node
    zid = node[0].split("/")[2]
    hash_ = store.hash_rihs01(pick_target.DETECTIONS)
    # Entity 1 of node 0, the mangled topic, the DDS type, the hash, and the QoS in rmw_zenoh's
    # compact form: RELIABLE (the default: empty), TRANSIENT_LOCAL (1), KEEP_LAST (empty) depth 1.
    dds_type = "vision_msgs::msg::dds_::Detection3DArray_"
    expected = f"@ros2_lv/0/{zid}/0/1/MP/%/%/boomboxd/%boombox%detections/{dds_type}/{hash_}/:1:,1:,:,:,,"
    assert expected in tokens_seen, (expected, tokens_seen)
    subscriber.undeclare()
    liveliness.undeclare()


def test_a_late_subscriber_gets_the_latest_pick_and_the_fleet_its_state(
    router: tuple[Any, str], store: Any, boomboxd: Path, tmp_path: Path
) -> None:
    session, endpoint = router
    proc = _start(boomboxd, endpoint, tmp_path, drops=40, realtime=True)
    try:
        printed = Printed(proc)
        printed.next()
        # Subscribed after a drop: the detection comes from the publisher's cache (the latest one
        # when this subscribes; on a slow machine that may be a later drop than the first).
        key = pick_target.key_expr(store, 0, "/boombox/detections", pick_target.DETECTIONS)
        late: queue.Queue = queue.Queue()
        history = zenoh.ext.HistoryConfig(detect_late_publishers=True)
        subscriber = zenoh.ext.declare_advanced_subscriber(
            session, key, lambda s: late.put(bytes(s.payload.to_bytes())), history=history
        )
        (detection,) = store.deserialize_cdr(late.get(timeout=10), pick_target.DETECTIONS).detections
        cached = _predicted(printed.event(detection.id))
        assert detection.results[0].pose.pose.position.x == cached["x"]
        # The fleet: the bin's latest pose answers a query (the JSON line is printed before the
        # robot outputs publish, so the first query may come before it), and the bin is alive.
        replies: list[Any] = []
        for _ in range(20):
            replies = [r.ok for r in session.get("boombox/**/pose", timeout=10.0) if r.ok is not None]
            if replies:
                break
            time.sleep(0.25)
        assert [str(r.key_expr) for r in replies] == ["boombox/lab/bin7/pose"]
        pose = json.loads(bytes(replies[0].payload.to_bytes()))
        assert (pose["site"], pose["bin"], pose["frame_id"]) == ("lab", "bin7", "boombox")
        line = _predicted(printed.event(str(pose["onset_ns"])))
        assert (pose["x"], pose["y"], pose["shape"]) == (line["x"], line["y"], line["shape"])
        alive = [str(r.ok.key_expr) for r in session.liveliness().get("boombox/**", timeout=10.0) if r.ok is not None]
        assert alive == ["boombox/lab/bin7"]
        # The robot-side example, started late too: the pick in the robot's frame through /tf_static.
        example_args = ["--connect", endpoint, "--count", "1", "--timeout", "30"]
        example = subprocess.run(
            [sys.executable, ROOT / "examples" / "python" / "pick_target.py", *example_args],
            capture_output=True,
            text=True,
            timeout=90,
        )
        assert example.returncode == 0, example.stderr
        pick = json.loads(example.stdout)
        assert pick["frame_id"] == "world"
        # bin yaw pi/2: the bin's x is the world's y; its y the world's -x.
        predicted = _predicted(printed.event(pick["event"]))
        assert pick["x"] == pytest.approx(BIN_POSITION[0] - predicted["y"], abs=1e-9)
        assert pick["y"] == pytest.approx(BIN_POSITION[1] + predicted["x"], abs=1e-9)
        assert pick["grip_width"] == pytest.approx(predicted["width"])
        subscriber.undeclare()
    finally:
        err = _stop(proc)
    assert proc.returncode in (0, -signal.SIGTERM), err


def test_the_fleet_keys_alone_publish_every_pick(router: tuple[Any, str], boomboxd: Path, tmp_path: Path) -> None:
    """Without the ROS node (`[ros] enabled = false`) the fleet's keys still publish each drop."""
    session, endpoint = router
    poses: queue.Queue = queue.Queue()
    subscriber = session.declare_subscriber("boombox/*/*/pose", lambda s: poses.put(bytes(s.payload.to_bytes())))
    tokens: queue.Queue = queue.Queue()
    liveliness = session.liveliness().declare_subscriber("@ros2_lv/**", lambda s: tokens.put(str(s.key_expr)))
    proc = _start(boomboxd, endpoint, tmp_path, drops=2, realtime=True, ros=False)
    assert proc.stdout is not None
    lines = [json.loads(line) for line in proc.stdout]
    err = _stop(proc)
    assert proc.returncode == 0 and len(lines) == 2, err
    got = [json.loads(poses.get(timeout=10)) for _ in lines]
    assert [p["onset_ns"] for p in got] == [line["onset_ns"] for line in lines]
    assert tokens.empty(), "no ROS node without [ros]"
    subscriber.undeclare()
    liveliness.undeclare()
