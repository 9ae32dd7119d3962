"""Fixtures shared by the cross-language tests."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def build_boomboxd() -> Path:
    """The boomboxd binary of this tree, built by the cargo command python/boombox/tests/test_service.py
    uses (so that nothing is built twice in `make test`), or $BOOMBOXD."""
    if "BOOMBOXD" in os.environ:
        return Path(os.environ["BOOMBOXD"])
    cmd = ["cargo", "test", "--workspace", "--exclude", "boombox_rs", "--no-run", "-q"]
    built = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    path = ROOT / "target" / "debug" / "boomboxd"
    assert path.exists(), f"no boomboxd binary at {path}"
    return path


@pytest.fixture(scope="session")
def boomboxd() -> Path:
    return build_boomboxd()
