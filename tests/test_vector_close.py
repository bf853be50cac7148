"""The SB3 VecEnv's close() stops its world's worker threads."""

import threading

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv  # noqa: E402


def _pool_threads() -> int:
    return sum(t.name.startswith("uavspoof") for t in threading.enumerate())


def test_close_stops_the_worlds_threads_and_the_env_still_steps(monkeypatch):
    monkeypatch.setattr("uavspoof_env.sim.world.MIN_UAVS_PER_THREAD", 1)  # threads for a small batch
    before = _pool_threads()
    env = UAVSpoofVecEnv(n_worlds=4, num_threads=2, seed=0)
    assert env.world.num_threads == 2
    env.reset()
    env.step(np.zeros((env.num_envs, *env.action_space.shape), dtype=np.float32))
    assert _pool_threads() > before  # the worker started
    env.close()
    assert env.world._pool is None and env.world.num_threads == 1 and _pool_threads() == before
    env.close()  # twice is fine
    obs, *_ = env.step(np.zeros((env.num_envs, *env.action_space.shape), dtype=np.float32))  # serially now
    assert obs.shape == (env.num_envs, env.observation_space.shape[0])


def test_close_of_a_serial_env_is_harmless():
    env = UAVSpoofVecEnv(n_worlds=1)
    env.close()
    env.reset()
