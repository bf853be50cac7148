"""Presets, random generator, TOML, rendering, the escape-time tool, closed-loop sanity."""

import hashlib
import json
import math

import numpy as np
import pytest

from uavspoof_env import ScenarioConfig, baselines, make_scenario, random_scenario, uav_spoof_v0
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


# --- the random generator: small teams unchanged, large teams flyable -------------------------------
def _old_random_scenario(scenario_seed, num_agents, graph="complete", ramp_probability=0.3):
    """The generator before large teams (at most 200 UAVs), frozen, with the Bezier arithmetic of
    ``core.bezier`` inlined: ``random_scenario`` must keep returning this for up to 6 UAVs, the
    training and held-out missions (3 and 5 UAVs) among them."""

    def coef(ctrl):
        P0, P1, P2, P3 = (ctrl[..., j, :] for j in range(4))
        return np.moveaxis(np.stack([P0, 3.0 * (P1 - P0), 3.0 * (P0 - 2.0 * P1 + P2), P3 - 3.0 * P2 + 3.0 * P1 - P0], -2), -2, 0)

    rng = np.random.default_rng(scenario_seed)
    n = num_agents
    spacing, length = 60.0, 400.0 + 4.0 * n
    width = spacing * (n - 1)
    starts = np.stack([np.linspace(0.0, width, n), np.zeros(n)], -1)
    goals = np.stack([width / 2 + np.linspace(-5.0 * (n - 1), 5.0 * (n - 1), n), np.full(n, length)], -1)
    p1 = starts + np.stack([rng.uniform(-60, 60, n), rng.uniform(0.2, 0.4, n) * length], -1)
    p2 = goals + np.stack([rng.uniform(-60, 60, n), -rng.uniform(0.2, 0.4, n) * length], -1)
    ctrl = np.stack([starts, p1, p2, goals], axis=1)
    victim = rng.integers(n)
    s_att = rng.uniform(0.3, 0.7)
    offset = rng.uniform(-10.0, 10.0, 2)
    c, s = coef(ctrl[victim]), np.asarray(s_att, dtype=float)[..., None]
    attacker = c[0] + s * (c[1] + s * (c[2] + s * c[3])) + offset
    r_effect = float(rng.uniform(15.0, 70.0))
    angle = rng.uniform(0, 2 * np.pi)
    bias = rng.uniform(5.0, 20.0) * np.array([np.cos(angle), np.sin(angle)])
    ramp = float(rng.uniform(5.0, 20.0)) if rng.uniform() < ramp_probability else 0.0
    c, s = coef(ctrl[:, None]), np.linspace(0, 1, 201)[None][..., None]
    peak = np.max(np.linalg.norm(c[1] + s * (2.0 * c[2] + s * (3.0 * c[3])), axis=-1))
    rho = 0.8 * 5.0 * 0.1 / peak
    return ScenarioConfig(
        name=f"random-{scenario_seed}",
        control_points=ctrl,
        graph=graph,
        attacker=tuple(attacker),
        r_effect=r_effect,
        bias=tuple(bias),
        bias_ramp_time=ramp,
        rho=float(rho),
        max_steps=int(2.0 / rho),
    )


def _digest(c):
    fields = (
        c.name,
        c.control_points,
        c.graph,
        c.attacker,
        c.r_effect,
        c.bias,
        c.bias_ramp_time,
        c.rho,
        c.k_e,
        c.k_s,
        c.max_steps,
    )
    return hashlib.sha256(repr(fields).encode()).hexdigest()[:16]


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_random_small_teams_are_unchanged(n):
    rng = np.random.default_rng(n)
    seeds = [0, 1, 2, 10**8 - 1, 10**9, 10**9 + 39, *rng.integers(0, 2**31, 6).tolist()]
    for seed in seeds:
        for graph, ramp in (("complete", 0.3), ("ring", 0.3), ("line", 1.0), ("complete", 0.0)):
            assert random_scenario(seed, n, graph=graph, ramp_probability=ramp) == _old_random_scenario(seed, n, graph, ramp)
    assert make_scenario("random", scenario_seed=seeds[-1], num_agents=n) == _old_random_scenario(seeds[-1], n)


@pytest.mark.parametrize(
    "seed,n,graph,digest",
    [  # recorded from the generator before large teams (commit 05d469a)
        (0, 3, "complete", "93db9bbc6b7618ee"),
        (1, 3, "complete", "2081b3e5fbae5de7"),
        (2, 5, "complete", "3e63a98de1c1a8b7"),
        (10**8 + 7, 3, "complete", "ad45764383ab6eb6"),
        (10**8 + 8, 5, "complete", "371413cd61df66f3"),
        (12345, 5, "ring", "77a5e7c8cd8ea5a5"),
        (7, 2, "line", "8ca6a987d5997fb0"),
        (3, 6, "complete", "dc88d42e5625ce7c"),
    ],
)
def test_random_small_teams_match_recorded_digests(seed, n, graph, digest):
    assert _digest(random_scenario(seed, n, graph=graph)) == digest


@pytest.mark.parametrize("n", [7, 16, 17, 100, 1000])
def test_random_lattice_is_flyable(n):
    from uavspoof_env.config import STALL_ERROR_MIN
    from uavspoof_env.core import bezier

    for seed in range(3 if n < 1000 else 1):
        c = random_scenario(seed, n, graph="ring")
        ctrl = np.asarray(c.control_points)
        starts, goals = ctrl[:, 0], ctrl[:, 3]
        rows = min(math.isqrt(n), 4)
        assert len(np.unique(starts, axis=0)) == n and np.ptp(starts[:, 1]) == 60.0 * (rows - 1)
        assert np.allclose(np.linalg.norm(np.diff(starts, axis=0), axis=1), 60.0)  # snake order: i, i+1 neighbours
        assert np.all(goals - starts == [0.0, 400.0 + 60.0 * (rows - 1)])  # every path the same length
        assert np.all(np.diff(ctrl[:, :, 1], axis=1) > 0)  # y climbs along every path
        speed = np.linalg.norm(bezier.derivative(ctrl[:, None], np.linspace(0, 1, 201)[None]), axis=-1).max()
        assert c.rho * speed / c.dt == pytest.approx(0.8 * c.v_max)  # peak reference speed 80 % of v_max
        assert c.rho / c.k_e >= STALL_ERROR_MIN * (1 - 1e-9) and c.k_e <= 5e-5
        assert c.max_steps == int(2.0 / c.rho) and c.max_steps < 4000
        # the zone sits in the corridor: no start or goal within r_effect + 40 m of its centre
        dist = np.linalg.norm(np.concatenate([starts, goals]) - np.asarray(c.attacker), axis=1)
        assert dist.min() > c.r_effect + 40.0
        assert 15 <= c.r_effect <= 70


def test_random_consensus_gain_and_limits():
    assert random_scenario(0, 1000, graph="ring").k_s == 0.02
    assert random_scenario(0, 50, graph="complete").k_s == 0.02
    assert random_scenario(0, 300, graph="complete").k_s == pytest.approx(1 / 300)
    assert random_scenario(0, 1000, graph="complete").num_agents == 1000
    for bad in (1, 1001, 3.0):
        with pytest.raises(ValueError, match="num_agents"):
            random_scenario(0, bad)


def test_random_refuses_what_it_cannot_fly():
    with pytest.raises(ValueError, match=r"^k_e: rho / k_e"):
        random_scenario(0, 100, k_e=5e-4)
    with pytest.raises(ValueError, match=r"^k_s: k_s \* lambda_max"):
        random_scenario(0, 300, graph="complete", k_s=0.02)
    with pytest.raises(ValueError, match=r"^rho: the fastest virtual target"):
        random_scenario(0, 3, rho=0.01)
    with pytest.raises(ValueError, match=r"^v_max"):
        random_scenario(0, 3, v_max=-1.0)
    # replace() still builds them on purpose
    assert random_scenario(0, 100).replace(k_e=5e-4).k_e == 5e-4


def test_random_uses_overridden_speed_and_rate():
    base = random_scenario(4, 100)
    slow = random_scenario(4, 100, v_max=2.5)
    assert slow.rho == pytest.approx(base.rho / 2) and slow.rho / slow.k_e == pytest.approx(13.333333)
    assert slow.max_steps == int(2.0 / slow.rho)
    given = random_scenario(4, 3, rho=5e-4)
    assert given.rho == 5e-4 and given.max_steps == int(2.0 / 5e-4) and given.k_e == pytest.approx(5e-4 / (40.0 / 3.0))


def test_random_lattice_mission_completes():
    env, hist = _fly("bilevel", "random", scenario_seed=1, num_agents=16, graph="complete")
    arrival = np.array([hist[-1][a]["arrival_step"] for a in env.possible_agents])
    assert (arrival >= 0).all() and len(hist) < env.config.max_steps
    assert (arrival.max() - arrival.min()) * env.config.dt <= 2.0


def test_the_scenario_files_in_the_docs_load(tmp_path):
    """Every ```toml block of the docs that starts from a base is a scenario file that loads."""
    import re
    from pathlib import Path

    docs = Path(__file__).resolve().parent.parent / "docs"
    blocks = [b for page in docs.glob("*.md") for b in re.findall(r"```toml\n(.*?)```", page.read_text(), re.S)]
    scenario_files = [b for b in blocks if re.search(r"^base = ", b, re.M)]
    assert len(scenario_files) >= 3
    for i, text in enumerate(scenario_files):
        f = tmp_path / f"s{i}.toml"
        f.write_text(text)
        make_scenario(str(f))
