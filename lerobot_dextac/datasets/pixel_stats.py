"""Per-channel statistics of uint8 pixels taken from their 256 value counts, equal to the float32 figures
LeRobot's ``RunningQuantileStats`` computes pixel by pixel.

LeRobot's streaming video encoder updates one running-statistics object per camera with every frame:
mean, mean of squares, min and max along the pixel axis, and a 5000-bin histogram per channel for the
quantiles. For 96x128 RGB that is about 3 ms of numpy per image in the encoder threads: 23 ms of CPU per
frame of a DexTac recording (7 cameras), twice what the AV1 encoder itself costs, on the cores the
simulation needs. A uint8 channel holds at most
256 distinct values, so one ``bincount`` gives the min, the max, the sum and every histogram count exactly.
The mean of squares is the one figure whose float32 rounding depends on the summation order; the caller
keeps LeRobot's own expression for it.
"""

from __future__ import annotations

import numpy as np

from lerobot_dextac.datasets.column_stats import column_histogram

# Every uint8 value, as LeRobot's statistics see it (it promotes pixels to float32 first).
PIXEL_VALUES_F32 = np.arange(256, dtype=np.float32)
# Pixels per channel whose float32 sum is exact in any order (every partial sum an integer below 2**24).
EXACT_SUM_MAX_PIXELS = (2**24 - 1) // 255


def channel_value_counts(pixels: np.ndarray) -> np.ndarray:
    """How often each value 0..255 occurs in each channel of ``pixels`` (N, C) uint8: (C, 256) int64."""
    if pixels.dtype != np.uint8 or pixels.ndim != 2:
        raise ValueError(f"pixels must be a (N, C) uint8 array, got {pixels.dtype} of shape {pixels.shape}")
    return np.stack([np.bincount(pixels[:, c], minlength=256) for c in range(pixels.shape[1])])


def value_range(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) per channel as float32, from (C, 256) counts with at least one pixel per channel."""
    present = counts > 0
    lo = present.argmax(axis=1)
    hi = 255 - present[:, ::-1].argmax(axis=1)
    return lo.astype(np.float32), hi.astype(np.float32)


def float32_mean(counts: np.ndarray) -> np.ndarray:
    """What ``np.mean(pixels.astype(np.float32), axis=0)`` gives, for at most ``EXACT_SUM_MAX_PIXELS`` pixels:
    the float32 sum (exact, so order-free) divided as numpy's ``mean`` divides it (by an ``intp`` count)."""
    n = int(counts[0].sum())
    if n > EXACT_SUM_MAX_PIXELS:
        raise ValueError(f"{n} pixels per channel: a float32 sum of more than {EXACT_SUM_MAX_PIXELS} uint8 values "
                         "rounds, and its rounding depends on the order")
    sums = (counts @ np.arange(256)).astype(np.float32)
    return np.true_divide(sums, np.intp(n), out=sums, casting="unsafe")


def histogram(counts: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """``np.histogram(pixels_of_one_channel.astype(np.float32), bins=edges)[0]`` (as float64) from that
    channel's 256 counts: every pixel of one value falls in the same bin, by numpy's bin rules
    (:func:`lerobot_dextac.datasets.column_stats.column_histogram`)."""
    present = counts > 0
    return column_histogram(PIXEL_VALUES_F32[present], edges, weights=counts[present])


def rebin_histogram(hist: np.ndarray, old_edges: np.ndarray, new_edges: np.ndarray) -> np.ndarray:
    """Moves each filled bin's count to the new bin holding the old bin's centre (clipped to the ends):
    LeRobot's rule when a running range widens, vectorised (counts are integers, so the sums are exact)."""
    centres = (old_edges[:-1] + old_edges[1:]) / 2
    filled = hist > 0
    bins = len(new_edges) - 1
    index = np.clip(np.searchsorted(new_edges, centres[filled]) - 1, 0, bins - 1)
    out = np.zeros(bins)
    np.add.at(out, index, hist[filled])
    return out
