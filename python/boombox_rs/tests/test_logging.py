"""Rust `tracing` messages reach Python's logging, under the Rust module's name."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

import boombox_rs


def test_a_rust_warning_is_a_python_log_record(caplog: pytest.LogCaptureFixture) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full, a file every write to fails")
    # Every write to /dev/full fails: the session writer is dropped unfinished, and its Drop
    # warns (tracing::warn!) that it could not complete the file.
    caplog.set_level(logging.WARNING, logger="boombox_mcap")
    with pytest.raises(OSError, match="/dev/full"):
        boombox_rs.simulate_session("/dev/full", drops=1)
    records = [r for r in caplog.records if r.name.startswith("boombox_mcap")]
    assert records, f"no boombox_mcap record among {[(r.name, r.getMessage()) for r in caplog.records]}"
    assert records[0].levelno == logging.WARNING
    assert records[0].name == "boombox_mcap.writer"
    assert "dropping an unfinished session writer" in records[0].getMessage()


def test_a_level_set_in_python_silences_rust(caplog: pytest.LogCaptureFixture) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full, a file every write to fails")
    caplog.set_level(logging.ERROR, logger="boombox_mcap")
    with pytest.raises(OSError, match="/dev/full"):
        boombox_rs.simulate_session("/dev/full", drops=1)
    assert not [r for r in caplog.records if r.name.startswith("boombox_mcap")]
