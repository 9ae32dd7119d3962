"""Ctrl-C stops a long batch call within a second: the batch runs in chunks with the GIL released
and checks for signals between them (here: log-mel of a batch that would take half a minute)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

# Sizes a batch of heavy events (4096 frames each) to take about 30 s, says so, then computes it.
CHILD = textwrap.dedent(
    """
    import sys, time
    import signal
    signal.signal(signal.SIGINT, signal.default_int_handler)  # a shell's background job inherits SIGINT ignored
    import numpy as np
    import boombox_rs

    config = boombox_rs.FeatureConfig(hop=16, n_mels=8, frames=4096)
    rng = np.random.default_rng(0)
    probe = rng.integers(-3000, 3000, (4, 4, config.window_samples)).astype(np.int16)
    began = time.perf_counter()
    boombox_rs.log_mel_batch(probe, config)
    per_event = (time.perf_counter() - began) / len(probe)
    n = int(min(max(30.0 / per_event, 16), 600))
    events = np.broadcast_to(probe[:1], (n, *probe.shape[1:])).copy()
    print(f"ready {n * per_event:.1f}", flush=True)
    try:
        boombox_rs.log_mel_batch(events, config)
    except KeyboardInterrupt:
        print(f"interrupted {time.monotonic():.6f}", flush=True)
    else:
        print("finished", flush=True)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a subprocess is POSIX")
def test_ctrl_c_interrupts_a_long_log_mel_batch() -> None:
    child = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        ready = child.stdout.readline().split()
        assert ready and ready[0] == "ready", (
            f"child did not start: {ready} {child.stderr.read() if child.stderr else ''}"
        )
        expected_s = float(ready[1])
        time.sleep(1.0)  # well inside the batch
        sent = time.monotonic()
        os.kill(child.pid, signal.SIGINT)
        out, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, err
    words = out.split()
    assert words[:1] == ["interrupted"], f"the batch ran to its end ({expected_s} s) despite Ctrl-C: {out} {err}"
    # The chunks check for Ctrl-C about every 0.2 s; the bound here is only "long before the batch
    # would have ended", so that a loaded machine cannot fail it (timing never decides a test).
    latency = float(words[1]) - sent
    assert expected_s > 5.0
    assert 0.0 <= latency < expected_s / 3, (
        f"KeyboardInterrupt came {latency:.2f} s after Ctrl-C, near the batch's end ({expected_s} s)"
    )
