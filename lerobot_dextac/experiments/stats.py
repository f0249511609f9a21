"""Success-rate statistics of the reports: Wilson 95 % intervals and the two-proportion z-test.

Written out here (a few lines of arithmetic) because neither scipy nor statsmodels is a dependency.
Wilson's score interval (E. B. Wilson, 1927) keeps its coverage near 95 % at the 20-trial counts of the
paper, where the normal approximation gives intervals below 0 or above 1.
"""

from __future__ import annotations

import math

Z_95 = 1.959963984540054  # two-sided 95 % quantile of the standard normal


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """(low, high) Wilson score interval of ``successes`` / ``trials``, as fractions; (0, 1) with no trials."""
    if not (0 <= successes <= trials):
        raise ValueError(f"successes must be in [0, trials]; got {successes} of {trials}")
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def two_proportion_p_value(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided p-value of the pooled two-proportion z-test that k1/n1 and k2/n2 share one rate (1.0 when
    the pooled rate is 0 or 1: no difference can show)."""
    if n1 <= 0 or n2 <= 0:
        raise ValueError(f"both groups need trials; got {n1} and {n2}")
    pooled = (k1 + k2) / (n1 + n2)
    se = math.sqrt(pooled * (1 - pooled) * (1 / n1 + 1 / n2))
    if se == 0.0:
        return 1.0
    z = (k1 / n1 - k2 / n2) / se
    return math.erfc(abs(z) / math.sqrt(2.0))


def rate_with_interval(successes: int, trials: int) -> str:
    """'85.0 % [64.0, 94.8]': the rate and its Wilson 95 % interval, in percent."""
    lo, hi = wilson_interval(successes, trials)
    rate = 100.0 * successes / trials if trials else float("nan")
    return f"{rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
