"""The shipped checkers: PettingZoo, Gymnasium, SB3, SuperSuit."""

import warnings

import gymnasium as gym
import numpy as np
import pettingzoo
import pytest

import uavspoof_env
from uavspoof_env import uav_spoof_v0

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test


@pytest.mark.parametrize("coordination", ["policy", "env"])
def test_parallel_api(coordination):
    parallel_api_test(uav_spoof_v0.parallel_env(coordination=coordination), num_cycles=300)


def test_aec_api():
    api_test(uav_spoof_v0.env(), num_cycles=100)


def test_parallel_seed():
    parallel_seed_test(lambda: uav_spoof_v0.parallel_env())


def test_pettingzoo_registry():
    env = pettingzoo.make("parallel", uavspoof_env.PETTINGZOO_ID, r_effect=50.0)
    assert env.config.r_effect == 50.0
    aec = pettingzoo.make("aec", uavspoof_env.PETTINGZOO_ID)
    aec.reset(seed=0)
    assert aec.agent_selection == "uav_0"


@pytest.mark.parametrize("gym_id", uavspoof_env.GYM_IDS)
def test_gymnasium_check_env(gym_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(gym_id)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("gym_id", uavspoof_env.GYM_IDS)
def test_sb3_check_env(gym_id):
    from stable_baselines3.common.env_checker import check_env

    check_env(gym.make(gym_id).unwrapped, warn=False)


def test_supersuit_route_to_sb3():
    ss = pytest.importorskip("supersuit")
    from stable_baselines3 import PPO

    vec = ss.pettingzoo_env_to_vec_env_v1(uav_spoof_v0.parallel_env())
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
    model = PPO("MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=1, verbose=0)
    model.learn(192)
    assert vec.observation_space.shape == (42,)


def test_project_vec_env_shapes_and_autoreset():
    from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

    vec = UAVSpoofVecEnv(n_worlds=2, seed=0, max_steps=5)
    obs = vec.reset()
    assert obs.shape == (6, vec.observation_space.shape[0])
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs, rew, dones, infos = vec.step(rng.uniform(-1, 1, (6, 3)))
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert "terminal_observation" in infos[0]
    t_index = uavspoof_env.sim.observation.layout(3)["time"].start
    assert np.allclose(obs[:, t_index], 0.0)  # reset in place


def test_max_cycles_is_the_step_limit():
    from pettingzoo.test import max_cycles_test

    from uavspoof_env import uav_spoof_v0

    max_cycles_test(uav_spoof_v0)
    env = uav_spoof_v0.parallel_env(max_cycles=7)
    assert env.config.max_steps == 7


def test_submodules_load_on_first_use():
    import subprocess
    import sys

    code = "import uavspoof_env; v = uavspoof_env.views.gymnasium_vector.UAVSpoofVectorEnv(n_worlds=2); print(v.num_envs)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "6"
