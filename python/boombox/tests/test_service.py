"""The service against the training side: bundles exported by ``boombox export`` run in ``boomboxd``
(tract), whose MCAP log decodes with the Python ``mcap`` readers and Foxglove's schemas. The pose
ensemble: the features boomboxd logs equal ``boombox_rs.log_mel`` on the audio read back from the same log,
bit for bit, and onnxruntime on them, decoded and drawn by ``boombox_rs.decode_pose`` / ``render_pose``,
gives the pose, the images and the truth scores the service reported. The paper's image networks: their
predicted images equal onnxruntime's. Bundles that do not fit the service are refused, naming the field."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest
from fixtures_train import shared_run

import boombox_rs
from boombox.export import export_run
from boombox.scoring import DEPTH_SCALE

ROOT = Path(__file__).resolve().parents[3]
SHAPES = ("cube", "small_cuboid", "large_cuboid")


def _boomboxd() -> Path:
    """The boomboxd binary of this tree, as `make test-rust` builds it (the same cargo command, so that
    nothing is built again when it has run)."""
    if "BOOMBOXD" in os.environ:
        return Path(os.environ["BOOMBOXD"])
    cmd = ["cargo", "test", "--workspace", "--exclude", "boombox_rs", "--no-run", "-q"]
    built = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    path = ROOT / "target" / "debug" / "boomboxd"
    assert path.exists(), f"no boomboxd binary at {path}"
    return path


def _replay(models: Path, session: Path, log: Path) -> list[dict]:
    """The JSON lines of ``boomboxd replay`` of ``session`` with the bundle in ``models``, logging to ``log``."""
    done = subprocess.run(
        [str(_boomboxd()), "replay", str(session), "--model", str(models), "--log", str(log)],
        capture_output=True,
        text=True,
        env=os.environ | {"RUST_LOG": "warn"},
    )
    assert done.returncode == 0, done.stderr
    return [json.loads(line) for line in done.stdout.splitlines()]


def _bundle(path: Path) -> dict:
    model = onnx.load(str(path))
    return boombox_rs.read_bundle_metadata({p.key: p.value for p in model.metadata_props}["boombox.bundle"])


def _onnx(path: Path):  # noqa: ANN202
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


@pytest.fixture(scope="module")
def service_run(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """A briefly trained pose ensemble (two runs of one split), exported as `boombox export` does into a
    models directory, and a simulated session of three drops replayed through boomboxd with it."""
    base = tmp_path_factory.getbasetemp()
    out = tmp_path_factory.mktemp("service")
    models = out / "models"
    runs = [shared_run(base, "pose"), shared_run(base, "pose", seed=1)]
    exported = export_run(runs, models / "boombox_pose.onnx", check_samples=2)
    assert (exported["members"], exported["views"]) == (2, 2)
    session = out / "session.mcap"
    boombox_rs.simulate_session(session, seed=0, session_id=7, drops=3)
    log = out / "log.mcap"
    lines = _replay(models, session, log)
    bundle = _bundle(models / "boombox_pose.onnx")
    return {
        "models": models,
        "session": session,
        "log": log,
        "lines": lines,
        "box": boombox_rs.BoxDescription.from_dict(bundle["box"]),
    }


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The paper's RGB and depth networks, briefly trained and exported, on a simulated session."""
    base = tmp_path_factory.getbasetemp()
    out = tmp_path_factory.mktemp("service_paper")
    models = out / "models"
    for target in ("rgb", "depth"):
        export_run(shared_run(base, target), models / f"boombox_{target}.onnx", check_samples=2)
    session = out / "session.mcap"
    boombox_rs.simulate_session(session, seed=0, session_id=8, drops=2)
    log = out / "log.mcap"
    return {"models": models, "session": session, "log": log, "lines": _replay(models, session, log)}


def _messages(path: Path) -> dict[str, list]:
    """Every message of the log by topic, in log order: protobuf ones decoded with the schemas the file
    carries (Foxglove's), JSON ones parsed."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    by_topic: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None, "the log has a summary section"
        encodings = {c.topic: c.message_encoding for c in summary.channels.values()}
        protobuf = [t for t, e in encodings.items() if e == "protobuf"]
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=protobuf):
            by_topic.setdefault(channel.topic, []).append((message.log_time, decoded))
        for _, channel, message in reader.iter_messages(topics=[t for t in encodings if t not in protobuf]):
            by_topic.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
    return by_topic


def test_every_event_is_reported_with_its_pose_and_truth(service_run: dict) -> None:
    lines = service_run["lines"]
    truths = boombox_rs.read_session(service_run["session"])["truth"]
    assert len(lines) == len(truths) == 3
    blocks = service_run["box"].blocks
    for line, truth in zip(lines, truths, strict=True):
        assert line["version"] == 2 and line["event"]["len"] == 65024
        latency = line["latency"]
        assert latency["pose_ms"] > 0 and latency["rgb_ms"] is None and latency["depth_ms"] is None
        assert latency["total_ms"] >= latency["pose_ms"]
        assert line["located"] is None, "with a model the TDoA point is left out by default"
        p = line["predicted"]
        assert p is not None, "a pose network always says where the block is"
        assert p["shape"] in SHAPES and p["up"] in ("+x", "+y", "+z")
        assert 0.0 <= p["confidence"] <= 1.0 and 0.0 <= p["shape_probability"] <= 1.0
        assert p["confidence"] == pytest.approx(p["localization_probability"] * p["shape_probability"], rel=1e-9)
        assert p["sigma_cm"] > 0 and p["shape_fit"] is None and p["mask_agreement"] is None
        # The footprint is the predicted block's as it rests: the two horizontal sides of the face up.
        size = blocks[p["shape"]]
        sides = sorted((size[k] for k in range(3) if k != "xyz".index(p["up"][1])), reverse=True)
        assert [p["length"], p["width"]] == pytest.approx(sides)
        # The truth is the session's.
        t = line["truth"]
        assert (t["drop_id"], t["shape"]) == (truth["drop_id"], truth["shape"])
        assert (t["x"], t["y"], t["yaw"]) == pytest.approx(tuple(truth["pose"][k] for k in ("x", "y", "yaw")))
        assert 0.0 <= t["iou"] <= 1.0 and isinstance(t["localized"], bool)
        # The centre error of the drawn block: its distance from the true centre (to a pixel, 2 mm).
        distance = 100 * math.hypot(p["x"] - t["x"], p["y"] - t["y"])
        assert t["centre_error_cm"] == pytest.approx(distance, abs=0.2)


def test_the_log_decodes_with_foxglove_schemas(service_run: dict) -> None:
    topics = _messages(service_run["log"])
    for topic in (
        "/boombox/audio",
        "/boombox/events",
        "/boombox/features",
        "/boombox/predicted/rgb",
        "/boombox/predicted/depth",
        "/boombox/predicted/pose",
        "/boombox/scene",
    ):
        assert topic in topics, sorted(topics)
    lines = service_run["lines"]
    assert len(topics["/boombox/events"]) == len(topics["/boombox/predicted/pose"]) == 3
    for (_, pose), line in zip(topics["/boombox/predicted/pose"], lines, strict=True):
        p = line["predicted"]
        assert pose["onset_ns"] == line["onset_ns"] and pose["shape"] == p["shape"]
        assert (pose["x"], pose["y"], pose["yaw"]) == (p["x"], p["y"], p["yaw"])
        assert pose["confidence"] == p["confidence"] and 0.0 <= pose["confidence"] <= 1.0
        assert 100 * pose["sigma_m"] == pytest.approx(p["sigma_cm"], rel=1e-12)
    _, scene = topics["/boombox/scene"][0]
    assert [e.id for e in scene.entities] == ["bin", "predicted", "truth"] and scene.entities[0].cubes
    # The predicted block as it rests: its footprint, as tall as the block stands.
    cube = scene.entities[1].cubes[0]
    p = lines[0]["predicted"]
    assert (cube.size.x, cube.size.y) == pytest.approx((p["length"], p["width"]))
    assert (cube.pose.position.x, cube.pose.position.y) == pytest.approx((p["x"], p["y"]))
    _, rgb = topics["/boombox/predicted/rgb"][0]
    assert (rgb.encoding, rgb.width, rgb.height, len(rgb.data)) == ("rgb8", 128, 128, 128 * 128 * 3)
    _, depth = topics["/boombox/predicted/depth"][0]
    assert (depth.encoding, depth.width, depth.height, len(depth.data)) == ("32FC1", 128, 128, 128 * 128 * 4)


def test_the_poses_the_service_reports_are_the_python_side_s(service_run: dict) -> None:
    """The key check: the features boomboxd logged, run through onnxruntime on the same bundle and decoded
    with boombox_rs.decode_pose, give the pose boomboxd reported; its drawn images and truth scores are
    boombox_rs.render_pose's and boombox_rs.evaluate's."""
    topics = _messages(service_run["log"])
    recorded = boombox_rs.read_session(service_run["log"])
    audio, truths = recorded["audio"], boombox_rs.read_session(service_run["session"])["truth"]
    config = boombox_rs.FeatureConfig()
    net = _onnx(service_run["models"] / "boombox_pose.onnx")
    box = service_run["box"]
    assert box == boombox_rs.BoxDescription()  # the session's box, the service's default
    mirror_x = boombox_rs.mirror_channels(box, "x")
    centres = []
    for k, (line, truth) in enumerate(zip(service_run["lines"], truths, strict=True)):
        # The features are the wheel's log-mel of the logged audio, bit for bit.
        _, event = topics["/boombox/events"][k]
        e = event["event"]
        window = np.ascontiguousarray(audio[:, e["start"] : e["start"] + e["len"]])
        want = boombox_rs.log_mel(window, config)
        _, image = topics["/boombox/features"][k]
        features = np.frombuffer(image.data, dtype="<f4").reshape(want.shape)
        assert np.array_equal(features, want), f"event {k}: features differ by {np.max(np.abs(features - want))}"

        (output,) = net.run(["pose"], {"features": features[None].astype(np.float32)})
        decoded = boombox_rs.decode_pose(output[0], box=box)
        p = line["predicted"]
        assert math.hypot(p["x"] - decoded["x"], p["y"] - decoded["y"]) <= 1e-4
        # tract and onnxruntime agree to float32 rounding: far closer than the briefly trained network's
        # poses lie apart (below), so this would see another event's features or mirrored channels.
        assert (p["x"], p["y"]) == pytest.approx((decoded["x"], decoded["y"]), abs=1e-7)
        assert p["yaw"] == pytest.approx(decoded["yaw"], abs=1e-5)
        assert (p["shape"], p["up"]) == (decoded["shape"], decoded["up"])
        for key in ("confidence", "shape_probability", "localization_probability"):
            assert p[key] == pytest.approx(decoded[key], rel=1e-4, abs=1e-7), key
        assert p["sigma_cm"] == pytest.approx(100 * decoded["sigma_m"], rel=1e-5)
        (mirrored,) = net.run(["pose"], {"features": features[mirror_x][None].astype(np.float32)})
        assert abs(mirrored[0, 0] - output[0, 0]) > 1e-6, "the check sees a channel mixup"
        centres.append((decoded["x"], decoded["y"]))

        # The images the service logged are render_pose's of that output.
        drawn = boombox_rs.render_pose(output[0], box=box)
        _, logged_rgb = topics["/boombox/predicted/rgb"][k]
        rgb = np.frombuffer(logged_rgb.data, dtype=np.uint8).reshape(128, 128, 3).astype(np.int16)
        assert np.max(np.abs(rgb - drawn["rgb"].astype(np.int16))) <= 1
        _, logged_depth = topics["/boombox/predicted/depth"][k]
        depth = np.frombuffer(logged_depth.data, dtype="<f4").reshape(128, 128)
        assert np.mean(np.abs(depth - drawn["depth"]) < 0.01) > 0.999  # an edge pixel may fall either way

        # The truth scores are boombox_rs.evaluate's of the drawn mask against the true block drawn clean.
        true_view = boombox_rs.render(truth["position"], truth["rotation"], truth["shape"], noise=False)
        period = boombox_rs.yaw_period(truth["shape"], truth["face_up"])
        metrics = boombox_rs.evaluate(drawn["mask"], true_view["mask"], truth["pose"], period)
        t = line["truth"]
        assert t["iou"] == pytest.approx(metrics["iou"], abs=0.01) and t["localized"] == metrics["localized"]
        assert t["centre_error_cm"] == pytest.approx(metrics["centre_error_cm"], abs=0.05)
    spread = max(math.dist(a, b) for a in centres for b in centres)
    assert spread > 1e-6, f"the three drops' poses lie {spread} m apart: too close to tell them apart"


def _example(name: str) -> Path:
    _boomboxd()  # the same build puts the examples in target/debug/examples
    return ROOT / "target" / "debug" / "examples" / name


def test_run_bundle_example_finds_the_service_events(service_run: dict, tmp_path: Path) -> None:
    import soundfile

    session = boombox_rs.read_session(service_run["session"])
    wav = tmp_path / "session.wav"
    soundfile.write(wav, session["audio"].T, session["sample_rate"], subtype="PCM_16")
    done = subprocess.run(
        [str(_example("run_bundle")), str(service_run["models"]), str(wav)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    rate = session["sample_rate"]
    assert [round(x["onset_s"] * rate) for x in lines] == [x["event"]["onset"] for x in service_run["lines"]]
    for x, service in zip(lines, service_run["lines"], strict=True):
        # The same pose as the service's, from the same code.
        p = service["predicted"]
        assert x["pose"]["x"] == pytest.approx(p["x"], abs=1e-9) and x["pose"]["y"] == pytest.approx(p["y"], abs=1e-9)
        assert x["shape"] == p["shape"] and x["confidence"] == pytest.approx(p["confidence"], abs=1e-9)


def test_read_log_example_plots_an_event(service_run: dict, tmp_path: Path) -> None:
    out = tmp_path / "event.png"
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / "read_log.py"), str(service_run["log"]), str(out), "1"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "event 1 of 3" in done.stdout and out.stat().st_size > 10_000


def test_capture_wav_example_records_what_alsa_delivers(tmp_path: Path) -> None:
    import soundfile

    # ALSA's file plugin as a 4-channel capture device (shared/design/capture-testing.md).
    rng = np.random.default_rng(3)
    frames = 44_100
    audio = rng.integers(-20_000, 20_000, size=(frames, 4), dtype=np.int16)
    raw = tmp_path / "in.raw"
    audio.astype("<i2").tofile(raw)
    conf = tmp_path / "asound.conf"
    conf.write_text(
        'pcm.boombox_test {\n  type file\n  slave.pcm { type null }\n  file "/dev/null"\n'
        f'  infile "{raw}"\n  format "raw"\n  hint {{ show on description "Boombox test capture" }}\n}}\n'
        "defaults.pcm.minperiodtime 5000\n"
    )
    out = tmp_path / "out.wav"
    done = subprocess.run(
        [str(_example("capture_wav")), "alsa:boombox_test", str(out), "0.5"],
        capture_output=True,
        text=True,
        env=os.environ | {"ALSA_CONFIG_PATH": str(conf), "RUST_LOG": "warn"},
    )
    assert done.returncode == 0, done.stderr
    got, rate = soundfile.read(out, dtype="int16", always_2d=True)
    assert rate == 44_100 and got.shape == (22_050, 4)
    assert np.array_equal(got, audio[:22_050])


def test_the_paper_s_image_networks_run_in_the_service(paper_run: dict) -> None:
    lines = paper_run["lines"]
    assert len(lines) == 2
    for line in lines:
        assert line["version"] == 2
        latency = line["latency"]
        assert latency["rgb_ms"] > 0 and latency["depth_ms"] > 0 and latency["pose_ms"] is None
        assert 0.0 <= line["truth"]["iou"] <= 1.0
        p = line["predicted"]
        if p is not None:  # no block in the images of a briefly trained network: null
            assert 0.0 <= p["confidence"] <= 1.0 and 0.0 < p["shape_fit"] <= 1.0 and 0.0 <= p["mask_agreement"] <= 1.0
            assert p["sigma_cm"] is None and p["up"] is None and p["shape_probability"] is None
    topics = _messages(paper_run["log"])
    nets = {t: _onnx(paper_run["models"] / f"boombox_{t}.onnx") for t in ("rgb", "depth")}
    for k in range(len(lines)):
        _, image = topics["/boombox/features"][k]
        x = np.frombuffer(image.data, dtype="<f4").reshape(1, 4, 128, 128)
        (rgb,) = nets["rgb"].run(["image"], {"features": x})
        (depth,) = nets["depth"].run(["image"], {"features": x})
        _, logged_rgb = topics["/boombox/predicted/rgb"][k]
        rgb8 = np.frombuffer(logged_rgb.data, dtype=np.uint8).reshape(128, 128, 3).astype(np.int16)
        ort_rgb8 = np.clip(np.round(rgb[0].transpose(1, 2, 0) * 255), 0, 255).astype(np.int16)
        # tract and onnxruntime agree to ~1e-7: a value on a rounding boundary may land one step apart.
        assert np.max(np.abs(rgb8 - ort_rgb8)) <= 1
        _, logged_depth = topics["/boombox/predicted/depth"][k]
        depth_mm = np.frombuffer(logged_depth.data, dtype="<f4").reshape(128, 128)
        assert np.max(np.abs(depth_mm / DEPTH_SCALE - depth[0, 0])) < 1e-4
    assert "/boombox/predicted/pose" not in topics or all(
        "sigma_m" not in m for _, m in topics["/boombox/predicted/pose"]
    )


def _refused(models: Path, *extra: str) -> str:
    """boomboxd's stderr when it refuses the bundle in ``models`` (on a simulated source)."""
    done = subprocess.run(
        [str(_boomboxd()), "run", "--source", "sim:0", "--drops", "1", "--model", str(models), *extra],
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0, done.stdout
    return done.stderr


def _with_metadata(source: Path, folder: Path, change) -> Path:  # noqa: ANN001
    """A models directory ``folder`` holding ``source`` with its bundle metadata changed by ``change``
    (a function of the metadata dict), written back through ``boombox_rs.bundle_metadata``."""
    folder.mkdir()
    model = onnx.load(str(source))
    meta = json.loads(model.metadata_props[0].value)
    change(meta)
    model.metadata_props[0].value = boombox_rs.bundle_metadata(meta)
    onnx.save(model, str(folder / source.name))
    return folder


def test_image_bundles_that_do_not_fit_are_refused(paper_run: dict, tmp_path: Path) -> None:
    # Without the bundle metadata: not a Boombox bundle.
    bare = tmp_path / "bare"
    bare.mkdir()
    model = onnx.load(str(paper_run["models"] / "boombox_rgb.onnx"))
    del model.metadata_props[:]
    onnx.save(model, str(bare / "boombox_rgb.onnx"))
    assert 'no "boombox.bundle" in the ONNX metadata_props' in _refused(bare)

    # Trained on other features (a 30 ms pre-roll): the fingerprints differ.
    features = boombox_rs.FeatureConfig(pre_roll_ms=30.0)

    def other_features(meta: dict) -> None:
        meta["feature_config"], meta["feature_fingerprint"] = features.to_dict(), features.fingerprint()

    err = _refused(_with_metadata(paper_run["models"] / "boombox_rgb.onnx", tmp_path / "other", other_features))
    assert "feature_fingerprint" in err and features.fingerprint() in err, err


def test_pose_bundles_of_another_box_or_detector_are_refused(service_run: dict, tmp_path: Path) -> None:
    pose = service_run["models"] / "boombox_pose.onnx"

    def moved_mic(meta: dict) -> None:
        meta["box"]["mics"]["mics"][2]["along"] = 0.01

    moved = _with_metadata(pose, tmp_path / "moved", moved_mic)
    err = _refused(moved)
    assert "box.mics.mics[2].along" in err and "0.01" in err, err

    def louder(meta: dict) -> None:
        meta["detector_config"]["threshold_db"] += 3.0

    err = _refused(_with_metadata(pose, tmp_path / "detector", louder))
    assert "detector_config.threshold_db" in err, err

    # Given the bundle's box, the service takes it.
    bundle = _bundle(moved / "boombox_pose.onnx")
    box_toml = tmp_path / "box.toml"
    box_toml.write_text(boombox_rs.BoxDescription.from_dict(bundle["box"]).to_toml())
    done = subprocess.run(
        [str(_boomboxd()), "run", "--source", "sim:0", "--drops", "1", "--model", str(moved), "--box", str(box_toml)],
        capture_output=True,
        text=True,
        env=os.environ | {"RUST_LOG": "warn"},
    )
    assert done.returncode == 0, done.stderr
    lines = [json.loads(x) for x in done.stdout.splitlines()]
    assert lines and all(x["version"] == 2 and x["predicted"]["shape"] in SHAPES for x in lines)
