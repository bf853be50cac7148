"""Locating a spoofer from signal strength: the closed forms, the estimator against a noise-free case
and its covariance against Monte Carlo, and the estimated location in closed loop."""

import numpy as np
import pytest

from uavspoof_env import baselines, make_scenario, uav_spoof_v0
from uavspoof_env.core import localise
from uavspoof_env.harness.rollout import run_episode
from uavspoof_env.sim import kernel
from uavspoof_env.sim.observation import config_layout

X_A = np.array([200.0, 230.0])


def _readings(rng, n=40):
    points = rng.uniform(100.0, 300.0, (n, 2))
    return points, np.linalg.norm(points - X_A, axis=1)


def test_the_path_loss_and_its_inverse():
    d = np.array([1.0, 10.0, 100.0])
    np.testing.assert_allclose(localise.received_power(d, 30.0, 2.0), [30.0, 10.0, -10.0])  # -20 dB a decade
    # with no shadowing the squared range comes back exactly; with shadowing it is unbiased on average
    np.testing.assert_allclose(localise.range_squared(localise.received_power(d, 30.0, 3.0), 30.0, 3.0, 0.0), d**2)
    rng = np.random.default_rng(0)
    v = rng.normal(0.0, 4.0, 400_000)
    d2 = localise.range_squared(localise.received_power(np.full(v.size, 50.0), 30.0, 2.0, v), 30.0, 2.0, 4.0)
    assert d2.mean() == pytest.approx(2500.0, rel=0.01)


def test_noise_free_readings_place_the_spoofer_exactly():
    points, d = _readings(np.random.default_rng(1), n=3)
    F, g, M = localise.sums(points, d**2, 0.0, 2.0)
    x, Sigma, ok = localise.estimate(F, g, M)
    assert ok and np.allclose(x, X_A, atol=1e-6) and np.allclose(Sigma, 0.0)


def test_readings_on_one_line_do_not_place_it():
    points = np.stack([np.linspace(0.0, 100.0, 20), np.zeros(20)], 1)
    F, g, M = localise.sums(points, np.sum((points - X_A) ** 2, axis=1), 0.0, 2.0)
    _, _, ok = localise.estimate(F, g, M)
    assert not ok  # mirrored about the line: two places fit


def test_the_estimate_is_unbiased_and_its_covariance_matches_monte_carlo():
    rng = np.random.default_rng(2)
    points, d = _readings(rng)
    shadowing = 2.0
    est, covs = [], []
    for _ in range(4000):
        power = localise.received_power(d, 30.0, 2.0, rng.normal(0.0, shadowing, d.size))
        F, g, M = localise.sums(points, localise.range_squared(power, 30.0, 2.0, shadowing), shadowing, 2.0)
        x, Sigma, ok = localise.estimate(F, g, M)
        assert ok
        est.append(x)
        covs.append(Sigma)
    est = np.array(est)
    mc = np.cov(est.T)
    sd = np.sqrt(np.diag(mc))
    assert np.all(np.abs(est.mean(axis=0) - X_A) < 4 * sd / np.sqrt(len(est)))  # unbiased
    predicted = np.median(np.array(covs), axis=0)
    np.testing.assert_allclose(np.diag(predicted), np.diag(mc), rtol=0.3)  # the plug-in sandwich, within 30 %


def test_the_widened_radius_adds_two_standard_deviations():
    Sigma = np.array([[9.0, 0.0], [0.0, 4.0]])
    assert localise.widened_radius(np.array(30.0), Sigma) == pytest.approx(36.0)


def test_a_zone_is_shown_where_the_team_estimates_it():
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=50.0, attacker_location="estimated", max_steps=1300)
    ep = run_episode(env, baselines.make_policy("bilevel", env), 0)
    w = env.world
    assert w.zones[0, 0, kernel.Z_EST_OK] > 0
    est, r_wide = w.zones[0, 0, kernel.Z_EST : kernel.Z_EST + 2], w.zones[0, 0, kernel.Z_EST_R]
    assert np.linalg.norm(est - w.zone_centre[0]) < 20.0 and r_wide > 50.0
    obs = env.world.observations()[0]
    known = w.zone_known[0, :, 0]
    assert known.any() and all(a["escaped_in_time"] for a in ep["attacked"] if a["k_a"] >= 0)
    lay = config_layout(env.config)
    for i in np.flatnonzero(known):
        np.testing.assert_allclose(obs[i, lay["attacker"]], est, atol=1e-3)
        assert obs[i, lay["r_effect"]][0] == pytest.approx(r_wide, abs=1e-3)


def test_the_revealed_location_is_the_default_and_readings_do_not_touch_the_noise_stream():
    assert make_scenario("paper").attacker_location == "revealed"
    runs = []
    for loc in ("revealed", "estimated"):
        env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=50.0, attacker_location=loc, max_steps=600)
        runs.append(run_episode(env, baselines.make_policy("pd_only", env), 3, trace=True))
    # before any detection the two flights are the same: the readings draw from their own generator
    np.testing.assert_array_equal(runs[0]["trace"]["x"], runs[1]["trace"]["x"])


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"attacker_location": "guessed"}, "attacker_location"),
        ({"rss_shadowing": -1.0}, "rss_shadowing"),
        ({"path_loss_exponent": 0.5}, "path_loss_exponent"),
        ({"rss_range": 0.5}, "rss_range"),
    ],
)
def test_bad_location_settings_are_refused_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        make_scenario("paper", **kw)
