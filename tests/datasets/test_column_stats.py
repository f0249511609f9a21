"""Float feature columns' histograms and quantiles (datasets/column_stats.py, through
lerobot_compat.counting_quantile_stats) must be LeRobot's RunningQuantileStats figures bit for bit."""

import numpy as np
import pytest
from lerobot.datasets import compute_stats
from lerobot.datasets.compute_stats import RunningQuantileStats
from quantile_stats_helpers import assert_same, feed

from lerobot_dextac.datasets import column_stats
from lerobot_dextac.lerobot_compat import counting_quantile_stats


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("seed", range(3))
def test_float_columns_are_lerobots(seed, dtype):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 400))
    cols = [
        rng.normal(size=n),  # continuous
        np.full(n, 0.25),  # constant: every edge equals the value
        rng.integers(-3, 4, size=n).astype(float),  # few values, many ties
        np.r_[np.zeros(n - 1), 1.0],  # all but one in the first bin
        rng.normal(size=n) * 1e-6 + 40.0,  # a narrow range far from zero (marker positions, mm)
    ]
    batch = np.stack(cols, axis=1).astype(dtype)
    assert_same(*feed([batch]))
    # Later batches that widen the ranges (re-binning) and that stay inside them.
    assert_same(*feed([batch, batch * 3.0 - 1.0, batch[: max(2, n // 3)]]))


def test_quantiles_keep_lerobots_dtype_when_none_is_interpolated():
    batch = np.r_[np.zeros(99), 1.0].astype(np.float32)[:, None]  # every quantile is the first edge
    ours, theirs = feed([batch])
    assert_same(ours, theirs)
    assert theirs.get_statistics()["q50"].dtype == np.float32


def test_non_finite_columns_take_numpys_histogram():
    batch = np.array([[0.0, 1.0], [np.nan, 2.0], [1.0, 3.0]], dtype=np.float32)
    assert_same(*feed([batch]))


def test_episode_stats_of_a_dextac_frame_are_lerobots(monkeypatch):
    rng = np.random.default_rng(7)
    n = 50
    episode = {
        "observation.state": rng.normal(size=(n, 20)).astype(np.float32),
        "action": rng.normal(size=(n, 20)).astype(np.float32),
        "observation.tactile.thumb_markers": rng.normal(size=(n, 415, 3)).astype(np.float32),
        "observation.tactile.thumb_markers_valid": (rng.random((n, 415)) > 0.05).astype(np.uint8),
        "timestamp": (np.arange(n) / 30).astype(np.float32),
    }
    features = {k: {"dtype": str(v.dtype), "shape": v.shape[1:] or (1,), "names": None} for k, v in episode.items()}
    expected = compute_stats.compute_episode_stats(episode, features)
    monkeypatch.setattr(compute_stats, "RunningQuantileStats", counting_quantile_stats())
    got = compute_stats.compute_episode_stats(episode, features)
    assert got.keys() == expected.keys()
    for key in expected:
        for stat in expected[key]:
            a, b = got[key][stat], expected[key][stat]
            assert a.dtype == b.dtype and np.array_equal(a, b), (key, stat)


def test_column_helpers():
    edges = np.array([0.0, 1.0, 1.0, 2.0])  # a repeated edge: its bin stays empty
    values = np.array([-1.0, 0.0, 0.5, 1.0, 2.0, 2.5, np.nan])
    assert column_stats.column_histogram(values, edges).tolist() == np.histogram(values, bins=edges)[0].tolist()
    hist = np.array([2.0, 0.0, 3.0])
    targets = np.array([1.0, 2.0, 4.0, 5.0, 6.0])
    got, interpolated = column_stats.histogram_quantiles(hist, edges, targets)
    lerobots = [RunningQuantileStats()._compute_single_quantile(hist, edges, t) for t in targets.tolist()]
    assert got.tolist() == [0.0, 0.0, 1 + 2 / 3, 2.0, 2.0] == lerobots
    assert interpolated.tolist() == [False, False, True, True, False]
