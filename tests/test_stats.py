"""Statistics of the evaluation against known values and closed forms."""

import numpy as np
import pytest

from uavspoof_env.agents import stats


def test_bootstrap_interval_covers_the_mean_and_shrinks_with_n():
    rng = np.random.default_rng(11)
    small = stats.bootstrap_interval(rng.exponential(2.0, 50), seed=1)
    large = stats.bootstrap_interval(rng.exponential(2.0, 2000), seed=1)
    assert small["low"] < small["mean"] < small["high"]
    assert large["high"] - large["low"] < small["high"] - small["low"]
    # the normal-theory width 2 * 1.96 * sigma / sqrt(n) for an exponential (sigma = 2)
    assert large["high"] - large["low"] == pytest.approx(2 * 1.96 * 2.0 / np.sqrt(2000), rel=0.2)


def test_bootstrap_interval_degenerate_and_empty():
    assert stats.bootstrap_interval([3.0, 3.0, 3.0]) == {"mean": 3.0, "low": 3.0, "high": 3.0, "n": 3}
    one = stats.bootstrap_interval([1.0])
    assert one["mean"] == 1.0 and np.isnan(one["low"])
    assert stats.bootstrap_interval([np.nan, np.inf])["n"] == 0


def test_bootstrap_median():
    out = stats.bootstrap_interval(np.arange(101.0), statistic=np.median, seed=0)
    assert out["mean"] == 50.0 and out["low"] < 50.0 < out["high"]


def test_paired_difference_sees_a_shift_hidden_by_between_mission_spread():
    rng = np.random.default_rng(5)
    missions = rng.normal(0.0, 10.0, 100)  # mission difficulty dominates
    reference = missions + rng.normal(0.0, 0.1, 100)
    candidate = missions - 0.2 + rng.normal(0.0, 0.1, 100)
    d = stats.paired_difference(candidate, reference, seed=0)
    assert d["high"] < 0.0 and d["p_value"] < 0.01
    assert d["mean"] == pytest.approx(-0.2, abs=0.05)
    # unpaired intervals overlap completely
    a, b = stats.bootstrap_interval(candidate), stats.bootstrap_interval(reference)
    assert a["high"] > b["low"]


def test_paired_difference_drops_pairs_with_a_missing_member_and_checks_shapes():
    d = stats.paired_difference([1.0, np.nan, 3.0, 4.0], [0.0, 1.0, np.nan, 3.0])
    assert d["n"] == 2 and d["mean"] == 1.0
    with pytest.raises(ValueError, match="one value per mission"):
        stats.paired_difference([1.0, 2.0], [1.0])
    assert stats.paired_difference([1.0, 2.0], [1.0, 2.0])["p_value"] == 1.0


def test_iqm_and_probability_of_improvement_known_values():
    assert stats.iqm([1, 2, 3, 4, 5, 6, 7, 8]) == 4.5  # mean of 3, 4, 5, 6
    assert stats.iqm([0, 0, 1, 1, 1, 1, 100, -100]) == 0.75  # mean of 0, 1, 1, 1
    assert stats.probability_of_improvement([3, 4], [1, 2]) == 1.0
    assert stats.probability_of_improvement([1, 2], [3, 4]) == 0.0
    assert stats.probability_of_improvement([1, 2, 3], [1, 2, 3]) == 0.5
    # against the Mann-Whitney U statistic
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(2)
    x, y = rng.normal(0.3, 1, 7), rng.normal(0, 1, 9)
    assert stats.probability_of_improvement(x, y) == pytest.approx(mannwhitneyu(x, y).statistic / 63)
