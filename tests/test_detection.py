"""The detection benchmark's offline detector against hand-computed cases, its closed forms against
seeded synthetic chi-square draws, and a tiny run that writes every file."""

import json
import math

import numpy as np
import pytest
from scipy import stats

from uavspoof_env.benchmarks import detection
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
    res = detection.run(
        tmp_path,
        seeds=1,
        workers=1,
        biases=(10.0,),
        ramps=(0.0,),
        max_steps=1000,
        capture=(),
        margins=(),
        cost_seeds=0,
        stealth_seeds=0,
    )
    names = {p.name for p in tmp_path.iterdir()}
    assert {"detection.json", "detection.md", "fig_false_alarms.png", "fig_detection_delay.png", "fig_roc.png"} <= names
    saved = json.loads((tmp_path / "detection.json").read_text())
    assert saved["meta"]["seeds"] == 1 and saved["meta"]["recorded_in_loop_alarms"] == 0
    assert saved == json.loads(json.dumps(res))
    (delay,) = [r for r in saved["delays"] if r["bias_m"] == 10.0]
    assert delay["passes"] == 1 and delay["never_detected_share"] == 0.0  # a 10 m constant bias is caught
    assert saved["false_alarms"]["alarm_steps"]["uav_steps"] == 3 * 1000  # 3 UAVs, cut at 1000 steps
    text = (tmp_path / "detection.md").read_text()
    assert "| 10 | 0 |" in text and "Command: `uavspoof detection" in text
    assert saved["law_delays"] == [] and saved["false_alarm_cost"] == {"seeds": 0} and saved["stealthy_bilevel"] == []
    # the team monitor beside the paper's, on the same flights
    assert delay["team"]["passes"] == 1 and delay["team"]["never_detected_share"] == 0.0
    assert saved["false_alarms_team"]["alarm_steps"]["uav_steps"] == 3 * 1000
    assert {c["detector"] for c in saved["roc"]["curves"]} == {"cusum", "chi2", "team"}
    assert "team monitor: verdict onsets" in text and "AUC team CUSUM" in text


def test_the_sub_command_has_plain_help_for_every_option():
    import argparse

    parser = argparse.ArgumentParser(prog="uavspoof")
    sub = parser.add_subparsers(dest="command")
    p = detection.add_parser(sub)
    assert "`" not in p.format_help()
    for action in p._actions:
        if not isinstance(action, argparse._HelpAction):
            assert action.help and "`" not in action.help and "default" not in action.help, action.dest
    args = parser.parse_args(["detection", "--out", "x", "--biases", "2,5", "--ramps", "0", "--eps", "0.1", "--cost-seeds", "3"])
    assert args.func is detection.main and args.biases == (2.0, 5.0) and args.ramps == (0.0,) and args.seeds == detection.SEEDS
    assert args.eps == (0.1,) and args.cost_seeds == 3 and args.capture == detection.CAPTURE_DISTANCES
    with pytest.raises(SystemExit):
        parser.parse_args(["detection"])  # --out is required


def test_the_first_stay_ends_at_the_first_step_outside():
    inside = np.array(
        [
            [0, 1, 1, 0, 1, 1],  # in at 1, out at 3 (the re-entry at 4 is not the first stay)
            [1, 1, 1, 1, 1, 1],  # never leaves: exit at T
            [0, 0, 0, 0, 0, 1],  # enters on the last step
        ],
        dtype=bool,
    ).T
    stay, exit_ = detection.first_stay(inside)
    np.testing.assert_array_equal(exit_, [3, 6, 6])
    np.testing.assert_array_equal(stay.T.astype(int), [[0, 1, 1, 0, 0, 0], [1, 1, 1, 1, 1, 1], [0, 0, 0, 0, 0, 1]])
    with pytest.raises(ValueError, match="inside"):
        detection.first_stay(np.zeros((3, 1), bool))


def test_quartiles_skip_what_is_missing():
    assert detection.quartiles([1.0, 2.0, 3.0, 4.0, 5.0, np.nan]) == {"q1": 2.0, "median": 3.0, "q3": 4.0}
    assert detection.quartiles([np.nan]) == {"q1": None, "median": None, "q3": None}


def test_paired_differences_by_seed():
    d = detection.paired_difference([3.0, 5.0, None, 10.0], [1.0, 1.0, 2.0, 4.0])  # pair 3 lacks its treated side
    assert d["pairs"] == 3 and d["median"] == 4.0 and d["mean"] == pytest.approx(4.0)
    lo, hi = d["median_ci"]
    assert 2.0 <= lo <= 4.0 <= hi <= 6.0  # a median of resampled {2, 4, 6}
    same = detection.paired_difference([2.0, 3.0], [1.0, 2.0])
    assert same["median"] == 1.0 and same["median_ci"] == [1.0, 1.0]  # nothing to resample
    assert detection.paired_difference([None], [1.0])["pairs"] == 0
    rng = np.random.default_rng(8)
    ref = rng.normal(100.0, 5.0, 200)
    boot = detection.paired_difference(ref + 2.0 + rng.normal(0.0, 0.5, 200), ref, seed=1)
    assert boot["median_ci"][0] < 2.0 < boot["median_ci"][1] and boot["median_ci"][1] - boot["median_ci"][0] < 0.5


def _stealthy_run(err, alarm, inside, valid=None):
    inside = np.asarray(inside, dtype=bool)
    return {
        "case": {"law": "stealthy", "bias_m": 10.0, "eps": 0.1, "name": "s"},
        "dt": 0.5,
        "threshold": 10.0,
        "zeta": (10.0, 10.0),
        "S": np.zeros(inside.shape),
        "alarm": np.asarray(alarm, dtype=bool),
        "inside": inside,
        "valid": np.ones(inside.shape, dtype=bool) if valid is None else valid,
        "err": np.asarray(err, dtype=float),
    }


def test_the_stealthy_error_at_the_exit_and_beyond_zeta():
    # two passes, dt 0.5 s: the first drifts to (6, 8) (10 m) and leaves at step 3; the second goes
    # beyond zeta on x (11 m) at its second step inside and leaves at step 4, the alarm on its exit
    inside = np.array([[0, 1, 1, 0, 0, 0], [1, 1, 1, 1, 0, 0]], dtype=bool).T
    alarm = np.array([[0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 1, 0]], dtype=bool).T
    err = np.zeros((6, 2, 2))
    err[1, 0], err[2, 0] = (3.0, 4.0), (6.0, 8.0)
    err[1, 1], err[2, 1], err[3, 1] = (5.0, 0.0), (11.0, 0.0), (12.0, 0.0)
    case = {"law": "stealthy", "bias_m": 10.0, "eps": 0.1, "name": "s"}
    (row,) = detection.stealthy_error({"s": _stealthy_run(err, alarm, inside)}, [case])
    assert row["passes"] == 2 and row["exited"] == 2
    assert row["error_at_exit_m"]["median"] == pytest.approx(11.0)  # of 10 and 12
    assert row["max_error_in_stay_m"]["q1"] == pytest.approx(10.5) and row["max_error_in_stay_m"]["q3"] == pytest.approx(11.5)
    assert row["beyond_zeta_at_exit"] == 1 and row["beyond_zeta_in_stay_share"] == 0.5  # 10 m on no axis is not beyond
    assert row["time_to_zeta_s"]["median"] == pytest.approx(1.0)  # 2 steps after entry
    assert row["alarmed_in_first_stay"] == 0
    assert row["alarm_at_exit_share"] == 0.5 and row["alarm_after_exit_share"] == 1.0  # within 1 s: steps 3, 4 / 4, 5


def _episode(monitor, seed, time_s, effort, known=(False, False, False), arrived=True):
    return {
        "monitor": monitor,
        "seed": seed,
        "terminated": arrived,
        "mission_time_s": time_s if arrived else None,
        "arrival_spread_s": 0.2 if arrived else None,
        "control_effort": effort,
        "attacker_known": list(known),
        "zone_passes": 1,
        "esc_solves": int(any(known)),
    }


def test_the_false_alarm_cost_pairs_the_seeds():
    eps = [
        _episode("live", 0, 190.0, 30.0, (False, True, False)),
        _episode("recorded", 0, 175.0, 10.0),
        _episode("live", 1, 176.0, 11.0),
        _episode("recorded", 1, 175.0, 10.0),
        _episode("live", 2, None, 50.0, (True, True, False), arrived=False),
        _episode("recorded", 2, 177.0, 12.0),
        _episode("recorded", 3, 177.0, 12.0),  # no live twin: left out
    ]
    c = detection.false_alarm_cost(eps + [_episode("live", 9, 1.0, 1.0) | {"stealthy_m": 10.0}])  # not an attack-free mission
    assert c["seeds"] == 3 and c["needless_escapes"] == 3 and c["episodes_with_needless_escape"] == 2
    assert c["not_arrived"] == {"live": 1, "recorded": 0} and c["reference_known"] == 0
    by = {(d["group"], d["measure"]): d for d in c["differences"]}
    assert by[("needless escape", "mission_time_s")]["pairs"] == 1 and by[("needless escape", "mission_time_s")]["median"] == 15.0
    assert by[("needless escape", "control_effort")]["median"] == pytest.approx(29.0)  # of 20 and 38
    assert by[("no escape", "control_effort")]["median"] == pytest.approx(1.0)
    assert by[("all", "mission_time_s")]["pairs"] == 2  # the unfinished mission has no time
    assert detection.false_alarm_cost([_episode("live", 0, 1.0, 1.0)]) == {"seeds": 0}


def test_the_other_laws_settings():
    cap = {"name": "c", "monitor": "live", "law": "capture", "capture_m": 50.0, "ramp_s": 10.0}
    o = detection.overrides(cap)
    assert o["bias_law"] == "capture" and o["bias_ramp_time"] == 10.0
    assert o["capture_point"] == pytest.approx((200 + 50 / math.sqrt(2), 200 + 50 / math.sqrt(2)))  # along (1, 1) from (200, 200)
    st = detection.overrides({"name": "s", "monitor": "live", "law": "stealthy", "bias_m": 30.0, "eps": 0.05, "ramp_s": 0.0})
    assert st["bias_law"] == "stealthy" and st["stealth_margin"] == 0.05 and math.hypot(*st["bias"]) == pytest.approx(30.0)
    assert "alpha" not in st  # the stealthy attacker reads the live monitor
    assert detection.cost_overrides("live") == {"bias": (0.0, 0.0)}  # the zone where it is
    assert detection.cost_overrides("recorded")["alpha"] == detection.SILENT_ALPHA
    so = detection.cost_overrides("live", stealthy_m=10.0)
    assert so["bias_law"] == "stealthy" and math.hypot(*so["bias"]) == pytest.approx(10.0) and "alpha" not in so
    names = [c["name"] for c in detection.law_cases((20.0,), (0.0, 30.0), (0.1,), (10.0,))]
    assert names == ["capture 20 m, ramp 0 s/live", "capture 20 m, ramp 30 s/live", "stealthy 10 m, eps 0.1/live"]


def test_a_tiny_run_of_the_other_laws_and_the_cost(tmp_path):
    res = detection.run(
        tmp_path,
        seeds=2,
        workers=1,
        biases=(10.0,),
        ramps=(0.0,),
        max_steps=1700,
        capture=(50.0,),
        margins=(0.1,),
        stealth_biases=(10.0,),
        cost_seeds=1,
        stealth_seeds=1,
    )
    names = {p.name for p in tmp_path.iterdir()}
    assert {"fig_bias_laws.png", "fig_stealthy_error.png", "fig_false_alarm_cost.png"} <= names
    capture, stealthy = res["law_delays"]
    assert (
        capture["law"] == "capture" and capture["passes"] == 2 and capture["never_detected_share"] == 0.0
    )  # pulled 20-80 m at once
    assert stealthy["alarmed_in_first_stay"] == 0 and stealthy["max_S_over_h_first_stay"] <= 0.9 + 1e-9
    (err,) = res["stealthy_error"]
    assert err["passes"] == 2 and err["alarmed_in_first_stay"] == 0
    cost = res["false_alarm_cost"]
    assert cost["seeds"] == 1 and cost["reference_known"] == 0  # with the alarm off nothing reveals the zone
    (bl,) = res["stealthy_bilevel"]
    assert bl["missions"] == 1 and bl["uavs_in_zone"] >= 1 and bl["knew_the_zone"] == 0  # no alarm inside: never known
    # the team monitor sees the stealthy attacker's stays, and gating GPS on it, bilevel learns of the zone
    assert stealthy["team_alarmed_in_first_stay"] == stealthy["passes"] and err["team_alarmed_in_first_stay"] == err["passes"]
    (team,) = res["stealthy_bilevel_team"]
    assert team["missions"] == 1 and team["knew_the_zone"] == team["uavs_in_zone"] >= 1
    (again,) = res["stealthy_bilevel_reacquire"]
    assert again["missions"] == 1 and again["knew_the_zone"] == 0
    assert res["false_alarm_cost_team"]["seeds"] == 1
    text = (tmp_path / "detection.md").read_text()
    assert "**Detection delay per bias law**" in text and "**The cost of a false alarm to `bilevel`**" in text


def test_bilevel_against_the_stealthy_attacker_counts_the_uavs_that_met_the_zone():
    def ep(arrived, err_end, known=False):
        return {
            "monitor": "live",
            "stealthy_m": 30.0,
            "seed": 0,
            "terminated": all(arrived),
            "in_zone_uavs": [1],
            "attacker_known": [False, known, False],
            "arrived": arrived,
            "alarm_at_end": [False, not arrived[1], False],
            "error_at_end_m": [0.5, err_end, 0.4],
            "max_error_in_zone_m": [31.0],
        }

    (row,) = detection.stealthy_bilevel([ep([True, False, True], 900.0), ep([True, True, True], 1.0, known=True)])
    assert row["bias_m"] == 30.0 and row["missions"] == 2 and row["missions_completed"] == 1
    assert (row["uavs_in_zone"], row["knew_the_zone"], row["arrived"], row["alarm_up_at_end"]) == (2, 1, 1, 1)
    assert row["error_at_end_lost_m"]["median"] == 900.0 and row["error_at_end_m"]["median"] == pytest.approx(450.5)
    assert detection.stealthy_bilevel([{"monitor": "live", "stealthy_m": None}]) == []
