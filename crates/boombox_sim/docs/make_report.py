"""Realism report of the virtual Boombox: PNG figures a person can judge, and the numbers behind them.

    .venv/bin/python crates/boombox_sim/docs/make_report.py [--drops 150] [--out crates/boombox_sim/docs/figures]

Everything comes from the simulator through boombox_rs (the same Rust code the data sets use):
one drop's four waveforms with its impacts, their spectrograms, the rendered RGB and depth, the
histogram of audible bounces per drop, settle times, and the GCC-PHAT location errors of the
classical baseline (per impact and per drop) using boombox_dsp's locator. Prints a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import boombox_rs

SHAPES = ["cube", "small_cuboid", "large_cuboid"]
WALL_NORMALS = {"minus_x": (-1.0, 0.0), "plus_y": (0.0, 1.0), "plus_x": (1.0, 0.0), "minus_y": (0.0, -1.0)}


def nominal_mics(config: dict) -> np.ndarray:
    """Unfolded floor-plane positions of the nominal mic layout (what a baseline knows)."""
    box = config["box"]
    length, width = box["geometry"]["length"], box["geometry"]["width"]
    out = []
    for mic in box["mics"]["mics"]:
        nx, ny = WALL_NORMALS[mic["wall"]]
        if nx:
            p = (nx * length / 2, mic["along"])
        else:
            p = (mic["along"], ny * width / 2)
        out.append((p[0] + nx * mic["height"], p[1] + ny * mic["height"]))
    return np.array(out)


def highpassed(audio: np.ndarray, sr: int) -> np.ndarray:
    """The channels with everything below 1 kHz removed (the hum), float64."""
    x = audio.astype(np.float64)
    spec = np.fft.rfft(x, axis=1)
    spec[:, np.fft.rfftfreq(x.shape[1], 1 / sr) < 1000.0] = 0.0
    return np.fft.irfft(spec, x.shape[1], axis=1)


def audible_onsets(audio: np.ndarray, sr: int, rel_db: float = -25.0, gap_s: float = 0.010) -> list[float]:
    """Onset times (s): 1 ms frame energy over all channels rising to rel_db of the loudest frame
    after having been 6 dB below that, at least gap_s apart. High-passed at 1 kHz to drop the hum."""
    x = highpassed(audio, sr)
    hop = sr // 1000
    frames = x[:, : x.shape[1] // hop * hop].reshape(x.shape[0], -1, hop)
    energy = (frames**2).sum(axis=(0, 2))
    db = 10 * np.log10(np.maximum(energy, 1e-20) / energy.max())
    onsets: list[float] = []
    armed = True
    for k, level in enumerate(db):
        if armed and level >= rel_db and (not onsets or k * hop / sr - onsets[-1] >= gap_s):
            onsets.append(k * hop / sr)
            armed = False
        elif level < rel_db - 6.0:
            armed = True
    return onsets


def after_release_s(drop: dict, time_ns: np.ndarray | int) -> np.ndarray:
    """Seconds after the release of a truth time (ns from the drop's first audio sample)."""
    return (np.asarray(time_ns, dtype=np.float64) - drop["release_sample"] * 1e9 / drop["sample_rate"]) / 1e9


def impact_window(drop: dict, index: int, n: int = 1024) -> np.ndarray | None:
    """Audio from just before impact `index` for n samples, None if the next impact falls inside."""
    sr, times = drop["sample_rate"], after_release_s(drop, drop["impacts"]["time_ns"])
    start = drop["release_sample"] + int(round(times[index] * sr)) - 64
    if index + 1 < len(times) and times[index + 1] - times[index] < n / sr:
        return None
    if start < 0 or start + n > drop["audio"].shape[1]:
        return None
    return np.ascontiguousarray(drop["audio"][:, start : start + n].astype(np.float32) / 32768.0)


def with_switch(config: dict, table: str, enabled: bool) -> dict:
    """A copy of the box config dict with ``acoustics.<table>.enabled`` set."""
    out = json.loads(json.dumps(config))
    out["acoustics"][table]["enabled"] = enabled
    return out


def centroid(x: np.ndarray, sr: int) -> float:
    """Power-weighted mean frequency of ``x``, Hz."""
    p = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(len(x), 1.0 / sr)
    return float(np.sum(p * f) / max(np.sum(p), 1e-30))


def welch(audio: np.ndarray, n: int = 4096) -> np.ndarray:
    """Mean power spectrum over channels and Hann-windowed half-overlapping frames of ``n``."""
    x = audio.astype(np.float64)
    w = np.hanning(n)
    frames = [x[:, a : a + n] * w for a in range(0, x.shape[1] - n + 1, n // 2)]
    return np.mean([np.abs(np.fft.rfft(f, axis=1)) ** 2 for f in frames], axis=(0, 1)) + 1e-12


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--drops", type=int, default=150)
    parser.add_argument("--seed", type=int, default=2021)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "figures")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    box = boombox_rs.BoxConfig()
    cfg = box.to_dict()
    sr = box.sample_rate
    mics = nominal_mics(cfg)
    drops = [boombox_rs.simulate_drop(args.seed, SHAPES[k % 3], box, drop_id=k) for k in range(args.drops)]

    # 1. One drop: waveforms with impact markers, spectrograms, the settled scene.
    drop = max(drops[:12], key=lambda d: len(d["impacts"]["time_ns"]))
    t = (np.arange(drop["audio"].shape[1]) - drop["release_sample"]) / sr
    fig, axes = plt.subplots(4, 1, figsize=(11, 8), sharex=True)
    for c, ax in enumerate(axes):
        ax.plot(t, drop["audio"][c] / 32768.0, lw=0.5, color="k")
        impacts = drop["impacts"]
        for ti, surface in zip(after_release_s(drop, impacts["time_ns"]), impacts["surface"], strict=True):
            ax.axvline(ti, color="tab:red" if surface == "floor" else "tab:blue", lw=0.8, alpha=0.7)
        ax.set_ylabel(f"ch {c}\n(full scale)")
    axes[0].set_title(
        f"{drop['shape'] if 'shape' in drop else ''} drop: 4 contact mics; impacts (red floor, blue wall) "
        f"from the rigid-body simulation"
    )
    axes[-1].set_xlabel("time since release (s)")
    fig.tight_layout()
    fig.savefig(args.out / "drop_waveforms.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True, sharey=True)
    for c, ax in enumerate(axes.flat):
        ax.specgram(drop["audio"][c] / 32768.0, NFFT=512, Fs=sr, noverlap=384, cmap="magma", vmin=-140)
        ax.set_title(f"channel {c}")
        ax.set_ylim(0, 12000)
    for ax in axes[:, 0]:
        ax.set_ylabel("Hz")
    for ax in axes[-1]:
        ax.set_xlabel("s from recording start")
    fig.tight_layout()
    fig.savefig(args.out / "drop_spectrograms.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    axes[0].imshow(drop["rgb"])
    axes[0].set_title("camera RGB (128 x 128)")
    im = axes[1].imshow(drop["depth"], cmap="viridis")
    axes[1].set_title("depth (mm from the camera)")
    fig.colorbar(im, ax=axes[1], fraction=0.046)
    axes[2].imshow(drop["mask"], cmap="gray")
    axes[2].set_title(f"mask; pose x={drop['pose']['x'] * 100:.1f} cm y={drop['pose']['y'] * 100:.1f} cm")
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(args.out / "drop_scene.png", dpi=110)
    plt.close(fig)

    # 2. Bounces per drop (on the audio) and settle times.
    bounces = np.array([len(audible_onsets(d["audio"], sr)) for d in drops])
    settle = np.array([after_release_s(d, d["settle_time_ns"]) for d in drops])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].hist(bounces, bins=np.arange(bounces.max() + 2) - 0.5, color="tab:gray", edgecolor="k")
    axes[0].axvspan(1.5, 6.5, color="tab:green", alpha=0.15, label="target 2-6")
    axes[0].set_xlabel("audible onsets per drop (-25 dB, >= 10 ms apart)")
    axes[0].set_ylabel("drops")
    axes[0].legend()
    axes[1].hist(settle, bins=30, color="tab:gray", edgecolor="k")
    axes[1].axvline(np.median(settle), color="tab:red", label=f"median {np.median(settle):.2f} s")
    axes[1].set_xlabel("settle time (s)")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(args.out / "bounces_and_settle.png", dpi=110)
    plt.close(fig)

    # 3. GCC-PHAT baseline: fit a wave speed on the isolated floor impacts of the first half of the
    # drops (labelled taps), locate those of the second half.
    windows, points = [], []
    for d in drops:
        for k, surface in enumerate(d["impacts"]["surface"]):
            strong = d["impacts"]["impulse"][k] >= 0.1 * d["impacts"]["impulse"].max()
            w = impact_window(d, k) if surface == "floor" and strong else None
            if w is not None:
                windows.append(w)
                points.append(d["impacts"]["point"][k][:2])
    band = (300.0, 6000.0)
    delays = np.stack([boombox_rs.gcc_phat(w, sr, band_hz=band, max_lag=100.0)["delay"] for w in windows])
    points_arr = np.array(points)
    half = len(windows) // 2
    speed = boombox_rs.fit_wave_speed(mics, points_arr[:half], delays[:half], sr)
    impact_err = np.array(
        [
            math.hypot(loc["x"] - p[0], loc["y"] - p[1])
            for p, dl in zip(points_arr[half:], delays[half:], strict=True)
            for loc in [boombox_rs.tdoa_locate(dl, mics, speed, sr)]
        ]
    )
    drop_err, centre_err = [], []
    features = boombox_rs.FeatureConfig()
    for d in drops:
        events = boombox_rs.detect_events(d["audio"], sr, features)
        if not events:
            continue
        e = events[0]
        window = np.ascontiguousarray(d["audio"][:, e.start : min(e.stop, d["audio"].shape[1])])
        dl = boombox_rs.gcc_phat(window.astype(np.float32) / 32768.0, sr, band_hz=band, max_lag=100.0)["delay"]
        loc = boombox_rs.tdoa_locate(dl, mics, speed, sr)
        drop_err.append(math.hypot(loc["x"] - d["pose"]["x"], loc["y"] - d["pose"]["y"]))
        centre_err.append(math.hypot(d["pose"]["x"], d["pose"]["y"]))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].hist(100 * impact_err, bins=30, color="tab:gray", edgecolor="k")
    axes[0].axvline(100 * np.median(impact_err), color="tab:red", label=f"median {100 * np.median(impact_err):.1f} cm")
    axes[0].axvline(100 * np.quantile(impact_err, 0.9), color="tab:orange", label="p90")
    axes[0].set_xlabel("GCC-PHAT location error of one impact (cm)")
    axes[0].set_title(f"isolated floor impacts, fitted speed {speed:.0f} m/s")
    axes[0].legend()
    bins = np.linspace(0, 100 * max(max(drop_err), max(centre_err)), 30)
    axes[1].hist(100 * np.array(drop_err), bins=bins, alpha=0.6, label="GCC-PHAT over the event window")
    axes[1].hist(100 * np.array(centre_err), bins=bins, alpha=0.6, label="always guess the bin centre")
    axes[1].set_xlabel("error vs the resting centre (cm)")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(args.out / "gcc_phat_errors.png", dpi=110)
    plt.close(fig)

    # 6. How the blocks slid and rolled while touching the bin, before and after each drop's last
    #    impact (the slides drive the friction sound, section 8).
    def motion(span: str, key: str) -> np.ndarray:
        return np.array([d["contact_motion"][span][key] for d in drops])

    def sliding(span: str) -> np.ndarray:
        return motion(span, "floor_sliding_s") + motion(span, "wall_sliding_s")

    def slip(span: str) -> np.ndarray:
        return motion(span, "floor_slip_m") + motion(span, "wall_slip_m")

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, (title, values, unit) in zip(
        axes,
        [
            ("time sliding (slip > 5 mm/s)", [sliding("before_last_impact"), sliding("after_last_impact")], "s"),
            ("distance slipped", [100 * slip("before_last_impact"), 100 * slip("after_last_impact")], "cm"),
            (
                "time rolling or rocking",
                [motion("before_last_impact", "rolling_s"), motion("after_last_impact", "rolling_s")],
                "s",
            ),
        ],
        strict=True,
    ):
        ax.hist(values, bins=20, label=["before the last impact", "after it"], color=["tab:blue", "tab:orange"])
        ax.set_title(title)
        ax.set_xlabel(unit)
    axes[0].set_ylabel("drops")
    axes[0].legend()
    fig.suptitle("contact motion per drop (sliding drives the friction sound)")
    fig.tight_layout()
    fig.savefig(args.out / "contact_motion.png", dpi=110)
    plt.close(fig)

    # 7. The quiet contacts (approach slower than min_normal_speed, 3 cm/s; synthesized at their own
    #    impulse): how loud are they? A contact's peak is estimated from the drop's loudest impact by
    #    the ratio of their momenta (m_eff v: the low-frequency force spectrum is the impulse; a slower
    #    Hertz contact lasts longer and has less high-frequency content, so this is an upper bound),
    #    and compared with the noise of the quiet lead-in (RMS + 10 dB for its own peaks), both above
    #    1 kHz, clear of the hum.
    quiet_rel_db, quiet_margin_db, quiet_counts = [], [], []
    for d in drops:
        q = d["quiet_contacts"]
        quiet_counts.append(len(q["time_s"]))
        loudest = float(np.max(d["impact_effective_mass"] * d["impacts"]["normal_speed"]))
        hp = highpassed(d["audio"], sr)
        peak_db = 20 * np.log10(np.abs(hp[:, d["release_sample"] :]).max() / 32768.0)
        noise_db = 20 * np.log10(np.sqrt(np.mean(hp[:, : d["release_sample"]] ** 2)) / 32768.0) + 10.0
        for m, v in zip(q["effective_mass"], q["normal_speed"], strict=True):
            rel = 20 * np.log10(m * v / loudest)
            quiet_rel_db.append(rel)
            quiet_margin_db.append(peak_db + rel - noise_db)
    quiet_rel_db, quiet_margin_db = np.array(quiet_rel_db), np.array(quiet_margin_db)

    # 8. Sliding heard: the same drops with the friction sound off (its own random stream: the rest is
    #    bit-identical), so on minus off is the friction sound alone. Its RMS over the drop's sliding
    #    time against the lead-in's noise above 1 kHz and against the drop's peak; its spectrum
    #    against the impacts' (the off recording after the release).
    quiet_box = boombox_rs.BoxConfig.from_dict(with_switch(cfg, "friction", False))
    silent = [boombox_rs.simulate_drop(args.seed, SHAPES[k % 3], quiet_box, drop_id=k) for k in range(args.drops)]
    slide_vs_noise, slide_vs_peak, slide_centroid, impact_centroid, late_vs_noise = [], [], [], [], []
    best = None
    late_sliding = sliding("after_last_impact")
    slide_time = sliding("before_last_impact") + late_sliding
    for d, q, t_slide, t_late in zip(drops, silent, slide_time, late_sliding, strict=True):
        friction = d["audio"].astype(np.float64) - q["audio"]
        if t_slide <= 0 or not friction.any():
            continue
        hp = highpassed(q["audio"], sr)
        noise = np.sqrt(np.mean(hp[:, : q["release_sample"]] ** 2, axis=1))
        level = np.sqrt(np.sum(highpassed(friction, sr) ** 2, axis=1) / (t_slide * sr))
        c = int(np.argmax(level / noise))
        slide_vs_noise.append(20 * np.log10(level[c] / noise[c]))
        slide_vs_peak.append(20 * np.log10(level[c] / np.abs(q["audio"][c]).max()))
        slide_centroid.append(centroid(friction[c], sr))
        # Sliding after the last impact (from 20 ms after it, when its own scrape has died away, to
        # the settle time), where no impact masks it.
        last = float(after_release_s(d, d["impacts"]["time_ns"][-1:])[0]) if len(d["impacts"]["time_ns"]) else 0.0
        rest = float(after_release_s(d, d["settle_time_ns"]))
        a = d["release_sample"] + int((last + 0.02) * sr)
        b = min(d["release_sample"] + int(rest * sr), d["audio"].shape[1])
        if t_late >= 0.005 and b > a + sr // 200:
            late_level = np.sqrt(np.mean(highpassed(friction[:, a:b], sr) ** 2, axis=1))
            late_vs_noise.append(float(np.max(20 * np.log10(np.maximum(late_level, 1e-12) / noise))))
        impact_centroid.append(centroid(q["audio"][c, q["release_sample"] :].astype(np.float64), sr))
        if best is None or slide_vs_noise[-1] > best[0]:
            best = (slide_vs_noise[-1], d, q, c, t_slide)
    slide_vs_noise, slide_vs_peak = np.array(slide_vs_noise), np.array(slide_vs_peak)
    if best is not None:
        _, d, q, c, t_slide = best
        t = (np.arange(d["audio"].shape[1]) - d["release_sample"]) / sr
        fig, axes = plt.subplots(3, 2, figsize=(13, 8), sharex=True)
        traces = [
            (d["audio"][c] / 32768.0, "friction sound on"),
            (q["audio"][c] / 32768.0, "friction sound off"),
            ((d["audio"][c].astype(np.float64) - q["audio"][c]) / 32768.0, "on minus off: the slides alone"),
        ]
        for row, (x, title) in enumerate(traces):
            axes[row, 0].plot(t, highpassed(x[None, :], sr)[0], lw=0.4, color="k")
            axes[row, 0].set_title(f"channel {c}, above 1 kHz: {title}")
            axes[row, 0].set_ylabel("full scale")
            axes[row, 1].specgram(x, NFFT=512, Fs=sr, noverlap=384, cmap="magma", vmin=-160, xextent=(t[0], t[-1]))
            axes[row, 1].set_title(f"spectrogram: {title}")
            axes[row, 1].set_ylabel("Hz")
            axes[row, 1].set_ylim(0, 16000)
        for ax in axes[-1]:
            ax.set_xlabel("time since release (s)")
        fig.suptitle(
            f"the drop whose sliding is loudest: {d['shape']}, {1000 * t_slide:.0f} ms sliding, "
            f"{best[0]:+.1f} dB against the noise above 1 kHz"
        )
        fig.tight_layout()
        fig.savefig(args.out / "sliding.png", dpi=110)
        plt.close(fig)

    # 9. The stick's own modes: the stick drops with the block modes off (the dynamics and every
    #    random draw are the same). (a) How the two whole recordings' spectra part (signed: a mode
    #    in series with the contact makes a dip below its frequency and a peak above); (b) the blows
    #    that strike a mode (|shape| at least half its end value: the stick's ends for bending, a
    #    corner's lever for torsion), heard alone (no other impact within 15 ms) in 512-sample
    #    windows: where their spectra part, against the mode frequencies the simulator reports
    #    (Timoshenko bending, Saint-Venant torsion).
    rigid_box = boombox_rs.BoxConfig.from_dict(with_switch(with_switch(cfg, "friction", False), "block_modes", False))
    stick_ids = [k for k in range(args.drops) if SHAPES[k % 3] == "large_cuboid"]
    freqs = np.fft.rfftfreq(4096, 1.0 / sr)
    departure = np.zeros(len(freqs))
    blow_n = 512
    blow_freqs = np.fft.rfftfreq(blow_n, 1.0 / sr)
    blow_window = np.hanning(blow_n)
    stick_modes: dict[str, dict] = {}
    blows: dict[str, list[np.ndarray]] = {}
    half_cross = 0.5 * max(sorted(cfg["box"]["blocks"]["large_cuboid"])[:2])
    for k in stick_ids:
        flexible, rigid = silent[k], boombox_rs.simulate_drop(args.seed, "large_cuboid", rigid_box, drop_id=k)
        stick_modes = {m["kind"]: m for m in flexible["block_modes"]}
        a = welch(flexible["audio"][:, flexible["release_sample"] :])
        b = welch(rigid["audio"][:, rigid["release_sample"] :])
        departure += 10 * np.log10(a / b) / len(stick_ids)
        times = flexible["impacts"]["time_ns"].astype(np.float64) / 1e9
        for i, ti in enumerate(times):
            others = np.delete(times, i)
            start = int(round(ti * sr)) - 40
            if (len(others) and np.min(np.abs(others - ti)) < 0.015) or start < 0:
                continue
            if start + blow_n > flexible["audio"].shape[1]:
                continue
            spectra = [
                np.abs(np.fft.rfft(x["audio"][:, start : start + blow_n].astype(np.float64) * blow_window, axis=1)) ** 2
                + 1e-9
                for x in (flexible, rigid)
            ]
            apart = np.mean(np.abs(10 * np.log10(spectra[0] / spectra[1])), axis=0)
            for kind, m in stick_modes.items():
                full = 1.6 if kind != "torsion" else math.sqrt(2) * half_cross
                if abs(flexible["impact_mode_shapes"][i, m["slot"]]) >= 0.5 * full:
                    blows.setdefault(kind, []).append(apart)
    # Per mode, within 20 % of its frequency: the whole recordings' dip, peak and the zero crossing
    # between them, and the largest departure of its blows.
    mode_rows = {}
    blow_background = {}
    for kind, m in stick_modes.items():
        f = m["frequency_hz"]
        near = (freqs > 0.8 * f) & (freqs < 1.2 * f)
        band, apart = freqs[near], departure[near]
        dip, peak = int(np.argmin(apart)), int(np.argmax(apart))
        between = slice(min(dip, peak), max(dip, peak) + 1)
        crossings = band[between][:-1][np.diff(np.sign(apart[between])) != 0]
        row = {
            "model_hz": float(f),
            "recording_dip_hz": float(band[dip]),
            "recording_dip_db": float(apart[dip]),
            "recording_peak_hz": float(band[peak]),
            "recording_peak_db": float(apart[peak]),
            "recording_crossing_hz": float(crossings[0]) if apart[dip] < 0 < apart[peak] and len(crossings) else None,
        }
        if blows.get(kind):
            apart = np.mean(blows[kind], axis=0)
            near = (blow_freqs > 0.8 * f) & (blow_freqs < 1.2 * f)
            row["blows"] = len(blows[kind])
            row["blow_departure_peak_hz"] = float(blow_freqs[near][np.argmax(apart[near])])
            row["blow_departure_peak_db"] = float(np.max(apart[near]))
            row["blow_departure_above_8khz_median_db"] = float(np.median(apart[blow_freqs > 8000]))
            blow_background[kind] = apart
        mode_rows[kind] = row
    background_db = float(np.median(np.abs(departure[freqs > 1000])))
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    axes[0].plot(freqs / 1000, departure, lw=0.8, color="k")
    axes[0].axhline(0.0, color="0.6", lw=0.6)
    axes[0].set_title(f"the stick's whole recordings with its modes against without, {len(stick_ids)} drops (mean)")
    axes[0].set_ylabel("flexible / rigid, dB")
    colors = {"torsion": "tab:red", "bending_x": "tab:blue", "bending_y": "tab:blue", "bending_z": "tab:cyan"}
    for kind, apart in blow_background.items():
        axes[1].plot(
            blow_freqs / 1000, apart, lw=0.9, color=colors.get(kind, "k"), label=f"{len(blows[kind])} {kind} blows"
        )
    axes[1].set_title("the blows that strike a mode, each heard alone (512 samples from its onset)")
    axes[1].set_ylabel("|flexible / rigid| dB")
    for ax in axes:
        for kind, m in stick_modes.items():
            model = "Saint-Venant" if kind == "torsion" else "Timoshenko"
            f = m["frequency_hz"]
            ax.axvline(
                f / 1000, color=colors.get(kind, "k"), lw=1, ls="--", label=f"{model}: {kind} {f / 1000:.2f} kHz"
            )
        ax.legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel("kHz")
    axes[1].set_xlim(0, 16)
    fig.tight_layout()
    fig.savefig(args.out / "stick_modes.png", dpi=110)
    plt.close(fig)

    summary = {
        "drops": len(drops),
        "sliding_drops_heard": int(len(slide_vs_noise)),
        "slide_vs_noise_median_db": float(np.median(slide_vs_noise)) if len(slide_vs_noise) else None,
        "slide_vs_noise_max_db": float(np.max(slide_vs_noise)) if len(slide_vs_noise) else None,
        "slides_above_noise_fraction": float(np.mean(slide_vs_noise > 0)) if len(slide_vs_noise) else None,
        "slide_vs_peak_median_db": float(np.median(slide_vs_peak)) if len(slide_vs_peak) else None,
        "slide_centroid_median_hz": float(np.median(slide_centroid)) if slide_centroid else None,
        "late_sliding_drops": len(late_vs_noise),
        "late_slide_vs_noise_median_db": float(np.median(late_vs_noise)) if late_vs_noise else None,
        "late_slides_above_noise_fraction": float(np.mean(np.array(late_vs_noise) > 0)) if late_vs_noise else None,
        "impact_centroid_median_hz": float(np.median(impact_centroid)) if impact_centroid else None,
        "stick_modes": mode_rows,
        "stick_departure_median_above_1khz_db": background_db,
        "quiet_contacts_per_drop_median": float(np.median(quiet_counts)),
        "quiet_contacts": int(len(quiet_rel_db)),
        "quiet_vs_loudest_impact_median_db": float(np.median(quiet_rel_db)) if len(quiet_rel_db) else None,
        "quiet_vs_loudest_impact_max_db": float(np.max(quiet_rel_db)) if len(quiet_rel_db) else None,
        "quiet_above_noise_fraction": float(np.mean(quiet_margin_db > 0)) if len(quiet_rel_db) else None,
        "quiet_margin_to_noise_median_db": float(np.median(quiet_margin_db)) if len(quiet_rel_db) else None,
        "quiet_margin_to_noise_max_db": float(np.max(quiet_margin_db)) if len(quiet_rel_db) else None,
        "sliding_before_last_impact_median_s": float(np.median(sliding("before_last_impact"))),
        "sliding_after_last_impact_median_s": float(np.median(sliding("after_last_impact"))),
        "sliding_after_last_impact_p90_s": float(np.quantile(sliding("after_last_impact"), 0.9)),
        "slip_before_last_impact_median_cm": float(100 * np.median(slip("before_last_impact"))),
        "slip_after_last_impact_median_cm": float(100 * np.median(slip("after_last_impact"))),
        "slip_after_last_impact_p90_cm": float(100 * np.quantile(slip("after_last_impact"), 0.9)),
        "wall_slip_share": float(
            (motion("before_last_impact", "wall_slip_m") + motion("after_last_impact", "wall_slip_m")).sum()
            / max((slip("before_last_impact") + slip("after_last_impact")).sum(), 1e-12)
        ),
        "rolling_median_s": float(
            np.median(motion("before_last_impact", "rolling_s") + motion("after_last_impact", "rolling_s"))
        ),
        "drops_sliding_after_last_impact": float(np.mean(sliding("after_last_impact") > 0)),
        "contact_median_s": float(
            np.median(motion("before_last_impact", "contact_s") + motion("after_last_impact", "contact_s"))
        ),
        "bounces_median": float(np.median(bounces)),
        "bounces_in_2_6": float(np.mean((bounces >= 2) & (bounces <= 6))),
        "settle_median_s": float(np.median(settle)),
        "settle_p90_s": float(np.quantile(settle, 0.9)),
        "settle_max_s": float(settle.max()),
        "fitted_speed_m_s": float(speed),
        "impact_error_median_cm": float(100 * np.median(impact_err)),
        "impact_error_p90_cm": float(100 * np.quantile(impact_err, 0.9)),
        "impacts_located": int(len(impact_err)),
        "drop_gcc_error_median_cm": float(100 * np.median(drop_err)),
        "drop_centre_guess_error_median_cm": float(100 * np.median(centre_err)),
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
