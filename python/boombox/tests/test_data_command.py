"""``boombox dataset``: from session files, and simulating a box's days first."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from boombox.commands import dataset as command
from boombox.commands.dataset import simulator_digest
from boombox.data import BoomboxData


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="boombox")
    command.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["dataset", *argv])
    return int(args.func(args))


def test_from_sessions_prints_where_and_counts(
    data_sessions: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    detector = tmp_path / "detector.toml"
    detector.write_text("threshold_db = 12.0\n")
    assert run([str(data_sessions[0]), "--out", str(tmp_path), "--detector-config", str(detector), "--quiet"]) == 0
    out = capsys.readouterr().out
    root = Path(out.splitlines()[0].removeprefix("data set: "))
    c = BoomboxData(root).manifest["counts"]
    assert f"{c['samples']} samples from {c['drops']} drops in 1 sessions" in out
    assert "excluded:" in out and "missing" in out and "overlapping" in out and "clipped" in out


def test_simulate_then_build(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--simulate", "2", "--seed", "9", "--drops", "3", "--out", str(tmp_path), "--quiet", "--workers", "2"]
    assert run(argv) == 0
    out = capsys.readouterr().out
    root = Path(out.splitlines()[0].removeprefix("data set: "))
    data = BoomboxData(root)
    assert data.manifest["counts"]["sessions"] == 2 and data.manifest["counts"]["drops"] == 6
    assert {s["box_seed"] for s in data.samples} == {9} and {s["session_id"] for s in data.samples} <= {0, 1}
    sims = sorted((tmp_path / "sim" / "box_9_3").glob("*.mcap"))
    assert len(sims) == 2
    stamp = sims[0].stat().st_mtime_ns
    assert run(argv) == 0  # the sessions and the data set are reused
    assert sims[0].stat().st_mtime_ns == stamp and capsys.readouterr().out.splitlines()[0] == out.splitlines()[0]
    # Sessions another simulator made (its digest differs) are simulated again.
    marker = tmp_path / "sim" / "box_9_3" / "simulated.json"
    done = json.loads(marker.read_text())
    assert done["want"]["simulator"] == simulator_digest()
    done["want"]["simulator"] = "0" * 64
    marker.write_text(json.dumps(done))
    assert run(argv) == 0
    assert sims[0].stat().st_mtime_ns != stamp
    assert json.loads(marker.read_text())["want"]["simulator"] == simulator_digest()


def test_bad_command_lines(tmp_path: Path, data_sessions: list[Path]) -> None:
    with pytest.raises(ValueError, match="INPUTS"):
        run(["--out", str(tmp_path)])
    with pytest.raises(ValueError, match="one --frames-bag/--frames-dir per input"):
        run([str(data_sessions[0]), str(data_sessions[1]), "--out", str(tmp_path), "--frames-dir", str(tmp_path)])
    with pytest.raises(SystemExit):
        run([str(data_sessions[0]), "--out", str(tmp_path), "--workers", "0"])


def test_box_config_takes_a_box_description(
    data_sessions: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--box-config reads BOX.toml as boomboxd --box does, or the simulator's BoxConfig: the same box."""
    import boombox_rs

    description, config = tmp_path / "box.toml", tmp_path / "box_config.toml"
    description.write_text(boombox_rs.BoxDescription().to_toml())
    config.write_text(boombox_rs.BoxConfig().to_toml())
    roots = []
    for box in (description, config):
        assert run([str(data_sessions[0]), "--out", str(tmp_path), "--box-config", str(box), "--quiet"]) == 0
        roots.append(capsys.readouterr().out.splitlines()[0])
    assert roots[0] == roots[1]
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry]\nlength = 0.3\n[dynamics]\ndt = 0.001\n")
    with pytest.raises(ValueError, match=r"(?s)bad.toml: expected a BoxConfig TOML .* or a box description TOML"):
        run([str(data_sessions[0]), "--out", str(tmp_path), "--box-config", str(bad), "--quiet"])
