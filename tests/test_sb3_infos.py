"""The SB3 views' infos (:class:`uavspoof_env.views.sb3_vector.StepInfos`): a list of dicts built at
its first read, holding every key a consumer reads, the same values as the Gymnasium VectorEnv's
infos, and working under SB3's own wrappers."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv  # noqa: E402
from uavspoof_env.views.sb3_vector import StepInfos, UAVSpoofVecEnv  # noqa: E402


def test_step_infos_is_a_list_of_dicts_built_once_at_the_first_read():
    calls = []

    def build():
        calls.append(1)
        return [{"cost": float(i)} for i in range(4)]

    infos = StepInfos(4, build)
    assert len(infos) == 4 and not calls  # the length is known without building
    assert infos[1] == {"cost": 1.0} and len(calls) == 1
    infos[2]["terminal_observation"] = "x"  # a wrapper's write stays
    assert [i["cost"] for i in infos] == [0.0, 1.0, 2.0, 3.0] and infos[2]["terminal_observation"] == "x"
    assert infos[-1] == {"cost": 3.0} and infos[1:3] == [{"cost": 1.0}, {"cost": 2.0, "terminal_observation": "x"}]
    assert infos == list(infos) and list(infos[:]) == list(infos)
    infos[0] = {"cost": 9.0}
    assert infos[0]["cost"] == 9.0 and len(calls) == 1
    with pytest.raises(IndexError):
        infos[4]


def test_every_info_holds_its_keys_and_the_gymnasium_view_s_values():
    """Over episodes cut at 7 steps: every info's ``cost`` is the Gymnasium VectorEnv's (same seed,
    same actions, same-step autoreset), and each finished sub-environment carries
    ``terminal_observation`` (the Gymnasium view's ``final_obs``) and ``TimeLimit.truncated``."""
    sb3 = UAVSpoofVecEnv(n_worlds=2, seed=3, max_steps=7)
    gym = UAVSpoofVectorEnv(n_worlds=2, seed=3, max_steps=7, autoreset_mode="same_step")
    sb3.seed(3)
    obs_s = sb3.reset()
    obs_g, _ = gym.reset(seed=3)
    assert np.array_equal(obs_s, obs_g)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(15):
        a = rng.uniform(-1, 1, (sb3.num_envs, 3)).astype(np.float32)
        sb3.step_async(a)
        obs_s, rew_s, done_s, infos = sb3.step_wait()
        obs_g, rew_g, term_g, trunc_g, infos_g = gym.step(a)
        assert isinstance(infos, StepInfos) and len(infos) == sb3.num_envs
        assert np.array_equal(obs_s, obs_g) and np.array_equal(rew_s, rew_g.astype(np.float32))
        assert np.array_equal(done_s, term_g | trunc_g)
        assert [info["cost"] for info in infos] == infos_g["cost"].tolist()
        assert all(type(info["cost"]) is float for info in infos)
        for i, info in enumerate(infos):
            if done_s[i]:
                ended += 1
                assert np.array_equal(info["terminal_observation"], infos_g["final_obs"][i])
                assert info["TimeLimit.truncated"] is bool(trunc_g[i]) is True
            else:
                assert set(info) == {"cost"}
    assert ended == 2 * sb3.num_envs  # both cut episodes, every UAV


def test_sb3_wrappers_read_and_write_the_infos():
    """VecMonitor adds ``episode`` to a finished sub-environment's info; VecNormalize normalises its
    ``terminal_observation`` in place."""
    env = VecNormalize(VecMonitor(UAVSpoofVecEnv(n_worlds=1, seed=0, max_steps=4)), norm_reward=False)
    env.reset()
    for _ in range(4):
        env.step_async(np.zeros((3, 3), dtype=np.float32))
        _, _, dones, infos = env.step_wait()
    assert dones.all()
    for info in infos:
        assert info["episode"]["l"] == 4 and "cost" in info
        assert info["terminal_observation"].shape == env.observation_space.shape


def test_the_learning_view_s_infos_keep_their_keys_and_types():
    from uavspoof_env.learning.sb3_vector import LearningVecEnv

    env = LearningVecEnv(n_worlds=2, seed=1, max_steps=12, decision_interval=5)
    env.reset()
    for _ in range(3):
        env.step_async(np.zeros((env.num_envs, env.action_space.shape[0]), dtype=np.float32))
        _, _, dones, infos = env.step_wait()
        for i, info in enumerate(infos):
            assert {"cost", "cost_zone", "cost_estimation", "control_periods"} <= set(info)
            assert type(info["control_periods"]) is int and type(info["cost"]) is float
            assert ("terminal_observation" in info) == bool(dones[i])
    assert dones.all()
