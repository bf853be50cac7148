"""Presets, random generator, TOML, rendering, the escape-time tool, closed-loop sanity."""

import json

import numpy as np
import pytest

import baselines
from uavspoof_env import make_scenario, uav_spoof_v0
from uavspoof_env.cli import main as cli_main


@pytest.mark.parametrize("n,graph", [(2, "line"), (5, "ring"), (12, "complete"), (50, "ring")])
def test_random_scenarios_run(n, graph):
    env = uav_spoof_v0.parallel_env(scenario="random", num_agents=n, graph=graph, scenario_seed=n)
    obs, _ = env.reset(seed=0)
    assert len(obs) == n and obs["uav_0"].shape == env.observation_space("uav_0").shape
    pol = baselines.make_policy("pd_detect", env)
    for _ in range(20):
        obs, *_ = env.step(pol.act(obs))


def test_random_scenario_is_seeded_and_varied():
    a, b, c = (make_scenario("random", scenario_seed=s, num_agents=4) for s in (1, 1, 2))
    assert a == b and a != c
    assert 15 <= a.r_effect <= 70


def test_custom_adjacency():
    adj = [[0, 1, 1], [1, 0, 0], [1, 0, 0]]
    env = uav_spoof_v0.parallel_env(graph=adj)
    assert np.array_equal(env.config.adjacency, np.array(adj))


def test_toml_scenario(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('base = "paper"\nr_effect = 50.0\nbias_ramp_time = 10.0\n[reward]\ntrack = 0.5\n')
    cfg = make_scenario(str(f))
    assert cfg.r_effect == 50.0 and cfg.bias_ramp_time == 10.0 and cfg.reward.track == 0.5


def test_rgb_render_and_headless_human():
    env = uav_spoof_v0.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    env.close()
    env = uav_spoof_v0.parallel_env(render_mode="human")
    env.reset(seed=0)
    env.step({a: np.zeros(3) for a in env.agents})
    env.close()


def test_escape_time_cli(capsys):
    assert cli_main(["escape-time", "--scenario", "paper_literal", "--zeta", "10", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["k_esc_steps"] == 56 and rep["k_esc_seconds"] == pytest.approx(5.6)


def _fly(policy, scenario="paper", seed=0, **kw):
    env = uav_spoof_v0.parallel_env(scenario=scenario, **kw)
    pol = baselines.make_policy(policy, env)
    obs, infos = env.reset(seed=seed)
    pol.reset(seed)
    hist = []
    while env.agents:
        obs, rew, term, trunc, infos = env.step(pol.act(obs))
        hist.append(infos)
    return env, hist


def test_paper_literal_stalls():
    env, hist = _fly("pd_detect", "paper_literal")
    assert len(hist) == env.config.max_steps  # truncated
    assert max(i["s"] for i in hist[-1].values()) < 0.05


def test_pd_only_is_fooled_inside_the_zone():
    env, hist = _fly("pd_only")
    err = [np.linalg.norm(h["uav_1"]["x"][:2] - h["uav_1"]["x_hat"][:2]) for h in hist if h["uav_1"]["in_zone"]]
    assert err and any(h["uav_1"]["alarm"] for h in hist)  # detected on entry (the monitor still runs)
    assert np.isfinite(err).all()
