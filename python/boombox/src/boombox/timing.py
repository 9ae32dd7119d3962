"""The pose network's optional timing input (``boombox train --timing``): per drop, the first impact's
GCC-PHAT delay of every mic pair and its correlation peak, from ``boombox_rs.first_impact_delays`` (the
service's TDoA analysis, so the numbers are the service's own). The network reads them through a branch
beside its feature trunk (``boombox.model.pose.PoseNet``'s ``timing``).

A network with the branch is a research model: the bundle's input is the features alone, so
``boombox export`` refuses it, and it does not take the box's mirrors (a mirror would permute and negate
the pairs' delays).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from tqdm import tqdm

import boombox_rs

#: Delays are given to the network in units of this many samples (100 samples: 2.3 ms, ~0.8 m of wave).
DELAY_UNIT = 100.0


def timing_width(channels: int) -> int:
    """The timing inputs of ``channels`` mics: a delay and a peak for each pair."""
    return channels * (channels - 1)


def pair_delays(data: Any, indices: np.ndarray, *, progress: bool = False) -> dict[str, np.ndarray]:
    """The first impact's GCC-PHAT analysis of the drops ``indices`` of ``data``
    (``boombox_rs.first_impact_delays``): ``pairs`` [P, 2] (i < j), ``delay`` [N, P] (samples, arrival at
    j minus arrival at i) and ``peak`` [N, P]."""
    rate = data.feature_config.sample_rate
    onset = data.audio_margin + data.feature_config.pre_roll_samples
    config = boombox_rs.FirstImpactConfig()
    idx = np.asarray(indices, dtype=np.int64)
    channels = int(data.audio.shape[1])
    pairs = np.array([(i, j) for i in range(channels) for j in range(i + 1, channels)], dtype=np.int64)
    delay = np.zeros((len(idx), len(pairs)))
    peak = np.zeros((len(idx), len(pairs)))
    for k, i in enumerate(tqdm(idx, desc="GCC-PHAT delays", unit="drop", disable=not progress, leave=False)):
        found = boombox_rs.first_impact_delays(
            np.asarray(data.audio[int(i)]), 0, onset, rate, box=data.box, config=config
        )
        if not np.array_equal(np.asarray(found["pairs"]), pairs):
            raise ValueError(
                f"first_impact_delays gave the pairs {np.asarray(found['pairs']).tolist()}, expected {pairs.tolist()}"
            )
        delay[k], peak[k] = found["delay"], found["peak"]
    return {"pairs": pairs, "delay": delay, "peak": peak}


def timing_inputs(data: Any, indices: np.ndarray, *, progress: bool = False) -> np.ndarray:
    """The timing inputs [N, ``timing_width``] (float32) of the drops ``indices`` of ``data``: the pairs'
    delays (in ``DELAY_UNIT``) and then their peaks (``pair_delays``)."""
    found = pair_delays(data, indices, progress=progress)
    return np.concatenate([found["delay"] / DELAY_UNIT, found["peak"]], axis=1).astype(np.float32)


def timing_table(data: Any, indices: np.ndarray, *, progress: bool = False) -> np.ndarray:
    """The timing inputs of the whole data set by sample index [len(data), width], filled for ``indices``
    (zeros elsewhere): what training looks its batches' rows up in."""
    idx = np.asarray(indices, dtype=np.int64)
    table = np.zeros((len(data), timing_width(int(data.audio.shape[1]))), dtype=np.float32)
    table[idx] = timing_inputs(data, idx, progress=progress)
    return table
