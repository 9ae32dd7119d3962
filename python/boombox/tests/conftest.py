"""Shared fixtures of the data set tests (``data_*``): small simulated sessions, built once per run."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch
from fixtures_train import shared_dataset

import boombox_rs
from boombox.data import BoomboxData

torch.set_num_threads(1)

DROPS = 8
BOX = 3  # the simulated box of the shared sessions; its days are session ids 0 and 1


@pytest.fixture(scope="session")
def data_drops() -> int:
    """Drops per shared session."""
    return DROPS


@pytest.fixture(scope="session")
def data_box() -> int:
    """The box (seed) of the first two shared sessions; the third is box + 1."""
    return BOX


@pytest.fixture(scope="session")
def data_sessions(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Two days (session ids 0, 1) of box 3 and one day of box 4, 8 drops each."""
    folder = tmp_path_factory.mktemp("sessions")
    paths = []
    for seed, session_id in ((BOX, 0), (BOX, 1), (BOX + 1, 0)):
        path = folder / f"box{seed}_day{session_id}.mcap"
        boombox_rs.simulate_session(path, seed=seed, session_id=session_id, drops=DROPS)
        paths.append(path)
    return paths


@pytest.fixture(scope="session")
def data_built(data_sessions: list[Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The data set of the three shared sessions."""
    from boombox.data import build_dataset

    return build_dataset(data_sessions, tmp_path_factory.mktemp("cache"), progress=False, workers=2)


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The session's temporary root, where ``fixtures_train`` keeps the data set and runs it shares."""
    return tmp_path_factory.getbasetemp()


@pytest.fixture(scope="module")
def data(base: Path) -> BoomboxData:
    """The training tests' shared data set (``fixtures_train.shared_dataset``), loaded."""
    return BoomboxData(shared_dataset(base))
