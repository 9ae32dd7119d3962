"""Times boombox_rs.log_mel against librosa and torchaudio on the same 4 x 1.474 s event.

    .venv/bin/python python/boombox_rs/benches/bench_features.py [--repeats 50]

The references run on one thread (torch pinned, numpy's FFT is single-threaded); boombox_rs.log_mel
runs on one core by construction. log_mel_batch is then timed on all cores. Prints medians and
ratios and the targets of the feature contract; timing never decides a test.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")

import librosa  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
import torchaudio  # noqa: E402

import boombox_rs  # noqa: E402

torch.set_num_threads(1)


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up (plans, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--batch", type=int, default=64, help="events for the log_mel_batch run")
    args = parser.parse_args()

    config = boombox_rs.FeatureConfig()
    sr, n = config.sample_rate, config.window_samples
    rng = np.random.default_rng(0)
    x = (0.1 * rng.standard_normal((config.channels, n))).astype(np.float32)

    def ours() -> object:
        return boombox_rs.log_mel(x, config)

    def with_librosa() -> object:
        S = np.stack(
            [
                librosa.feature.melspectrogram(
                    y=ch, sr=sr, n_fft=2048, hop_length=512, center=True, pad_mode="constant", n_mels=128
                )
                for ch in x
            ]
        )
        return (librosa.power_to_db(S, ref=S.max(), amin=1e-10, top_db=80.0) + 80.0) / 80.0

    mel = torchaudio.transforms.MelSpectrogram(
        sample_rate=sr, n_fft=2048, hop_length=512, n_mels=128, pad_mode="constant", norm="slaney", mel_scale="slaney"
    )
    xt = torch.from_numpy(x)

    def with_torchaudio() -> object:
        with torch.no_grad():
            S = mel(xt)
            db = 10.0 * torch.log10(torch.clamp(S, min=1e-10))
            db = db - db.max()
            return (torch.clamp(db, min=-80.0) + 80.0) / 80.0

    t_ours = median_ms(ours, args.repeats)
    t_librosa = median_ms(with_librosa, args.repeats)
    t_torch = median_ms(with_torchaudio, args.repeats)

    events = np.repeat(x[None], args.batch, axis=0)
    t_batch = median_ms(lambda: boombox_rs.log_mel_batch(events, config), max(3, args.repeats // 10))
    per_s_batch = args.batch / (t_batch / 1e3)

    print(f"4 x {n} samples ({n / sr:.3f} s at {sr} Hz) -> {config.feature_shape}, median of {args.repeats}")
    print(f"  boombox_rs.log_mel     {t_ours:8.3f} ms   (target <= 1.6 ms: {'met' if t_ours <= 1.6 else 'MISSED'})")
    ratio_l, ratio_t = t_librosa / t_ours, t_torch / t_ours
    print(
        f"  librosa (1 thread)     {t_librosa:8.3f} ms   ratio {ratio_l:5.1f}x (target >= 8x: "
        f"{'met' if ratio_l >= 8 else 'MISSED'})"
    )
    print(
        f"  torchaudio (1 thread)  {t_torch:8.3f} ms   ratio {ratio_t:5.1f}x (target >= 3x: "
        f"{'met' if ratio_t >= 3 else 'MISSED'})"
    )
    print(
        f"  log_mel_batch          {per_s_batch:8.0f} events/s on {os.cpu_count()} cores "
        f"({1e3 / t_ours:.0f} events/s single-call), batch of {args.batch}"
    )


if __name__ == "__main__":
    main()
