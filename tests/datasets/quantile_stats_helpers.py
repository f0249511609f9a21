"""Feeds the same batches to LeRobot's RunningQuantileStats and to ours, and compares what goes into stats.json."""

import numpy as np
from lerobot.datasets.compute_stats import RunningQuantileStats

from lerobot_dextac.lerobot_compat import counting_quantile_stats


def feed(batches, **kwargs):
    ours, theirs = counting_quantile_stats()(**kwargs), RunningQuantileStats(**kwargs)
    for b in batches:
        ours.update(b)
        theirs.update(b)
    return ours, theirs


def assert_same(ours, theirs):
    """Every statistic equal bit for bit and of the same dtype, and the same histograms and bin edges."""
    a, b = ours.get_statistics(), theirs.get_statistics()
    assert a.keys() == b.keys()
    for key in a:
        assert a[key].dtype == b[key].dtype and np.array_equal(a[key], b[key], equal_nan=True), (key, a[key], b[key])
    for h1, h2, e1, e2 in zip(ours._histograms, theirs._histograms, ours._bin_edges, theirs._bin_edges, strict=True):
        assert np.array_equal(h1, h2) and np.array_equal(e1, e2, equal_nan=True)
