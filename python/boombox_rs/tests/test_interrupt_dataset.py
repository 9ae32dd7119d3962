"""Ctrl-C stops ``simulate_dataset`` (within about a second): the Rust loop ends, ``KeyboardInterrupt`` is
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

# Prints "started" just before the call; 2,000 drops take far longer than the test waits.
SCRIPT = textwrap.dedent(
    """
    import sys
    import signal
    signal.signal(signal.SIGINT, signal.default_int_handler)  # a shell's background job inherits SIGINT ignored

    import boombox_rs

    print("started", flush=True)
    try:
        boombox_rs.simulate_dataset(sys.argv[1], sessions=4, drops=500)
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
        out, err = proc.communicate(timeout=120)
        elapsed = time.monotonic() - sent
    finally:
        proc.kill()
    assert proc.returncode == 3, f"exit {proc.returncode}: {out!r} {err!r}"
    assert "interrupted" in out and "finished" not in out
    # It stops within about a second; the bound is only "long before the 2,000 drops would be done",
    # so that a loaded machine cannot fail it (timing never decides a test).
    assert elapsed < 15.0, f"took {elapsed:.2f} s to stop"
    # The sessions being written were removed; any left are whole.
    for path in sorted(out_dir.glob("*.mcap")):
        session = boombox_rs.read_session(path)
        assert len(session["truth"]) == 500, path
