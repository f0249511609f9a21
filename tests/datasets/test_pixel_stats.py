"""uint8 pixel statistics from value counts (datasets/pixel_stats.py, lerobot_compat.counting_quantile_stats)
must be LeRobot's RunningQuantileStats figures bit for bit: they go into stats.json."""

import numpy as np
import pytest
from lerobot.datasets.compute_stats import RunningQuantileStats
from quantile_stats_helpers import assert_same, feed

from lerobot_dextac.datasets import pixel_stats
from lerobot_dextac.lerobot_compat import counting_quantile_stats


@pytest.mark.parametrize("seed", range(4))
def test_counted_image_stats_are_lerobots(seed):
    # Ranges that widen (LeRobot re-bins its histograms), narrow, single values, and camera-sized batches.
    rng = np.random.default_rng(seed)
    batches = []
    for _ in range(25):
        lo = int(rng.integers(0, 200))
        hi = int(rng.integers(lo + 1, 257))
        batches.append(rng.integers(lo, hi, size=(int(rng.integers(2, 96 * 128)), 3), dtype=np.uint8))
    ours, theirs = feed(batches)
    assert ours._count == theirs._count > 0
    assert_same(ours, theirs)


def test_constant_images_and_extreme_values():
    const = np.full((500, 3), 7, dtype=np.uint8)
    assert_same(*feed([const, const]))  # min == max: every edge equals the value
    ends = np.array([[0, 255, 128]] * 10 + [[255, 0, 128]] * 3, dtype=np.uint8)
    assert_same(*feed([const, ends, const]))


def test_floats_and_large_batches_take_lerobots_update():
    rng = np.random.default_rng(0)
    floats = [rng.normal(size=(300, 4)).astype(np.float32) * s for s in (1.0, 3.0, 0.5)]
    assert_same(*feed(floats))  # LeRobot's update, with the vectorised re-binning
    big = rng.integers(0, 256, size=(pixel_stats.EXACT_SUM_MAX_PIXELS + 1, 3), dtype=np.uint8)
    assert_same(*feed([big, big[:1000]]))


def test_pixel_count_helpers():
    pixels = np.array([[0, 5], [0, 9], [255, 5]], dtype=np.uint8)
    counts = pixel_stats.channel_value_counts(pixels)
    assert counts.shape == (2, 256) and counts[0, 0] == 2 and counts[0, 255] == 1 and counts[1, 5] == 2
    lo, hi = pixel_stats.value_range(counts)
    assert lo.tolist() == [0, 5] and hi.tolist() == [255, 9]
    assert np.array_equal(pixel_stats.float32_mean(counts), np.mean(pixels.astype(np.float32), axis=0))
    with pytest.raises(ValueError, match="uint8"):
        pixel_stats.channel_value_counts(pixels.astype(np.float32))
    many = np.zeros((2, 256), dtype=np.int64)
    many[:, 1] = pixel_stats.EXACT_SUM_MAX_PIXELS + 1
    with pytest.raises(ValueError, match="rounds"):
        pixel_stats.float32_mean(many)


def test_rebin_matches_lerobots_widening():
    rng = np.random.default_rng(1)
    old_edges = np.linspace(10.0, 20.0, 51)
    hist = rng.integers(0, 4, size=50).astype(float)
    ours, theirs = counting_quantile_stats()(num_quantile_bins=50), RunningQuantileStats(num_quantile_bins=50)
    for s in (ours, theirs):
        s._histograms, s._bin_edges = [hist.copy()], [old_edges.copy()]
        s._min, s._max = np.array([5.0]), np.array([30.0])
        s._adjust_histograms()
    assert np.array_equal(ours._histograms[0], theirs._histograms[0]) and ours._histograms[0].sum() == hist.sum()
