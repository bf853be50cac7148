"""The detection benchmark's offline detector against hand-computed cases, its closed forms against
seeded synthetic chi-square draws, and a tiny run that writes every file."""

import json
import math

import numpy as np
import pytest
from scipy import stats

from baselines import detection
from uavspoof_env.core.detector import chi2_value, cusum_threshold


def test_a_known_sequence_gives_a_known_delay():
    # one row per pass, one column per step
    inside = np.array(
        [
            [0, 0, 1, 1, 1, 1],  # enters at 2, alarms at 1 (outside, not counted) and 5: 3 steps
            [0, 1, 1, 0, 0, 0],  # alarms outside at 0, then inside at its entry: 0 steps
            [0, 0, 1, 1, 0, 0],  # alarms only after leaving: never detected
            [0, 1, 0, 0, 1, 1],  # alarms on its second visit: counted from the first entry, 3 steps
        ],
        dtype=bool,
    ).T
    alarm = np.array(
        [
            [0, 1, 0, 0, 0, 1],
            [1, 1, 0, 0, 0, 0],
            [0, 0, 0, 0, 1, 1],
            [0, 0, 0, 0, 1, 0],
        ],
        dtype=bool,
    ).T
    np.testing.assert_array_equal(detection.detection_delays(alarm, inside), [3, 0, -1, 3])


def test_delays_refuse_a_pass_that_never_entered():
    with pytest.raises(ValueError, match="inside"):
        detection.detection_delays(np.zeros((3, 1), bool), np.zeros((3, 1), bool))


def test_delay_summary_counts_the_undetected_and_takes_quartiles_of_the_rest():
    s = detection.delay_summary(np.array([0, 10, 20, 30, 40, -1, -1, -1]), dt=0.1)
    assert s["passes"] == 8 and s["detected"] == 5 and s["never_detected_share"] == 3 / 8
    assert (s["q1_s"], s["median_s"], s["q3_s"], s["max_s"]) == pytest.approx((1.0, 2.0, 3.0, 4.0))


def test_window_max_looks_only_inside_and_within_the_window():
    score = np.array([[9.0], [1.0], [2.0], [3.0], [8.0]])
    inside = np.array([[0], [1], [1], [0], [1]], dtype=bool)
    assert detection.window_max(score, inside, window=3)[0] == 2.0  # steps 1, 2 (3 is outside, 4 too late)
    assert detection.window_max(score, inside, window=4)[0] == 8.0


def test_the_statistic_is_recovered_from_the_cusum():
    x = np.random.default_rng(3).chisquare(2, size=(50, 4))
    np.testing.assert_allclose(detection.per_step_statistic(detection.cusum(x, 0.15), 0.15), x, rtol=1e-12, atol=1e-12)
    assert detection.cusum(np.array([1.0, 2.0, 0.0]), 0.5).tolist() == [1.0, 2.5, 1.25]


def test_roc_of_a_hand_case():
    fpr, tpr, h = detection.roc_curve(np.array([1.0, 2.0]), np.array([1.5, 3.0]))
    # h = +inf, 3, 2, 1.5, 1, -inf
    assert fpr.tolist() == [0.0, 0.0, 0.0, 0.5, 0.5, 1.0]
    assert tpr.tolist() == [0.0, 0.0, 0.5, 0.5, 1.0, 1.0]
    assert h[0] == math.inf and h[-1] == -math.inf
    assert detection.auc(fpr, tpr) == pytest.approx(0.75)  # 3 of the 4 pairs ranked right


def test_auc_of_a_perfect_and_of_a_random_detector():
    rng = np.random.default_rng(11)
    neg = rng.normal(size=5000)
    assert detection.auc(*detection.roc_curve(neg, neg.max() + 1 + rng.random(300))[:2]) == 1.0
    assert detection.auc(*detection.roc_curve(neg, neg.min() - 1 - rng.random(300))[:2]) == 0.0
    assert detection.auc(*detection.roc_curve(np.full(10, 2.0), np.full(7, 2.0))[:2]) == 0.5  # all tied
    random = detection.auc(*detection.roc_curve(neg, rng.normal(size=5000))[:2])
    assert random == pytest.approx(0.5, abs=0.02)


def test_the_rate_matched_threshold_gives_at_most_that_rate():
    neg = np.arange(1000.0)
    h = detection.rate_matched_threshold(neg, 0.01)
    assert (neg > h).sum() == 10
    assert detection.rate_matched_threshold(neg, 1.0) == -math.inf


def test_the_chi_square_test_alarms_at_rate_alpha_on_chi_square_draws():
    x = np.random.default_rng(2024).chisquare(2, size=400_000)
    for alpha in detection.CALIBRATION_ALPHAS:
        k = int((x > chi2_value(alpha, 2)).sum())
        lo, hi = detection.wilson(k, x.size, level=0.999)
        assert lo < alpha < hi, (alpha, k / x.size)
    assert chi2_value(0.01, 2) == pytest.approx(stats.chi2(2).isf(0.01))


def test_the_cusum_closed_form_matches_chi_square_draws():
    delta = 0.15
    S = detection.cusum(np.random.default_rng(7).chisquare(2, size=(300_000, 1)), delta)[50:, 0]  # past the start
    for alpha in (0.1, 0.01):
        h = cusum_threshold(alpha, delta)
        p = detection.cusum_exceedance(h, delta)
        k = int((S > h).sum())
        lo, hi = detection.wilson(k, S.size, level=0.999)
        assert lo < p < hi, (alpha, k / S.size, p)
    # the leading term, alpha^(1 / (1 - delta)) / prod_j (1 - delta^j), is all of it at the threshold
    lead = 0.01 ** (1 / (1 - delta)) / np.prod(1 - delta ** np.arange(1, 40))
    assert detection.cusum_exceedance(cusum_threshold(0.01, delta), delta) == pytest.approx(lead, rel=1e-9)
    assert detection.cusum_exceedance(1e-9, delta) == pytest.approx(1.0, abs=1e-6)  # the law's total mass


def test_wilson_and_the_episode_bootstrap():
    lo, hi = detection.wilson(5, 1000)
    assert lo < 0.005 < hi and (lo, hi) == pytest.approx((0.00214, 0.01166), abs=1e-4)
    counts, steps = np.array([1, 0, 3, 2, 1, 0, 2, 1]), np.full(8, 100)
    blo, bhi = detection.bootstrap_ratio(counts, steps, seed=5)
    assert blo < counts.sum() / steps.sum() < bhi
    assert detection.bootstrap_ratio(np.zeros(8), steps)[0] == 0.0


def test_a_tiny_run_writes_every_file(tmp_path):
    res = detection.run(tmp_path, seeds=1, workers=1, biases=(10.0,), ramps=(0.0,), max_steps=1000)
    names = {p.name for p in tmp_path.iterdir()}
    assert {"detection.json", "detection.md", "fig_false_alarms.png", "fig_detection_delay.png", "fig_roc.png"} <= names
    saved = json.loads((tmp_path / "detection.json").read_text())
    assert saved["meta"]["seeds"] == 1 and saved["meta"]["recorded_in_loop_alarms"] == 0
    assert saved == json.loads(json.dumps(res))
    (delay,) = [r for r in saved["delays"] if r["bias_m"] == 10.0]
    assert delay["passes"] == 1 and delay["never_detected_share"] == 0.0  # a 10 m constant bias is caught
    assert saved["false_alarms"]["alarm_steps"]["uav_steps"] == 3 * 1000  # 3 UAVs, cut at 1000 steps
    text = (tmp_path / "detection.md").read_text()
    assert "| 10 | 0 |" in text and "Command: `python -m baselines.detection" in text


def test_the_sub_command_has_plain_help_for_every_option():
    import argparse

    parser = argparse.ArgumentParser(prog="uavspoof")
    sub = parser.add_subparsers(dest="command")
    p = detection.add_parser(sub)
    assert "`" not in p.format_help()
    for action in p._actions:
        if not isinstance(action, argparse._HelpAction):
            assert action.help and "`" not in action.help and "default" not in action.help, action.dest
    args = parser.parse_args(["detection", "--out", "x", "--biases", "2,5", "--ramps", "0"])
    assert args.func is detection.main and args.biases == (2.0, 5.0) and args.ramps == (0.0,) and args.seeds == detection.SEEDS
    with pytest.raises(SystemExit):
        parser.parse_args(["detection"])  # --out is required
