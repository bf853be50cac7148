"""The learning interface: spaces and scale, the decision interval against the 10 Hz plant, the
bounded reward against its formula, the summed cost, and the paper interface left unchanged."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from uavspoof_env import learning, uav_spoof_v0
from uavspoof_env.learning import LearningReward
from uavspoof_env.learning.features import DIM
from uavspoof_env.sim.observation import config_layout


def _actions(env, rng):
    return {a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents}


def test_pettingzoo_api():
    parallel_api_test(learning.parallel_env("paper", max_steps=60), num_cycles=20)


def test_spaces_scale_and_centred_coordination_action():
    env = learning.parallel_env("random", scenario_seed=3, num_agents=5)
    obs, _ = env.reset(seed=1)
    assert env.observation_space("uav_4").shape == (DIM,) and set(obs) == set(env.possible_agents)
    assert env.config.z_max == pytest.approx(4 * env.config.rho)  # headroom for missions of a larger rho
    env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert env.par.world.z[0] == pytest.approx(env.config.rho)  # a_z = 0 runs the target at rho
    env.step({a: np.array([0, 0, 1], np.float32) for a in env.agents})
    assert env.par.world.z[0] == pytest.approx(2 * env.config.rho)  # a_z = 1: twice the rate
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs, *_ = env.step(_actions(env, rng))
        for o in obs.values():
            assert env.observation_space("uav_0").contains(o)
    assert learning.parallel_env("paper", z_max=0.002).config.z_max == 0.002  # a given z_max is kept


def test_decision_interval_holds_the_action_for_that_many_control_periods():
    env = learning.parallel_env("paper", decision_interval=5, max_steps=12)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    periods, ks = [], []
    while env.agents:
        _, _, _, trunc, infos = env.step(_actions(env, rng))
        periods.append(infos["uav_0"]["control_periods"])
        ks.append(int(env.par.world.k[0]))
    assert periods == [5, 5, 2] and ks == [5, 10, 12] and all(trunc.values())


def test_the_paper_interface_flies_the_same_plant():
    """The wrapped env is the paper's: holding each action for the interval there gives the same
    true states bit for bit."""
    lrn = learning.parallel_env("paper", decision_interval=3, z_max=0.002)
    ref = uav_spoof_v0.parallel_env(scenario="paper", z_max=0.002)
    lrn.reset(seed=7)
    ref.reset(seed=7)
    rng = np.random.default_rng(2)
    rho = lrn.config.rho
    for _ in range(20):
        acts = _actions(lrn, rng)
        _, _, _, _, li = lrn.step(acts)
        paper = {a: np.array([*v[:2], 2 * rho * (1 + v[2]) / 0.002 - 1], np.float32) for a, v in acts.items()}
        for _ in range(3):
            _, _, _, _, ri = ref.step(paper)
        for a in lrn.possible_agents:
            assert np.array_equal(li[a]["x"], ri[a]["x"]) and np.array_equal(li[a]["x_hat"], ri[a]["x_hat"])


def test_reward_and_cost_against_the_formula():
    """Each term recomputed from the paper interface's observations and infos (float32
    observations: a tolerance of 1e-4)."""
    rt = LearningReward(w_effort=0.3)
    env = learning.parallel_env("paper", decision_interval=1, reward=rt)
    ref = uav_spoof_v0.parallel_env(scenario=env.config)
    env.reset(seed=3)
    raw, infos0 = ref.reset(seed=3)
    lay, rho, u_max = config_layout(env.config), env.config.rho, env.config.u_max
    track = lambda o, i: np.linalg.norm(o[lay["target"]] - i["x"][:2])  # noqa: E731
    rng = np.random.default_rng(3)
    prev_info = infos0
    for _ in range(30):
        acts = _actions(env, rng)
        _, r, _, _, infos = env.step(acts)
        paper = {
            a: np.array([*v[:2], (1 + v[2]) / 2 - 1], np.float32) for a, v in acts.items()
        }  # z = rho (1 + a_z), z_top = 4 rho
        new, _, _, _, ri = ref.step(paper)
        for a in env.possible_agents:
            ds = new[a][lay["s"]][0] - raw[a][lay["s"]][0]
            e, e0 = track(new[a], ri[a]), track(raw[a], prev_info[a])
            c, c0 = new[a][lay["disagreement"]][0], raw[a][lay["disagreement"]][0]
            u = ri[a]["u"]
            want = (
                min(max(ds, 0), rho) / rho
                - 0.5 * min(e / 20.0, 1)
                - 0.5 * min(abs(c) / 0.01, 1)
                - ri[a]["cost_zone"]
                - 0.3 * min((u[0] ** 2 + u[1] ** 2) / u_max**2, 1)
                + (e0 - e) / 20.0
                + (abs(c0) - abs(c)) / 0.01
            )
            assert r[a] == pytest.approx(want, abs=1e-4)
            assert infos[a]["cost"] == ri[a]["cost"]
        raw, prev_info = new, ri


def test_rewards_are_bounded_and_the_cost_is_summed_over_the_interval():
    rt = LearningReward()
    env = learning.parallel_env("paper", decision_interval=4, reward=rt, r_effect=50.0)
    env.reset(seed=0)
    rng = np.random.default_rng(4)
    lo, hi = rt.bounds
    # the approach term: the errors move at most about 2 v_max dt (m) and 4 (N - 1) rho a period
    cfg = env.config
    slack = 2 * cfg.v_max * cfg.dt / rt.track_scale + 4 * (cfg.num_agents - 1) * 2 * cfg.rho / rt.coord_scale
    lo, hi = lo - slack, hi + slack
    while env.agents:
        _, r, term, _, infos = env.step(_actions(env, rng))
        for a, v in r.items():
            bonus = rt.arrival_bonus if any(term.values()) else 0.0
            assert lo - 1e-9 <= v <= hi + bonus + 1e-9
            assert 0 <= infos[a]["cost"] <= 2 * infos[a]["control_periods"]


def test_arrival_bonus_and_determinism():
    rt = LearningReward()
    assert rt.arrival(0.0) == rt.arrival_bonus and rt.arrival(1.0) == rt.arrival_bonus / 2 and rt.arrival(5.0) == 0.0

    def run(seed):
        env = learning.parallel_env("paper", max_steps=200)
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        out = []
        while env.agents:
            obs, r, *_ = env.step(_actions(env, rng))
            out.append((obs["uav_1"].copy(), r["uav_1"]))
        return out

    a, b = run(5), run(5)
    assert len(a) == 40 and all(np.array_equal(x[0], y[0]) and x[1] == y[1] for x, y in zip(a, b))


def test_bad_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="decision_interval"):
        learning.parallel_env("paper", decision_interval=0)
    with pytest.raises(ValueError, match="decision_interval"):
        learning.parallel_env("paper", decision_interval=2.5)
    with pytest.raises(ValueError, match="coordination"):
        learning.parallel_env("paper", coordination="nobody")
    with pytest.raises(TypeError, match="reward"):
        learning.parallel_env("paper", reward={"w_track": 1})
    with pytest.raises(ValueError, match="LearningReward.track_scale"):
        LearningReward(track_scale=0.0)
    with pytest.raises(ValueError, match="LearningReward.w_zone"):
        LearningReward(w_zone=float("nan"))
    env = learning.parallel_env("paper")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="uav_1"):
        env.step({"uav_0": [0, 0, 0], "uav_1": [np.nan, 0, 0], "uav_2": [0, 0, 0]})
    with pytest.raises(KeyError, match="uav_9"):
        env.observation_space("uav_9")


def test_base_alone_is_where_the_shield_holds_the_correction_off():
    from uavspoof_env.learning.batch import base_alone

    engaged = np.array([[True, False, False], [False, True, True]])
    assert base_alone(engaged, None) is None  # unshielded: the correction everywhere
    np.testing.assert_array_equal(base_alone(engaged, "clear"), engaged)  # shielded: the base alone where engaged
    np.testing.assert_array_equal(base_alone(engaged, "engaged"), ~engaged)  # engaged: the base alone where clear
