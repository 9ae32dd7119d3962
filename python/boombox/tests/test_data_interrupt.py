"""Ctrl-C stops build_dataset while it builds and leaves no half-built entry behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

CHILD = textwrap.dedent(
    """
    import sys, time
    import signal
    signal.signal(signal.SIGINT, signal.default_int_handler)  # a shell's background job inherits SIGINT ignored
    from boombox.data import build_dataset

    inputs, cache = sys.argv[1:-1], sys.argv[-1]
    print("ready", flush=True)
    began = time.monotonic()
    try:
        build_dataset(inputs * 20, cache, workers=1, progress=False)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
    else:
        print(f"finished {time.monotonic() - began:.1f}", flush=True)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a subprocess is POSIX")
def test_ctrl_c_stops_a_build(data_sessions: list[Path], tmp_path: Path) -> None:
    # Copies, so that the build cannot be a cache hit and each input is hashed and built anew.
    copies = []
    for i, p in enumerate(data_sessions):
        copy = tmp_path / f"copy{i}.mcap"
        copy.write_bytes(p.read_bytes())
        copies.append(str(copy))
    cache = tmp_path / "cache"
    argv = [sys.executable, "-c", CHILD, *copies, str(cache)]
    child = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"
        # Into the sessions: once the staging folder exists, 60 sessions (seconds of work) are left.
        while not any(cache.glob(".building-*")) and child.poll() is None:
            time.sleep(0.01)
        os.kill(child.pid, signal.SIGINT)
        out, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, err
    words = out.split()
    assert words[0] == "interrupted", out
    left = sorted(p.name for p in cache.iterdir()) if cache.exists() else []
    assert left in ([], ["hashes.json"]), left
