"""Histograms and quantiles of feature columns equal to LeRobot's ``RunningQuantileStats`` figures, without
``np.histogram``'s general machinery per column.

LeRobot computes an episode's statistics when the episode is saved: per column a 5000-bin histogram
(``np.histogram`` with explicit edges: a sort, 5001 binary searches and a diff) and five quantiles (a
cumulative sum and a search per quantile). A DexTac frame has about 1300 such columns (joints, forces,
CoPs, marker clouds, marker-validity flags), so that was 0.5-0.7 s per demonstration of 139 frames, about
a tenth of its recording time on 2 cores. Here each column costs one binary search of its values in its edges, and
one cumulative sum for all five quantiles. Counts are integers and every float operation is LeRobot's
own, in its order and dtype, so the results are the same bit for bit.
"""

from __future__ import annotations

import numpy as np


def column_histogram(values: np.ndarray, edges: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """``np.histogram(values, bins=edges, weights=weights)[0]`` for finite, non-decreasing ``edges``: bins
    closed on the left, the last one on both sides; values outside the edges (and NaN) are not counted.
    int64 counts, or float64 sums of ``weights``."""
    bins = len(edges) - 1
    index = np.searchsorted(edges, values, side="right") - 1
    last = edges[-1]
    index[values == last] = bins - 1
    inside = (index >= 0) & (values <= last)
    return np.bincount(index[inside], weights=None if weights is None else weights[inside], minlength=bins)


def histogram_quantiles(hist: np.ndarray, edges: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """LeRobot's ``_compute_single_quantile`` for every target count (``q * count``) of one column at once.

    Returns ``(values, interpolated)``: the quantile values as float64, and which of them LeRobot
    interpolates inside a bin (those are float64 for it; the others are one of ``edges``, in its dtype)."""
    cumsum = np.cumsum(hist)
    idx = np.searchsorted(cumsum, targets)
    bins = len(cumsum)
    values = np.empty(len(targets), dtype=np.float64)
    interpolated = np.zeros(len(targets), dtype=bool)
    for k, (i, target) in enumerate(zip(idx.tolist(), targets.tolist(), strict=True)):
        if i == 0:
            values[k] = edges[0]
        elif i >= bins:
            values[k] = edges[-1]
        else:
            count_before = cumsum[i - 1]
            count_in_bin = cumsum[i] - count_before
            if count_in_bin == 0:
                values[k] = edges[i]
            else:
                fraction = (target - count_before) / count_in_bin
                values[k] = edges[i] + fraction * (edges[i + 1] - edges[i])
                interpolated[k] = True
    return values, interpolated
