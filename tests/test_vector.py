"""The vector views over one batched world: Gymnasium VectorEnv and SB3 VecEnv."""

import numpy as np
import pytest

from uavspoof_env.gym_vector import UAVSpoofVectorEnv
from uavspoof_env.observation import layout

T = layout(3)["time"].start


def test_gym_vector_env_spaces_autoreset_and_infos():
    env = UAVSpoofVectorEnv(n_worlds=2, seed=0, max_steps=5)
    obs, info = env.reset(seed=0)
    assert env.num_envs == 6 and obs.shape == (6, 42) and obs.dtype == np.float32
    assert env.observation_space.contains(obs) and info == {}
    rng = np.random.default_rng(0)
    for k in range(5):
        obs, rew, term, trunc, infos = env.step(env.action_space.sample() * 0 + rng.uniform(-1, 1, (6, 3)))
        assert rew.shape == term.shape == trunc.shape == (6,)
        assert infos["cost"].shape == (6,) and infos["_cost"].all()
        if k < 4:
            assert not trunc.any() and "final_obs" not in infos
    assert trunc.all() and not term.any()
    assert infos["_final_obs"].all()
    final = np.stack(infos["final_obs"])
    assert np.allclose(final[:, T], 0.5) and np.allclose(obs[:, T], 0.0)  # same-step autoreset


def test_vector_views_agree_and_are_deterministic():
    from uavspoof_env.vector import UAVSpoofVecEnv

    acts = np.random.default_rng(1).uniform(-1, 1, (40, 9, 3))
    runs = []
    for _ in range(2):
        g = UAVSpoofVectorEnv(n_worlds=3, seed=7, r_effect=60.0)
        runs.append([g.reset(seed=7)[0]] + [g.step(a)[0] for a in acts])
    s = UAVSpoofVecEnv(n_worlds=3, seed=7, r_effect=60.0)
    sb3 = [s.reset()] + [s.step(a)[0] for a in acts]
    for a, b, c in zip(*runs, sb3):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    other = UAVSpoofVectorEnv(n_worlds=3, seed=8, r_effect=60.0)
    assert not np.array_equal(other.reset(seed=8)[0], runs[0][0])


def test_gym_vector_env_bad_actions():
    env = UAVSpoofVectorEnv(n_worlds=2, seed=0)
    env.reset(seed=0)
    k = env.batch.world.k.copy()
    with pytest.raises(ValueError, match=r"expected shape \(6, 3\)"):
        env.step(np.zeros((5, 3)))
    a = np.zeros((6, 3))
    a[4, 2] = np.nan
    with pytest.raises(ValueError, match=r"uav_1 \(world 1\)"):
        env.step(a)
    assert np.array_equal(env.batch.world.k, k)  # nothing advanced
