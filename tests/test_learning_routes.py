"""The learning interface on every route: the batched core against the PettingZoo env, the SB3
vector env, the versioned PettingZoo module, the TorchRL/BenchMARL env, and a short training run
per learner."""

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test

import uavspoof_env
from uavspoof_env import learning, uav_spoof_v1
from uavspoof_env.learning.batch import LearningBatch
from uavspoof_env.learning.features import DIM


def _run_both(max_steps, seed=3, interval=5, **settings):
    par = learning.parallel_env("paper", decision_interval=interval, max_steps=max_steps, **settings)
    bat = LearningBatch(1, "paper", decision_interval=interval, max_steps=max_steps, **settings)
    fp, _ = par.reset(seed=seed)
    fb = bat.reset(seed=seed)
    assert np.array_equal(np.stack(list(fp.values())), fb)
    rng = np.random.default_rng(seed)
    n = 0
    while par.agents:
        a = rng.uniform(-1, 1, (3, 3)).astype(np.float32)
        fp, rp, tp, trp, ip = par.step(dict(zip(par.possible_agents, a)))
        out = bat.step(a)
        n += 1
        assert np.array_equal(np.array(list(rp.values())), out["reward"][0])
        assert np.array_equal([ip[k]["cost"] for k in par.possible_agents], out["cost"][0])
        assert ip["uav_0"]["control_periods"] == out["control_periods"][0]
        if par.agents:
            assert np.array_equal(np.stack(list(fp.values())), out["features"])
        else:
            assert np.array_equal(np.stack(list(fp.values())), out["final_features"][0])
            assert bool(out["truncated"][0]) == all(trp.values())
    return n


def test_the_batch_equals_the_pettingzoo_env_bit_for_bit():
    assert _run_both(max_steps=83) == 17  # 16 full decisions and one of 3 control periods
    _run_both(max_steps=40, interval=1, r_effect=50.0)


def test_worlds_end_inside_a_decision_and_restart_at_its_end():
    bat = LearningBatch(2, "paper", decision_interval=4, max_steps=6)
    bat.reset(seed=0)
    out = bat.step(np.zeros((6, 3)))
    assert list(out["control_periods"]) == [4, 4] and out["final_features"] is None
    out = bat.step(np.zeros((6, 3)))
    assert list(out["control_periods"]) == [2, 2] and out["truncated"].all()
    assert out["final_features"].shape == (2, 3, DIM)
    assert (bat.world.k == 0).all()  # reset at the end of the decision (same-step autoreset)


def test_without_autoreset_the_caller_restarts_the_worlds():
    bat = LearningBatch(2, "paper", decision_interval=4, max_steps=6, autoreset=False)
    bat.reset(seed=0)
    bat.step(np.zeros((6, 3)))
    out = bat.step(np.zeros((6, 3)))
    assert out["truncated"].all() and out["final_features"] is None
    feats = bat.reset_worlds([1])
    assert bat.world.k[1] == 0 and feats.shape == (6, DIM)


def test_the_residual_base_acts_once_per_control_period():
    calls = []

    class Base:
        def reset(self, worlds):
            pass

        def act(self, raw):
            calls.append(raw.shape)
            return np.zeros((raw.shape[0], 3))

    bat = LearningBatch(2, "paper", decision_interval=5, base=Base())
    assert bat.reset(seed=0).shape == (6, DIM + 3) and len(calls) == 1
    bat.step(np.zeros((6, 2)))
    assert len(calls) == 1 + 5  # 4 more inside the decision, 1 for the next decision's features
    with pytest.raises(ValueError, match="uav_1"):
        bat.step(np.array([[0, 0], [np.nan, 0], [0, 0], [0, 0], [0, 0], [0, 0]]))


def test_sb3_vector_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env  # noqa: F401  (the single-env checker; see below)

    from uavspoof_env.learning.sb3_vector import LearningVecEnv

    env = LearningVecEnv(2, "paper", seed=0, decision_interval=5, max_steps=12)
    obs = env.reset()
    assert obs.shape == (6, DIM) and env.observation_space.contains(obs[0])
    for _ in range(2):
        obs, rew, dones, infos = env.step(np.zeros((6, 3), np.float32))
    obs, rew, dones, infos = env.step(np.zeros((6, 3), np.float32))
    assert dones.all() and infos[0]["TimeLimit.truncated"] and infos[0]["control_periods"] == 2
    assert infos[0]["terminal_observation"].shape == (DIM,) and "cost" in infos[5]
    with pytest.raises(ValueError, match="uav_2"):
        env.step(np.array([[0, 0, 0]] * 2 + [[0, np.inf, 0]] + [[0, 0, 0]] * 3))


def test_versioned_pettingzoo_module_and_registry():
    parallel_api_test(uav_spoof_v1.parallel_env(max_steps=60), num_cycles=20)
    api_test(uav_spoof_v1.env(max_steps=60), num_cycles=20)
    import pettingzoo

    env = pettingzoo.make("parallel", uavspoof_env.PETTINGZOO_LEARNING_ID, r_effect=50.0)
    assert env.metadata["name"] == "uav_spoof_v1" and env.observation_space("uav_0").shape == (DIM,)


def test_the_paper_interface_is_unchanged():
    """v0 keeps its raw observations, its reward and one control period per step."""
    from uavspoof_env import uav_spoof_v0

    env = uav_spoof_v0.parallel_env()
    obs, _ = env.reset(seed=0)
    assert env.metadata["name"] == "uav_spoof_v0" and obs["uav_0"].shape != (DIM,)
    env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert env.world.k[0] == 1


def test_torchrl_env_specs_and_a_short_benchmarl_run(tmp_path):
    pytest.importorskip("benchmarl")
    from torchrl.envs.utils import check_env_specs

    from uavspoof_env.agents import load_policy
    from uavspoof_env.agents.benchmarl import LearningTorchEnv, train

    check_env_specs(LearningTorchEnv(n_worlds=3, seed=0))
    train("mappo", 1200, 0, tmp_path / "mappo", n_worlds=4, progress_bar=False)
    assert (tmp_path / "mappo" / "curve.csv").exists()
    # the saved policy flies a 5-UAV mission of the paper interface (groups of the training team)
    env = uav_spoof_v1.raw_env("random", scenario_seed=1, num_agents=5).par
    pol = load_policy(tmp_path / "mappo", env)
    obs, _ = env.reset(seed=0)
    pol.reset(0)
    acts = pol.act(obs)
    assert len(acts) == 5 and all(env.action_space(k).contains(v) for k, v in acts.items())


def test_benchmarl_residual_run_flies_over_the_baseline(tmp_path):
    """setup="residual" on the BenchMARL route: 2-D corrections, the base action in the features,
    and the saved policy flies the paper interface over the bi-level baseline."""
    pytest.importorskip("benchmarl")
    from uavspoof_env.agents import load_policy
    from uavspoof_env.agents.benchmarl import LearningTorchEnv, train

    env = LearningTorchEnv(n_worlds=2, seed=0, setup="residual")
    assert env.batch.residual and env.batch.action_dim == 2 and env.batch.obs_dim == DIM + 3
    with pytest.raises(ValueError, match="setup"):
        LearningTorchEnv(n_worlds=2, seed=0, setup="both")
    train("mappo", 400, 0, tmp_path / "res", n_worlds=2, progress_bar=False, setup="residual")
    par = uav_spoof_v1.raw_env("paper", max_steps=20).par
    pol = load_policy(tmp_path / "res", par)
    assert pol.residual and pol.settings["setup"] == "residual"
    shielded = LearningTorchEnv(n_worlds=2, seed=0, setup="shielded")
    assert shielded.batch.shield and shielded.batch.obs_dim == DIM + 3
    obs, _ = par.reset(seed=0)
    pol.reset(0)
    acts = pol.act(obs)
    assert all(par.action_space(k).contains(v) for k, v in acts.items())


def test_env_coordination_leaves_z_to_the_paper_law():
    """coordination="env": the action is the acceleration only, on every route, and the batch
    still equals the PettingZoo env bit for bit."""
    par = learning.parallel_env("paper", coordination="env", max_steps=40)
    assert par.action_space("uav_0").shape == (2,)
    bat = LearningBatch(1, "paper", coordination="env", max_steps=40)
    assert bat.action_dim == 2
    fp, _ = par.reset(seed=1)
    bat.reset(seed=1)
    rng = np.random.default_rng(1)
    while par.agents:
        a = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        _, rp, *_ = par.step(dict(zip(par.possible_agents, a)))
        out = bat.step(a)
        assert np.array_equal(np.array(list(rp.values())), out["reward"][0])
    with pytest.raises(ValueError, match="residual"):
        LearningBatch(1, "paper", coordination="env", base=object())


def test_a_shield_needs_a_base_that_says_where_its_safety_level_is_engaged():
    class NoGuard:
        def reset(self, worlds):
            pass

        def act(self, raw):
            return np.zeros((len(raw), 3))

    with pytest.raises(ValueError, match="shield"):
        LearningBatch(1, "paper", base=NoGuard(), shield=True)
    with pytest.raises(ValueError, match="shield"):
        LearningBatch(1, "paper", base=NoGuard(), shield="engaged")
    with pytest.raises(ValueError, match="shield: must be one of"):
        LearningBatch(1, "paper", shield="sometimes")


def test_gymnasium_vector_env():
    from gymnasium.utils.env_checker import data_equivalence

    from uavspoof_env.learning.gymnasium_vector import LearningVectorEnv

    env = LearningVectorEnv(2, "paper", decision_interval=5, max_steps=12)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6, DIM) and env.observation_space.contains(obs)
    twin = LearningVectorEnv(2, "paper", decision_interval=5, max_steps=12)
    assert data_equivalence(twin.reset(seed=0)[0], obs)
    for _ in range(2):
        obs, rew, term, trunc, infos = env.step(np.zeros((6, 3), np.float32))
        assert not (term | trunc).any() and infos["control_periods"][0] == 5
    obs, rew, term, trunc, infos = env.step(np.zeros((6, 3), np.float32))
    assert trunc.all() and infos["_final_obs"].all() and infos["final_obs"][0].shape == (DIM,)
    assert infos["control_periods"][0] == 2 and env.metadata["autoreset_mode"].value == "SameStep"
    env.close()
