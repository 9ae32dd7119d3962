"""The paper's protocol: seeds and their splits, mean ± SEM, variants (binarised, no mirror, one shape,
fewer drops), the test-time ablations, the results page, and the unseen box's measurements."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from fixtures_train import shared_dataset, shared_run

import boombox_rs
from boombox.ablations import channel_shifts, mic_swaps, shifted_windows
from boombox.cli import main
from boombox.data import BoomboxData
from boombox.experiment import (
    ExperimentError,
    ExperimentOptions,
    aggregate,
    held_out_day,
    mean_sem,
    run_ablations,
    run_experiment,
    variant_changes,
)
from boombox.model.pose import PoseEnsemble, PoseNet, mirrors, unmirror, views_of
from boombox.pose_training import load_features
from boombox.report import ReportError, make_report
from boombox.train import TrainError, TrainOptions, make_split
from boombox.transfer import (
    TransferOptions,
    calibrated_features,
    calibrated_windows,
    channel_levels,
    delay_spreads,
    run_transfer,
    speed_ratio,
)


def test_mean_and_standard_error_of_the_mean() -> None:
    r = mean_sem([1.0, None, 2.0, 3.0])
    assert r["mean"] == 2.0 and r["n"] == 3 and r["values"] == [1.0, 2.0, 3.0]
    assert r["sem"] == pytest.approx(1.0 / math.sqrt(3))
    assert mean_sem([4.0])["sem"] is None and mean_sem([None])["mean"] is None
    per_seed = [
        {"m": {"all": {"n": 10, "iou": 0.2, "localization": 0.5}}},
        {"m": {"all": {"n": 12, "iou": 0.4, "localization": 0.7}}},
    ]
    s = aggregate(per_seed)["m"]["all"]
    assert s["iou"]["mean"] == pytest.approx(0.3) and s["iou"]["sem"] == pytest.approx(0.1)
    assert s["n"] == 22 and s["shape_accuracy"]["n"] == 0


def test_variants_name_their_changes_and_unknown_ones_are_refused() -> None:
    assert variant_changes("binarised") == {"binarise": 0.5}
    assert variant_changes("no mirror") == {"mirror": 0.0}
    assert variant_changes("shape cube") == {"shapes": ["cube"]}
    assert variant_changes("train 300") == {"max_train_samples": 300}
    for bad in ("train", "train 0", "shape", "louder"):
        with pytest.raises(ExperimentError, match="expected 'binarised'"):
            variant_changes(bad)
    with pytest.raises(ExperimentError, match="seeds must differ"):
        ExperimentOptions(data=Path("d"), out=Path("o"), seeds=[1, 1])
    with pytest.raises(ExperimentError, match="variant seeds \\[3\\] must be among"):
        ExperimentOptions(data=Path("d"), out=Path("o"), seeds=[0, 1], variant_seeds=[3])


def test_each_seed_holds_out_its_own_day(data: BoomboxData) -> None:
    days = sorted({s["session"] for s in data.samples})
    assert held_out_day(data, 0) == days[-1] and held_out_day(data, 1) == days[-2]


def test_a_binarised_network_hears_only_whether_a_bin_is_above_the_level() -> None:
    torch.manual_seed(0)
    net = PoseNet(frames=8, width=4, hidden=8, binarise=0.5).eval()
    x = torch.rand(2, 4, 128, 8)
    # Moving every value without crossing the level changes nothing; crossing it does.
    same = torch.where(x > 0.5, 0.5 + (x - 0.5) * 0.1, x * 0.2)
    assert torch.equal(net(x), net(same))
    assert not torch.equal(net(x), net(1.0 - x))
    with pytest.raises(ValueError, match="binarise"):
        PoseNet(binarise=1.5)


def test_shapes_keep_training_and_validation_to_those_shapes_and_init_must_fit(base: Path, data: BoomboxData) -> None:
    root = shared_dataset(base)
    opts = TrainOptions(data=root, target="pose", out=base / "unused", shapes=["cube"])
    split = make_split(data, opts)
    assert {data.samples[int(i)]["shape"] for p in ("train", "val") for i in split[p]} == {"cube"}
    assert len({data.samples[int(i)]["shape"] for i in split["test"]}) > 1
    with pytest.raises(TrainError, match="shapes \\['ball'\\]"):
        make_split(data, TrainOptions(data=root, target="pose", out=base / "unused", shapes=["ball"]))
    from boombox.train import train

    with pytest.raises(TrainError, match="its network differs"):
        train(
            TrainOptions(
                data=root,
                target="pose",
                out=base / "wide",
                width=8,
                epochs=1,
                init=shared_run(base, "pose"),
                progress=False,
            )
        )


def test_shifted_windows_move_one_channel_later_and_its_partner_earlier(data: BoomboxData) -> None:
    margin, window = data.audio_margin, data.feature_config.window_samples
    audio = np.asarray(data.audio[:2])
    assert np.array_equal(shifted_windows(audio, margin, window, 0, 2, 0), audio[:, :, margin : margin + window])
    w = shifted_windows(audio, margin, window, 0, 2, 100)
    assert np.array_equal(w[:, 0, 100:], audio[:, 0, margin : margin + window - 100])
    assert np.array_equal(w[:, 2, :-100], audio[:, 2, margin + 100 : margin + window])
    assert np.array_equal(w[:, 1], audio[:, 1, margin : margin + window])
    # The unshifted windows give the stored features.
    stored = np.asarray(data.features[:2])
    unshifted = shifted_windows(audio, margin, window, 0, 2, 0)
    assert np.allclose(boombox_rs.log_mel_batch(unshifted, data.feature_config), stored, atol=1e-5)
    with pytest.raises(ValueError, match="margin"):
        shifted_windows(audio, margin, window, 0, 2, margin + 1)


def test_a_two_view_ensemble_is_mirror_equivariant_by_construction(base: Path, data: BoomboxData) -> None:
    run = shared_run(base, "pose")
    from boombox.pose_eval import pose_ensemble
    from boombox.runs import read_run

    ensemble: PoseEnsemble = pose_ensemble([run], [read_run(run)], data.box, views=2)
    half_turn = views_of(data.box, 2)[1]
    x = load_features(data, np.arange(6), ensemble.frames)
    with torch.no_grad():
        plain = ensemble(x)
        back = unmirror(ensemble(x[:, list(half_turn.channels)]), True, True)
    assert torch.allclose(plain[:, :2], back[:, :2], atol=1e-6)
    # One view alone is not: its swaps are what mic_swaps measures.
    swaps = mic_swaps(run, data, np.arange(len(data)))
    assert set(swaps["swaps"]) == {"0<->2", "1<->3", "0<->2, 1<->3"} and len(mirrors(data.box)) == 4
    assert swaps["swaps"]["0<->2, 1<->3"]["mirrored back vs unswapped, cm (median)"] > 0


def test_channel_shifts_at_zero_move_nothing(base: Path, data: BoomboxData) -> None:
    shifts = channel_shifts(shared_run(base, "pose"), data, np.arange(8), shifts=(0, 200))
    for pair in shifts["pairs"].values():
        zero, moved = pair["rows"]
        assert zero["move_cm_mean"] == 0.0 and zero["off_axis_cm_mean"] == 0.0
        assert moved["move_cm_mean"] != 0.0
    assert shifts["pairs"]["0 delayed, 2 advanced"]["towards"] == "the wall of mic 2"


def test_the_experiment_trains_each_seed_on_its_own_split_reuses_runs_and_reports(base: Path, tmp_path: Path) -> None:
    root = shared_dataset(base)
    options = ExperimentOptions(
        data=root,
        out=tmp_path / "exp",
        seeds=[0, 1],
        splits=["day"],
        variants=["binarised", "no mirror"],
        variant_seeds=[0],
        epochs=1,
        progress=False,
    )
    lines: list[str] = []
    result = run_experiment(options, report=lines.append)
    day = result["splits"]["day"]
    seeds = day["pose network"]["seeds"]
    assert seeds["0"]["test"] != seeds["1"]["test"]
    iou = [s["results"]["pose network"]["all"]["iou"] for s in seeds.values()]
    summary = day["pose network"]["summary"]
    assert summary["pose network"]["all"]["iou"]["mean"] == pytest.approx(np.mean(iou))
    assert summary["pose network"]["all"]["iou"]["sem"] == pytest.approx(np.std(iou, ddof=1) / math.sqrt(2))
    assert "tdoa" in summary and "centre of bin" in summary
    assert set(day["binarised"]["summary"]) == {"binarised"} and day["no mirror"]["seeds"]["0"]["views"] == 1
    assert (
        list(day["binarised"]["seeds"]) == ["0"]
        and day["binarised"]["summary"]["binarised"]["all"]["iou"]["sem"] is None
    )
    written = json.loads((tmp_path / "exp" / "experiment.json").read_text())
    assert written["splits"]["day"]["pose network"]["summary"] == json.loads(json.dumps(summary))
    # A second run reuses every finished run: nothing is trained again.
    checkpoints = {p: p.stat().st_mtime_ns for p in (tmp_path / "exp").rglob("*.ckpt")}
    run_experiment(options, report=lines.append)
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "exp").rglob("*.ckpt")} == checkpoints

    ablations = run_ablations(options, report=lines.append)
    part = ablations["splits"]["day"]
    # The no-mirror variant was trained for seed 0 only: its swaps are not merged over the seeds.
    assert set(part["mic swaps"]) == {"pose network"} and set(part["per seed"]["0"]["mic swaps"]) == {
        "pose network",
        "no mirror",
    }
    per_seed = [part["per seed"][k]["mic swaps"]["pose network"]["unswapped"]["iou"] for k in ("0", "1")]
    merged = part["mic swaps"]["pose network"]["unswapped"]["iou"]
    assert merged["values"] == per_seed and merged["sem"] == pytest.approx(np.std(per_seed, ddof=1) / math.sqrt(2))
    moves = part["channel shifts"]["pairs"]["0 delayed, 2 advanced"]["rows"][1]["move_cm_mean"]
    assert moves["n"] == 2 and moves["mean"] == pytest.approx(np.mean(moves["values"]))
    assert len(part["t-SNE"]["embedding"]) == len(part["t-SNE"]["x"]) > 0

    page = make_report(tmp_path / "exp", tmp_path / "page", command="boombox report ...")
    text = page.read_text()
    for heading in ("## Held-out day", "## Ablations", "## Qualitative", "## Training curves"):
        assert heading in text
    assert "| **pose network** |" in text and " ± " in text
    assert "beats every baseline" in text or "does **not** beat every baseline" in text

    # An experiment holding out the same days (here on the same data set) extends the data-scale curve;
    # one holding out other days is refused.
    days = [seeds[k]["test"][0] for k in ("0", "1")]
    more = ExperimentOptions(
        data=root,
        out=tmp_path / "more",
        seeds=[0, 1],
        splits=["day"],
        variants=["train 12"],
        held_out_days=days,
        epochs=1,
        baselines=False,
        progress=False,
    )
    with pytest.raises(ExperimentError, match="one day per seed"):
        ExperimentOptions(data=root, out=tmp_path / "x", seeds=[0, 1], held_out_days=days[:1])
    scaled = run_experiment(more, report=lines.append)
    assert [scaled["splits"]["day"]["pose network"]["seeds"][k]["test"][0] for k in ("0", "1")] == days
    scaled_page = make_report(tmp_path / "exp", tmp_path / "page2", scale=tmp_path / "more").read_text()
    assert "## Data scale" in scaled_page and "12 training drops" in scaled_page
    assert "holds out the same test day" in scaled_page
    other = json.loads((tmp_path / "more" / "experiment.json").read_text())
    other["splits"]["day"]["pose network"]["seeds"]["1"]["test"] = ["session_999"]
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "experiment.json").write_text(json.dumps(other))
    with pytest.raises(ReportError, match="seed 1: the scale experiment holds out \\['session_999'\\]"):
        make_report(tmp_path / "exp", tmp_path / "page3", scale=tmp_path / "other")
    for link in [line.split("](")[1].rstrip(")") for line in text.splitlines() if line.startswith("![")]:
        assert (tmp_path / "page" / link).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", link
    # The page's command refuses to write over its inputs.
    assert main(["report", "--experiment", str(tmp_path / "exp"), "--out", str(tmp_path / "exp")]) == 2


def test_the_baselines_command_scores_a_split_without_a_network(base: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "baselines.json"
    assert (
        main(["baselines", "--data", str(shared_dataset(base)), "--split", "day", "--json", str(out), "--no-progress"])
        == 0
    )
    results = json.loads(out.read_text())["results"]
    assert {"tdoa", "nearest neighbour", "centre of bin", "average box", "random training image"} <= set(results)
    assert "training drops" in capsys.readouterr().out


def test_gain_normalisation_matches_the_levels(data: BoomboxData) -> None:
    idx = np.arange(len(data))
    levels = channel_levels(data, idx)
    assert levels.shape == (4,) and np.all(levels < 0)
    plain = calibrated_features(data, idx[:3], np.zeros(4))
    assert np.allclose(plain, np.asarray(data.features[:3]), atol=1e-5)
    # The features are referenced to the event's loudest bin: one channel 6 dB louder leaves it 6 dB
    # (6 / 80 of the feature scale) above the others, wherever none is floored.
    louder = calibrated_features(data, idx[:3], np.array([6.0, 0.0, 0.0, 0.0]))
    assert not np.allclose(louder, plain)


def test_a_time_stretch_scales_the_delays_and_the_speed_ratio_undoes_it(data: BoomboxData) -> None:
    idx = np.arange(min(len(data), 12))
    pre = data.feature_config.pre_roll_samples

    def delays(windows: np.ndarray) -> np.ndarray:
        return np.array([boombox_rs.first_impact_delays(w, 0, pre, 44100, box=data.box)["delay"] for w in windows])

    plain = calibrated_windows(data, idx)
    margin, window = data.audio_margin, data.feature_config.window_samples
    assert np.array_equal(plain, np.asarray(data.audio[idx])[:, :, margin : margin + window] / np.float32(32768.0))
    stretched = delays(calibrated_windows(data, idx, None, 1.25))
    base = delays(plain)
    far = np.abs(base) > 10
    assert far.sum() >= 10
    assert np.median(stretched[far] / base[far]) == pytest.approx(1.25, abs=0.05)
    spreads = delay_spreads(data, idx)
    assert spreads.shape == (2,) and np.all(spreads > 0)
    # A box whose delays spread twice as wide has waves half as fast.
    assert speed_ratio(spreads, 2 * spreads) == pytest.approx(0.5)
    with pytest.raises(ExperimentError, match="positive"):
        speed_ratio(spreads, np.zeros(2))
    with pytest.raises(ExperimentError, match="0.5 ..= 2, got 3"):
        calibrated_windows(data, idx, None, 3.0)


def test_the_timing_branch_reads_the_pairs_delays_and_is_refused_where_it_cannot_go(
    base: Path, data: BoomboxData, tmp_path: Path
) -> None:
    from boombox.export import ExportError, export_run
    from boombox.timing import DELAY_UNIT, timing_inputs
    from boombox.train import train

    idx = np.arange(4)
    t = timing_inputs(data, idx)
    assert t.shape == (4, 12)
    found = boombox_rs.first_impact_delays(
        np.asarray(data.audio[1]), 0, data.audio_margin + data.feature_config.pre_roll_samples, 44100, box=data.box
    )
    assert np.allclose(t[1, :6] * DELAY_UNIT, found["delay"]) and np.allclose(t[1, 6:], found["peak"])
    # The bundle's network keeps its weights' names; the branch adds its own.
    assert set(PoseNet().state_dict()) < set(PoseNet(timing=12).state_dict())
    net = PoseNet(timing=12).eval()
    x = torch.randn(2, 4, 128, 32)
    with pytest.raises(ValueError, match="reads 12 timing inputs, got none"):
        net(x)
    with pytest.raises(ValueError, match="expected \\[2, 12\\]"):
        net(x, torch.zeros(2, 6))
    moved = net(x, torch.ones(2, 12)) - net(x, torch.zeros(2, 12))
    assert moved.abs().max() > 0  # the output depends on the timing inputs
    with pytest.raises(TrainError, match="--timing needs --mirror 0, got 0.5"):
        TrainOptions(data=shared_dataset(base), target="pose", out=tmp_path / "r", timing=True)
    run = tmp_path / "timed"
    opts = TrainOptions(
        data=shared_dataset(base),
        target="pose",
        out=run,
        epochs=1,
        batch_size=8,
        mirror=0.0,
        timing=True,
        split_seed=0,
        progress=False,
    )
    train(opts)
    with pytest.raises(ExportError, match="reads 12 timing inputs besides the features"):
        export_run(run, tmp_path / "bundle", views=1)
    with pytest.raises(ValueError, match="run a timing network on 1 view, not 2"):
        PoseEnsemble([net], views_of(data.box, 2))(x, torch.zeros(2, 12))


def test_transfer_measures_the_gap_self_calibration_and_fine_tuning(
    data_built: Path, base: Path, tmp_path: Path, data_box: int
) -> None:
    boxes = BoomboxData(data_built)
    assert {s["box_seed"] for s in boxes.samples} == {data_box, data_box + 1}
    new_box = shared_dataset(base)
    options = TransferOptions(
        boxes_data=data_built,
        test_boxes=[data_box + 1],
        new_box_data=new_box,
        new_box_test=sorted({s["session"] for s in BoomboxData(new_box).samples})[-1],
        out=tmp_path / "transfer",
        box0_run=shared_run(base, "pose"),
        seeds=[0],
        finetune=[6],
        epochs=1,
        finetune_epochs=1,
        progress=False,
    )
    result = run_transfer(options, report=lambda s: None)
    rows = result["new_box"]
    names = ["own model", "all-box model", "box-0 model", "centre of bin"]
    names += [
        f"{m}, self-calibrated ({c})" for m in ("all-box model", "box-0 model") for c in ("gains", "wave speed", "both")
    ]
    for name in names:
        assert 0.0 <= rows[name]["all"]["iou"]["mean"] <= 1.0, name
    for where, name in ((result["all_boxes"], "unseen boxes"), (rows, "all-box model")):
        for row in (f"{name}, no mirror (1 view)", f"{name}, no mirror, timing branch (1 view)"):
            assert 0.0 <= where[row]["all"]["iou"]["mean"] <= 1.0, row
    timed = json.loads((tmp_path / "transfer" / "all_boxes_timing" / "seed_0" / "run.json").read_text())
    assert timed["options"]["timing"] is True and timed["options"]["mirror"] == 0.0
    found = result["calibrations"]
    assert set(found) == {"unseen boxes", "all-box model", "box-0 model"}
    assert set(found["unseen boxes"]["gains"][str(tmp_path / "transfer" / "all_boxes" / "seed_0")]) == {
        str(data_box + 1)
    }
    ratios = [
        b["speed_ratio"] for where in found.values() for run in where["wave speed"].values() for b in run.values()
    ]
    assert ratios and all(0.5 < r < 2.0 for r in ratios)
    assert set(result["finetune"]) == {"0", "6"}
    tuned = json.loads((tmp_path / "transfer" / "fine_tuned" / "n6_seed_0" / "run.json").read_text())
    assert tuned["train_samples"] == 6 and tuned["options"]["init"] == str(
        tmp_path / "transfer" / "all_boxes" / "seed_0"
    )
    assert len(result["all_boxes"]["unseen boxes, self-calibrated (both)"]["all"]["iou"]["values"]) == 1


def test_the_page_says_which_baseline_the_network_does_not_beat() -> None:
    from boombox.report import beats_baselines

    def row(iou: float, loc: float, cm: float) -> dict:
        return aggregate([{"m": {"all": {"n": 1, "iou": iou, "localization": loc, "centre_error_cm_median": cm}}}])["m"]

    variants = {"pose network": {"summary": {"pose network": row(0.3, 0.9, 1.2), "tdoa": row(0.04, 0.17, 7.9)}}}
    assert beats_baselines(variants) == []
    variants["pose network"]["summary"]["nearest neighbour"] = row(0.05, 0.95, 1.1)
    assert beats_baselines(variants) == [
        "localization against nearest neighbour",
        "centre cm against nearest neighbour",
    ]


def test_the_transfer_findings_state_each_gap_with_its_sign() -> None:
    from boombox.report import transfer_findings

    def row(iou: float, cm: float) -> dict:
        return aggregate([{"m": {"all": {"n": 1, "iou": iou, "centre_error_cm_median": cm}}}])["m"]

    t = {
        "new_box": {"own model": row(0.2, 2.0), "all-box model": row(0.25, 1.5), "centre of bin": row(0.02, 7.5)},
        "all_boxes": {"unseen boxes": row(0.15, 2.5), "unseen boxes, self-calibrated (gains)": row(0.18, 2.2)},
        "finetune": {"0": {"fine-tuned": row(0.25, 1.5)}, "25": {"fine-tuned": row(0.3, 1.2)}},
    }
    found = transfer_findings(t, own_day={"all": row(0.23, 1.9)["all"]})
    assert (
        "- The all-box model on the new box, against the new box's own model: IoU 0.250 against 0.200 (+0.050), "
        "centre 1.50 against 2.00 cm (-0.50 cm)." in found
    )
    assert any(f.startswith("- The gap: ") and "(-0.080)" in f and "(+0.60 cm)" in f for f in found)
    assert any(
        f.startswith("- Self-calibration (gains) of the all-box model on the unseen boxes") and "(-0.30 cm)" in f
        for f in found
    )
    assert any(f.startswith("- Fine-tuning on 25 labelled drops") for f in found)
    assert not any("box-0 model" in f for f in found)  # no such row given
