"""Wilson intervals and the two-proportion test against published values, and the report's refusal to put
two physics versions in one table."""

from __future__ import annotations

import pytest

from lerobot_dextac.experiments.report import cop_significance, require_one_physics, table_i
from lerobot_dextac.experiments.stats import rate_with_interval, two_proportion_p_value, wilson_interval


def test_wilson_interval_matches_published_values():
    # Newcombe (1998), Table I, method 3 (score interval): 81/263 -> 0.2553-0.3662; 0/20 -> 0-0.1611.
    lo, hi = wilson_interval(81, 263)
    assert lo == pytest.approx(0.2553, abs=1e-4) and hi == pytest.approx(0.3662, abs=1e-4)
    assert wilson_interval(0, 20) == (0.0, pytest.approx(0.1611, abs=1e-4))
    assert wilson_interval(20, 20) == (pytest.approx(0.8389, abs=1e-4), 1.0)
    assert rate_with_interval(17, 20) == "85.0 % [64.0, 94.8]"
    with pytest.raises(ValueError, match="successes must be in"):
        wilson_interval(21, 20)


def test_two_proportion_test():
    # The paper's 30 mL cells, DexTac 17/20 against w/o CoP 4/20: z = 0.65 / sqrt(0.525 * 0.475 * 0.1) = 4.116.
    assert two_proportion_p_value(17, 20, 4, 20) == pytest.approx(3.85e-5, rel=0.01)
    assert two_proportion_p_value(10, 20, 10, 20) == pytest.approx(1.0)
    assert two_proportion_p_value(20, 20, 20, 20) == 1.0  # no variance: nothing to tell apart


def _results(versions):
    recs = [{"outcome": "success", "physics_version": v, "seed": k} for k, v in enumerate(versions)]
    return {p: {30: list(recs), 50: list(recs), 60: list(recs)} for p in ("w/o Tactile", "w/o CoP", "DexTac")}


def test_report_refuses_two_physics_versions_in_one_table():
    assert require_one_physics(_results(["abc", "abc"])) == "abc"
    with pytest.raises(ValueError, match="different physics never share a table"):
        require_one_physics(_results(["abc", "def"]))


def test_tables_carry_intervals_and_the_cop_test():
    rows = table_i(_results(["abc"] * 4), [30, 50, 60])
    assert "Wilson 95 %" in rows[0] and "100.0 % [75.8, 100.0]" in rows[2]
    assert "p = 1" in cop_significance(_results(["abc"] * 4), [30])
