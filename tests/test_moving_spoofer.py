"""A moving spoofer: the zone's centre x^a_k = x^a + v^a k dt, everywhere the zone is used."""

import dataclasses

import numpy as np
import pytest

from uavspoof_env import baselines, make_scenario, uav_spoof_v0
from uavspoof_env.harness.rollout import run_episode
from uavspoof_env.sim.observation import config_layout


def test_the_zone_moves_as_its_closed_form_and_spoofs_where_it_is():
    v = (-0.8, 0.3)
    env = uav_spoof_v0.parallel_env(scenario="paper", attacker_velocity=v, r_effect=40.0, max_steps=1400)
    obs, _ = env.reset(seed=3)
    w, c = env.world, env.config
    layout = config_layout(c)
    pol = baselines.make_policy("bilevel", env)
    pol.reset(3)
    inside_steps = 0
    while env.agents:
        obs, _, _, _, infos = env.step(pol.act(obs))
        k = int(w.k[0])
        centre = np.array(c.attacker) + np.array(v) * k * c.dt
        assert np.allclose(w.zone_centre[0], centre, rtol=0, atol=1e-9)
        dist = np.linalg.norm(w.x[0, :, :2] - centre, axis=1)
        inside = dist < c.r_effect
        assert np.array_equal(w.in_zone[0], inside)
        assert np.array_equal(np.linalg.norm(w.d[0], axis=1) > 0, inside)  # the bias only where the zone is now
        inside_steps += int(inside.sum())
        for i, a in enumerate(env.possible_agents):
            if w.attacker_known[0, i]:  # once known, the UAV is told where the zone is now
                assert np.allclose(obs[a][layout["attacker"]], centre, atol=1e-3)
    assert inside_steps > 0 and w.attacker_known[0].any()


def test_a_static_spoofer_is_the_default_and_flies_as_before():
    c = make_scenario("paper")
    assert c.attacker_velocity == (0.0, 0.0)
    runs = []
    for kw in ({}, {"attacker_velocity": (0.0, 0.0)}):
        env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=30, **kw)
        runs.append(run_episode(env, baselines.make_policy("pd_only", env), 0, trace=True))
    a, b = runs
    for key in ("steps", "arrival_step", "cost_zone_steps", "cost_estimation_steps"):
        assert a[key] == b[key], key
    assert all(np.array_equal(a["trace"][k], b["trace"][k]) for k in a["trace"])


def test_random_missions_draw_a_velocity_last():
    static = make_scenario("random", scenario_seed=11, num_agents=4)
    moving = make_scenario("random", scenario_seed=11, num_agents=4, attacker_speed_max=2.0)
    assert static.attacker_velocity == (0.0, 0.0)
    speed = float(np.hypot(*moving.attacker_velocity))
    assert 0.0 < speed <= 2.0
    assert dataclasses.replace(moving, attacker_velocity=(0.0, 0.0)) == static  # everything else as drawn before


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"attacker_velocity": (float("nan"), 0.0)}, "attacker_velocity"),
        ({"attacker_velocity": (1.0,)}, "attacker_velocity"),
        ({"attacker_velocity": (2e3, 0.0)}, "attacker_velocity"),
    ],
)
def test_bad_velocities_are_refused_by_name(kw, field):
    with pytest.raises(ValueError, match=field):
        make_scenario("paper", **kw)
    with pytest.raises(ValueError, match="attacker_speed_max"):
        make_scenario("random", scenario_seed=1, attacker_speed_max=-1.0)


def test_toml_round_trip(tmp_path):
    f = tmp_path / "moving.toml"
    f.write_text('base = "paper"\nattacker_velocity = [0.5, -1.5]\n')
    assert make_scenario(str(f)).attacker_velocity == (0.5, -1.5)


def test_route_point_is_piecewise_linear_interpolation():
    from uavspoof_env.core.spoofer import route_point

    route = ((10.0, 50.0, 0.0), (15.0, 50.0, 40.0), (40.0, -10.0, 40.0))
    row = np.array([0.0, 0.0, *np.ravel(route)])
    times, xs, ys = np.array([0.0, *[r[0] for r in route]]), [0.0, *[r[1] for r in route]], [0.0, *[r[2] for r in route]]
    for t in np.linspace(0.0, 60.0, 121):
        want = (np.interp(t, times, xs), np.interp(t, times, ys))  # held at the last waypoint after it
        assert route_point(row, 0, 2, 3, t) == pytest.approx(want, abs=1e-12)


def test_a_zone_on_a_route_spoofs_where_it_is():
    route = ((20.0, 250.0, 250.0), (60.0, 150.0, 300.0))
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=40.0, attacker_waypoints=route, max_steps=900)
    obs, _ = env.reset(seed=1)
    w, c = env.world, env.config
    pol = baselines.make_policy("bilevel", env)
    pol.reset(1)
    times = [0.0, 20.0, 60.0]
    while env.agents:
        obs, *_ = env.step(pol.act(obs))
        t = float(w.k[0] * c.dt)
        centre = np.array([np.interp(t, times, [200.0, 250.0, 150.0]), np.interp(t, times, [200.0, 250.0, 300.0])])
        assert np.allclose(w.zone_centre[0], centre, atol=1e-9)
        inside = np.linalg.norm(w.x[0, :, :2] - centre, axis=1) <= c.r_effect
        assert np.array_equal(w.in_zone[0], inside)
