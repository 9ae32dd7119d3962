"""The service against the training side: bundles exported by ``boombox export`` run in ``boomboxd``
(tract), whose MCAP log decodes with the Python ``mcap`` readers and Foxglove's schemas; the features it
logs equal ``boombox_rs.log_mel`` on the audio read back from the same log, bit for bit, and its
predicted images equal onnxruntime's on those features."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fixtures_train import shared_run

import boombox_rs
from boombox.evaluate import DEPTH_SCALE
from boombox.export import export_run

ROOT = Path(__file__).resolve().parents[3]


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


@pytest.fixture(scope="module")
def service_run(tmp_path_factory: pytest.TempPathFactory) -> dict:
    base = tmp_path_factory.getbasetemp()
    out = tmp_path_factory.mktemp("service")
    models = out / "models"
    for target in ("rgb", "depth"):  # briefly trained networks, exported as `boombox export` does
        export_run(shared_run(base, target), models / f"boombox_{target}.onnx", check_samples=2)
    session = out / "session.mcap"
    boombox_rs.simulate_session(session, seed=0, session_id=7, drops=3)
    log = out / "log.mcap"
    done = subprocess.run(
        [str(_boomboxd()), "replay", str(session), "--model", str(models), "--log", str(log)],
        capture_output=True,
        text=True,
        env=os.environ | {"RUST_LOG": "warn"},
    )
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    return {"models": models, "session": session, "log": log, "lines": lines}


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


def test_every_event_is_reported_with_its_prediction_and_truth(service_run: dict) -> None:
    lines = service_run["lines"]
    assert len(lines) == 3
    for line in lines:
        assert line["version"] == 1 and line["event"]["len"] == 65024
        assert line["latency"]["rgb_ms"] > 0 and line["latency"]["depth_ms"] > 0
        assert line["located"] is None, "with a model the TDoA point is left out by default"
        truth = line["truth"]
        assert truth["shape"] in ("cube", "small_cuboid", "large_cuboid")
        assert 0.0 <= truth["iou"] <= 1.0
        if line["predicted"] is not None:
            p = line["predicted"]
            assert 0.0 <= p["confidence"] <= 1.0 and 0.0 <= p["mask_agreement"] <= 1.0


def test_the_log_decodes_with_foxglove_schemas(service_run: dict) -> None:
    topics = _messages(service_run["log"])
    for topic in (
        "/boombox/audio",
        "/boombox/events",
        "/boombox/features",
        "/boombox/predicted/rgb",
        "/boombox/predicted/depth",
        "/boombox/scene",
    ):
        assert topic in topics, sorted(topics)
    assert len(topics["/boombox/events"]) == 3
    _, scene = topics["/boombox/scene"][0]
    assert [e.id for e in scene.entities][:1] == ["bin"] and scene.entities[0].cubes
    _, rgb = topics["/boombox/predicted/rgb"][0]
    assert (rgb.encoding, rgb.width, rgb.height, len(rgb.data)) == ("rgb8", 128, 128, 128 * 128 * 3)


def test_logged_features_and_predictions_match_the_python_side(service_run: dict) -> None:
    import onnxruntime as ort

    topics = _messages(service_run["log"])
    session = boombox_rs.read_session(service_run["log"])
    audio = session["audio"]
    config = boombox_rs.FeatureConfig()
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    nets = {
        t: ort.InferenceSession(
            str(service_run["models"] / f"boombox_{t}.onnx"), options, providers=["CPUExecutionProvider"]
        )
        for t in ("rgb", "depth")
    }
    events = [e for _, e in topics["/boombox/events"]]
    for k, event in enumerate(events):
        e = event["event"]
        window = np.ascontiguousarray(audio[:, e["start"] : e["start"] + e["len"]])
        want = boombox_rs.log_mel(window, config)
        _, image = topics["/boombox/features"][k]
        got = np.frombuffer(image.data, dtype="<f4").reshape(want.shape)
        assert np.array_equal(got, want), f"event {k}: features differ by {np.max(np.abs(got - want))}"
        x = want[None].astype(np.float32)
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
        if service["predicted"] is not None:  # the same pose as the service's, from the same code
            assert x["pose"]["x"] == pytest.approx(service["predicted"]["x"], abs=1e-9)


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


def test_bundles_that_do_not_fit_are_refused(service_run: dict, tmp_path: Path) -> None:
    import onnx

    def refused(models: Path) -> str:
        done = subprocess.run(
            [str(_boomboxd()), "run", "--source", "sim:0", "--drops", "1", "--model", str(models)],
            capture_output=True,
            text=True,
        )
        assert done.returncode != 0
        return done.stderr

    # Without the bundle metadata: not a Boombox bundle.
    bare = tmp_path / "bare"
    bare.mkdir()
    model = onnx.load(str(service_run["models"] / "boombox_rgb.onnx"))
    del model.metadata_props[:]
    onnx.save(model, str(bare / "boombox_rgb.onnx"))
    assert 'no "boombox.bundle" in the ONNX metadata_props' in refused(bare)

    # Trained on other features (a 30 ms pre-roll): the fingerprints differ.
    other = tmp_path / "other"
    other.mkdir()
    model = onnx.load(str(service_run["models"] / "boombox_rgb.onnx"))
    meta = json.loads(model.metadata_props[0].value)
    features = boombox_rs.FeatureConfig.from_dict(meta["feature_config"] | {"pre_roll_ms": 30.0})
    meta["feature_config"], meta["feature_fingerprint"] = features.to_dict(), features.fingerprint()
    model.metadata_props[0].value = boombox_rs.bundle_metadata(meta)
    onnx.save(model, str(other / "boombox_rgb.onnx"))
    err = refused(other)
    assert "feature_fingerprint" in err and features.fingerprint() in err, err
