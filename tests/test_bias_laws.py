"""The capture and stealthy bias laws against their formulas, in closed loop."""

import dataclasses

import numpy as np
import pytest

from uavspoof_env import baselines, make_scenario, uav_spoof_v0
from uavspoof_env.core import detector, spoofer
from uavspoof_env.harness.rollout import run_episode


def fly(law, **kw):
    env = uav_spoof_v0.parallel_env(scenario="paper", bias_law=law, r_effect=50.0, **kw)
    pol = baselines.make_policy("pd_only", env)
    obs, _ = env.reset(seed=0)
    pol.reset(0)
    w, rows = env.world, []
    while env.agents:
        x_prev = w.x[0]
        obs, *_ = env.step(pol.act(obs))
        rows.append(
            {
                "x": w.x[0].copy(),
                "d": w.d[0].copy(),
                "S": w.S[0].copy(),
                "alarm": w.alarm[0].copy(),
                "inside": w.in_zone[0].copy(),
                "x_prev": x_prev,
            }
        )
    return env, rows


def test_capture_reports_every_uav_at_the_fake_point():
    env, rows = fly("capture", capture_point=(150.0, 240.0), bias_ramp_time=2.0)
    c, ramp = env.config, 2.0 / 0.1
    steps_in = np.zeros(3)
    full = 0
    for r in rows:
        steps_in = np.where(r["inside"], steps_in + 1, 0)
        frac = np.minimum(1.0, steps_in / ramp)[:, None]
        expected = (np.array(c.capture_point) - r["x"][:, :2]) * frac * r["inside"][:, None]
        assert np.allclose(r["d"], expected, rtol=0, atol=1e-9)
        # at full strength the noise-free reading is the fake point, whatever the UAV's position
        held = r["inside"] & (steps_in >= ramp)
        assert np.allclose(r["x"][held, :2] + r["d"][held], c.capture_point, atol=1e-9)
        full += int(held.sum())
    assert full > 0


def test_the_stealthy_law_never_raises_the_alarm_inside():
    eps = 0.2
    env, rows = fly("stealthy", stealth_margin=eps)
    h = env.world.threshold
    inside = np.array([r["inside"] for r in rows])
    S = np.array([r["S"] for r in rows])
    alarm = np.array([r["alarm"] for r in rows])
    level = (1 - eps) * h
    S_prev = np.vstack([np.zeros((1, 3)), S[:-1]])
    held = inside & (S_prev <= level)  # inside, and not carrying an alarm from before (a false one, or the exit's)
    assert held.sum() > 50
    assert (S[held] <= level * (1 + 1e-9)).all() and not alarm[held].any()
    assert (S[inside] <= np.maximum(level, env.config.delta * S_prev[inside]) * (1 + 1e-9)).all()
    # the offset law on the same mission is seen at once
    _, offset = fly("offset")
    assert any((r["alarm"] & r["inside"]).any() for r in offset)


def test_stealthy_reading_meets_its_budget_exactly():
    rng = np.random.default_rng(3)
    for _ in range(200):
        prior, target = rng.normal(0, 5, 2), rng.normal(0, 20, 2)
        P = rng.uniform(0.5, 4.0, 2)
        budget = rng.uniform(0.1, 10.0)
        y = spoofer.stealthy_reading(prior[0], prior[1], target[0], target[1], P[0], P[1], budget)
        e = np.array(y) - prior
        stat = detector.axis_chi2_statistic(e[0], e[1], P[0], P[1])
        q = detector.axis_chi2_statistic(*(target - prior), P[0], P[1])
        assert stat == pytest.approx(min(q, budget), rel=1e-8)
        t = target - prior
        assert abs(e[0] * t[1] - e[1] * t[0]) < 1e-9  # on the line to the target


def test_the_stealthy_attacker_induces_a_larger_error_with_a_smaller_margin():
    errors = {}
    for eps in (0.05, 0.5):
        env = uav_spoof_v0.parallel_env(
            scenario="paper", bias_law="stealthy", stealth_margin=eps, r_effect=50.0, bias=(30.0, 30.0)
        )
        res = run_episode(env, baselines.make_policy("pd_only", env), 0)
        errors[eps] = max(a["max_error_in_zone_m"] for a in res["attacked"])
    assert errors[0.05] > errors[0.5] > 0


def test_random_missions_draw_the_laws_last():
    base = make_scenario("random", scenario_seed=5)
    drawn = {make_scenario("random", scenario_seed=s, bias_laws=("capture", "stealthy")).bias_law for s in range(20)}
    assert drawn == {"capture", "stealthy"} and base.bias_law == "offset"
    one = make_scenario("random", scenario_seed=5, bias_laws=("offset", "capture", "stealthy"))
    same = dict(bias_law="offset", capture_point=base.capture_point, stealth_margin=base.stealth_margin)
    assert dataclasses.replace(one, **same) == base


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"bias_law": "jam"}, "bias_law"),
        ({"stealth_margin": 1.0}, "stealth_margin"),
        ({"stealth_margin": -0.1}, "stealth_margin"),
        ({"capture_point": (float("inf"), 0.0)}, "capture_point"),
    ],
)
def test_bad_laws_are_refused_by_name(kw, field):
    with pytest.raises(ValueError, match=field):
        make_scenario("paper", **kw)
    with pytest.raises(ValueError, match="bias_laws"):
        make_scenario("random", scenario_seed=1, bias_laws=("offset", "jam"))


def test_toml_round_trip(tmp_path):
    f = tmp_path / "capture.toml"
    f.write_text('base = "paper"\nbias_law = "capture"\ncapture_point = [120.0, 250.0]\nstealth_margin = 0.3\n')
    c = make_scenario(str(f))
    assert (c.bias_law, c.capture_point, c.stealth_margin) == ("capture", (120.0, 250.0), 0.3)


@pytest.mark.parametrize("delay, ramp", [(1.0, 0.0), (2.5, 3.0)])
def test_meaconing_reports_each_uav_where_it_was_tau_ago(delay, ramp):
    """d_k = (r_{k - tau} - r_k) min(1, t_in / T_ramp) inside the zone, r before the start as r_0."""
    env, rows = fly("meaconing", meaconing_delay=delay, bias_ramp_time=ramp)
    tau, ramp_steps = round(delay / 0.1), ramp / 0.1
    start = np.array(env.config.control_points)[:, 0]
    past = [start] * tau + [r["x"][:, :2] for r in rows]
    steps_in = np.zeros(3)
    checked = 0
    for k, r in enumerate(rows):
        steps_in = np.where(r["inside"], steps_in + 1, 0)
        frac = np.minimum(1.0, steps_in / ramp_steps) if ramp_steps else np.ones(3)
        want = np.where(r["inside"][:, None], (past[k] - r["x"][:, :2]) * frac[:, None], 0.0)
        np.testing.assert_allclose(r["d"], want, rtol=0, atol=1e-9)
        checked += int(r["inside"].sum())
    assert checked > 0
