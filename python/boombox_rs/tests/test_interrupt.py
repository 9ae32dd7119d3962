"""Ctrl-C stops ``simulate_dataset`` within a second: the Rust loop ends, ``KeyboardInterrupt`` is
raised, and the sessions left in the folder are whole."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import boombox_rs

# Prints "started" just before the call; 600 drops take far longer than the test waits.
SCRIPT = textwrap.dedent(
    """
    import sys

    import boombox_rs

    print("started", flush=True)
    try:
        boombox_rs.simulate_dataset(sys.argv[1], sessions=2, drops=300)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(3)
    print("finished", flush=True)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT is a POSIX signal")
def test_ctrl_c_interrupts_simulate_dataset(tmp_path: Path) -> None:
    out_dir = tmp_path / "dataset"
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(out_dir)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "started"
        time.sleep(1.5)  # well inside the Rust loop
        assert proc.poll() is None, "the data set is still being simulated"
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        elapsed = time.monotonic() - sent
    finally:
        proc.kill()
    assert proc.returncode == 3, f"exit {proc.returncode}: {out!r} {err!r}"
    assert "interrupted" in out and "finished" not in out
    # Within a second, plus the drops in flight and a loaded test machine.
    assert elapsed < 5.0, f"took {elapsed:.2f} s to stop"
    # The sessions being written were removed; any left are whole.
    for path in sorted(out_dir.glob("*.mcap")):
        session = boombox_rs.read_session(path)
        assert len(session["truth"]) == 300, path
