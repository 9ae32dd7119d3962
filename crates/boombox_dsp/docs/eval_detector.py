"""How well the event detector finds drops in what contact mics really record.

    .venv/bin/python crates/boombox_dsp/docs/eval_detector.py [--sessions 50] [--out crates/boombox_dsp/docs/figures]

Simulates sessions of the virtual Boombox (10 drops each, through boombox_rs: MCAP written and read
back), streams each session's continuous audio through `EventDetector` in 1024-frame blocks as the
service will, and scores the events against the simulator's truth, per background:

- the default box (noise, hum at -60 .. -40 dBFS);
- 50 Hz and 60 Hz hum at -40 dBFS with odd harmonics to about 1 kHz (decay 0.6 per harmonic);
- the default box muted (digital silence) from 0.5 s after each drop to 0.4 s before the next;
- no hum at all.

A drop is found when its first event lies within 5 ms of its first impact and no other event falls
in its sound (5 ms before its first impact to 0.5 s after its last); every other event is false.
Prints a Markdown table, writes `summary.json` and a figure of the detector at work in loud hum.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import boombox_rs

BLOCK = 1024
LOUD_HUM = {"hum_dbfs": [-40.0, -40.0], "hum_harmonic_decay": [0.6, 0.6]}
SCENARIOS: dict[str, dict[str, Any]] = {
    "default box (hum on)": {},
    "50 Hz hum at -40 dBFS, harmonics to 1 kHz": {"sensor": {**LOUD_HUM, "mains_hz": [50.0], "hum_harmonics": 10}},
    "60 Hz hum at -40 dBFS, harmonics to 1 kHz": {"sensor": {**LOUD_HUM, "mains_hz": [60.0], "hum_harmonics": 9}},
    "default box, muted between drops": {"mute": True},
    "no hum": {"sensor": {"hum": False}},
}


def session(
    seed: int, session_id: int, drops: int, overrides: dict[str, Any], tmp: Path
) -> tuple[np.ndarray, int, list[dict]]:
    """The session's audio [4, N] int16, its rate and its truth (impact times as sample indices)."""
    config = boombox_rs.BoxConfig.from_dict({k: v for k, v in overrides.items() if k != "mute"})
    path = tmp / f"session_{session_id}.mcap"
    boombox_rs.simulate_session(path, seed=seed, session_id=session_id, drops=drops, config=config)
    s = boombox_rs.read_session(path)
    path.unlink()
    sr = s["sample_rate"]
    truth = []
    for t in s["truth"]:
        times = (t["impacts"]["time_ns"].astype(np.int64) - s["audio_start_ns"]) * sr / 1e9
        impulse = t["impacts"]["impulse"]
        truth.append(
            {
                "first": float(times[0]),
                "last": float(times[-1]),
                "surface": t["impacts"]["surface"][0],
                "relative_impulse": float(impulse[0] / impulse.max()),
            }
        )
    audio = s["audio"]
    if overrides.get("mute"):
        audio = audio.copy()
        start = 0
        for t in truth:
            stop = int(t["first"] - 0.4 * sr)
            if stop > start:
                audio[:, start:stop] = 0
            start = int(t["last"] + 0.5 * sr)
    return audio, sr, truth


def stream(audio: np.ndarray, sr: int) -> tuple[list[boombox_rs.Event], float]:
    """Events of `audio` pushed in BLOCK-frame blocks, and the seconds it took."""
    detector = boombox_rs.EventDetector(sr)
    events: list[boombox_rs.Event] = []
    t0 = time.perf_counter()
    for at in range(0, audio.shape[1], BLOCK):
        events += detector.push(audio[:, at : at + BLOCK])
    events += detector.finish()
    return events, time.perf_counter() - t0


def score(events: list[boombox_rs.Event], truth: list[dict], sr: int) -> dict[str, Any]:
    onsets = np.array([e.onset for e in events], float)
    claimed = np.zeros(len(onsets), bool)
    found, false, errors, misses = 0, 0, [], []
    for i, t in enumerate(truth):
        mine = np.flatnonzero((onsets >= t["first"] - 0.005 * sr) & (onsets <= t["last"] + 0.5 * sr))
        claimed[mine] = True
        false += max(len(mine) - 1, 0)
        if len(mine) == 0:
            misses.append({"drop": i, "late_ms": None, **t})
            continue
        error_ms = (onsets[mine[0]] - t["first"]) / sr * 1000
        errors.append(error_ms)
        if abs(error_ms) <= 5:
            found += 1
        else:
            misses.append({"drop": i, "late_ms": round(float(error_ms), 1), **t})
    return {"found": found, "false": false + int((~claimed).sum()), "errors": errors, "misses": misses}


def figure(out: Path, seed: int) -> None:
    """A loud-hum session: the waveform, the energy a plain detector sees, the detector's floors."""
    with tempfile.TemporaryDirectory() as tmp:
        audio, sr, truth = session(seed, 0, 4, SCENARIOS["60 Hz hum at -40 dBFS, harmonics to 1 kHz"], Path(tmp))
    detector = boombox_rs.EventDetector(sr)
    events, floors, times = [], [], []
    for at in range(0, audio.shape[1], BLOCK):
        events += detector.push(audio[:, at : at + BLOCK])
        floors.append(detector.noise_floor_dbfs(0))
        # Decisions lag a floor segment (50 ms) behind the samples pushed.
        times.append((at + BLOCK) / sr - detector.detector.floor_segment_ms / 1000)
    events += detector.finish()
    x = audio[0].astype(np.float64) / 32768
    t = np.arange(x.size) / sr
    frame = int(0.002 * sr)
    n = x.size // frame
    raw_db = 10 * np.log10(np.maximum((x[: n * frame].reshape(n, frame) ** 2).mean(1), 1e-12))
    fig, axes = plt.subplots(3, 1, figsize=(12, 9))
    axes[0].plot(t, x, lw=0.3, color="k")
    for d in truth:
        axes[0].axvline(d["first"] / sr, color="tab:red", ls="--", lw=1)
    for e in events:
        axes[0].axvline(e.onset / sr, color="tab:green", lw=1)
    axes[0].set_title("channel 0 of a session with 60 Hz hum at -40 dBFS: first impacts (red dashed), events (green)")
    axes[0].set_ylabel("full scale")
    axes[1].plot(np.arange(n) * frame / sr, raw_db, lw=0.4, color="tab:gray", label="raw 2 ms frame energy")
    floors_arr = np.array(floors)
    for b, (lo, hi) in enumerate(detector.bands):
        label = f"floor {lo:.0f}-{hi:.0f} Hz" if hi else f"floor {lo:.0f} Hz - Nyquist"
        axes[1].plot(times, floors_arr[:, b], lw=1.5, label=label)
    axes[1].set_ylabel("dBFS (mean square)")
    axes[1].set_title("the raw energy swings with the mains phase; the band floors, after the hum comb, do not")
    axes[1].legend(loc="upper right", fontsize=8, ncol=2)
    first = truth[0]["first"]
    lo, hi = int(first - 0.01 * sr), int(first + 0.02 * sr)
    for c in range(4):
        axes[2].plot((np.arange(lo, hi) - first) / sr * 1000, audio[c, lo:hi] / 32768 + 0.0, lw=0.8, label=f"ch {c}")
    onset = min((e.onset for e in events), key=lambda o: abs(o - first))
    axes[2].axvline(0, color="tab:red", ls="--", label="first impact")
    axes[2].axvline((onset - first) / sr * 1000, color="tab:green", label="event onset")
    axes[2].set_xlabel("ms after the first impact of drop 0")
    axes[2].legend(loc="upper right", fontsize=8, ncol=3)
    axes[2].set_title("the onset of drop 0")
    for ax in axes[:2]:
        ax.set_xlim(0, t[-1])
        ax.set_xlabel("s")
    fig.tight_layout()
    fig.savefig(out / "detector_in_hum.png", dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sessions", type=int, default=50, help="sessions per background (10 drops each)")
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "figures")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"sessions": args.sessions, "drops_per_session": 10, "seed": args.seed}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, overrides) in enumerate(SCENARIOS.items()):
            found = false = drops = 0
            errors: list[float] = []
            misses: list[dict] = []
            audio_s = cpu_s = 0.0
            for sid in range(args.sessions):
                audio, sr, truth = session(args.seed + 1000 * k, sid, 10, overrides, Path(tmp))
                events, seconds = stream(audio, sr)
                s = score(events, truth, sr)
                found += s["found"]
                false += s["false"]
                drops += len(truth)
                errors += s["errors"]
                misses += [{"session": sid, **m} for m in s["misses"]]
                audio_s += audio.shape[1] / sr
                cpu_s += seconds
                print(f"\r{name}: {sid + 1}/{args.sessions} sessions", end="", file=sys.stderr)
            print(file=sys.stderr)
            e = np.abs(np.array(errors))
            row = {
                "background": name,
                "drops": drops,
                "found": found,
                "found_pct": 100 * found / drops,
                "false_events": false,
                "false_per_100_drops": 100 * false / drops,
                "onset_error_ms": {q: float(np.percentile(e, p)) for q, p in [("median", 50), ("p95", 95), ("p99", 99)]}
                | {"max": float(e.max())},
                "misses": misses,
                "real_time_factor": audio_s / cpu_s,
            }
            rows.append(row)
    summary["backgrounds"] = rows
    print("| background | drops | found within 5 ms | false events per 100 drops | onset error median / p99 / max |")
    print("|---|---|---|---|---|")
    for r in rows:
        err = r["onset_error_ms"]
        print(
            f"| {r['background']} | {r['drops']} | {r['found']} ({r['found_pct']:.1f} %) | "
            f"{r['false_per_100_drops']:.2f} | {err['median']:.2f} / {err['p99']:.2f} / {err['max']:.1f} ms |"
        )
    for r in rows:
        for m in r["misses"]:
            late = "no event" if m["late_ms"] is None else f"{m['late_ms']:+.1f} ms"
            print(
                f"  missed in '{r['background']}', session {m['session']} drop {m['drop']}: {late}; first contact "
                f"{m['surface']} at {100 * m['relative_impulse']:.1f} % of the drop's largest impulse"
            )
    speed = np.median([r["real_time_factor"] for r in rows])
    print(f"streaming in {BLOCK}-frame blocks through Python: {speed:.0f}x real time (median over backgrounds)")
    (args.out / "detector_summary.json").write_text(json.dumps(summary, indent=1))
    figure(args.out, args.seed)


if __name__ == "__main__":
    main()
