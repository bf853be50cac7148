"""The evaluation tables: the headline metric, intervals and paired differences on made-up episodes."""

import numpy as np
import pytest

from uavspoof_env.agents.report import HEADLINE_SPREAD_S, headline_success, markdown, summarise


def _episode(policy, index, terminated=True, spread=0.2, zone=(0, 0, 0), est=(1, 0, 2), time=100.0, effort=(1.0, 2.0, 3.0)):
    return {
        "policy": policy,
        "index": index,
        "terminated": terminated,
        "arrival_spread_s": spread if terminated else None,
        "mission_time_s": time if terminated else None,
        "cost_zone_steps": list(zone),
        "cost_estimation_steps": list(est),
        "control_effort": list(effort),
    }


def test_headline_success_needs_arrival_a_tight_spread_and_no_late_zone_step():
    assert headline_success(_episode("a", 0))
    assert headline_success(_episode("a", 0, spread=HEADLINE_SPREAD_S))
    assert not headline_success(_episode("a", 0, spread=HEADLINE_SPREAD_S + 0.1))
    assert not headline_success(_episode("a", 0, zone=(0, 1, 0)))
    assert not headline_success(_episode("a", 0, terminated=False))


def test_summary_rates_intervals_and_paired_differences():
    rng = np.random.default_rng(4)
    eps = []
    for i in range(30):
        hard = float(rng.exponential(50.0))  # mission difficulty, shared by both policies
        eps.append(_episode("bilevel", i, est=(hard, 0, 0), time=150.0 + hard))
        eps.append(_episode("mine", i, est=(hard + 3, 0, 0), time=150.0 + hard - 2.0, spread=2.0 if i < 6 else 0.2))
    s = summarise(eps)
    assert s["bilevel"]["headline_success"]["mean"] == 1.0 and s["mine"]["headline_success"]["mean"] == pytest.approx(0.8)
    lo, hi = s["mine"]["headline_success"]["ci95"]
    assert lo < 0.8 < hi  # Wilson
    p = s["mine"]["paired_vs_bilevel"]
    assert p["estimation_cost_steps"]["mean"] == pytest.approx(3.0) and p["estimation_cost_steps"]["ci95"][0] > 0
    assert p["mission_time_s"]["mean"] == pytest.approx(-2.0) and p["mission_time_s"]["ci95"][1] < 0
    assert p["headline_success"]["mean"] == pytest.approx(-0.2) and p["headline_success"]["p_value"] < 0.05
    assert p["control_effort"]["mean"] == 0.0 and p["control_effort"]["p_value"] == 1.0
    assert "paired_vs_bilevel" not in s["bilevel"]
    text = markdown(s)
    assert "| mine | 30 | 0.80 [" in text and "Paired differences" in text


def test_spread_pairs_need_both_arrivals_and_a_missing_reference_gives_no_pairs():
    eps = [_episode("bilevel", 0), _episode("mine", 0, terminated=False), _episode("bilevel", 1), _episode("mine", 1, spread=0.5)]
    p = summarise(eps)["mine"]["paired_vs_bilevel"]
    assert p["arrival_spread_s"]["n"] == 1 and p["arrival_spread_s"]["mean"] == pytest.approx(0.3)
    alone = summarise([_episode("mine", 0)])
    assert "paired_vs_bilevel" not in alone["mine"] and "Paired" not in markdown(alone)
