"""Gymnasium's vector wrappers over the native vector envs, on whichever gymnasium is installed
(CI runs 1.4 and Ray's pin 1.2.2): each wrapper is accepted and computes the right numbers."""

import inspect

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers import vector as wrappers

from uavspoof_env.sim.observation import layout
from uavspoof_env.views.gymnasium_vector import CentralizedVectorEnv, UAVSpoofVectorEnv

T = layout(3)["time"].start
MAX_STEPS = 4
NEXT, SAME = AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP


def wrapper(name: str):
    cls = getattr(wrappers, name, None)
    if cls is None:
        pytest.skip(f"gymnasium {gym.__version__} has no vector.{name}")
    return cls


def _env(mode=NEXT, **kw):
    return UAVSpoofVectorEnv(n_worlds=2, seed=0, max_steps=MAX_STEPS, autoreset_mode=mode, **kw)


def _actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 6, 3))


def _same_step_statistics_supported() -> bool:
    # gymnasium 1.2.2's vector RecordEpisodeStatistics ignores the mode and counts every same-step
    # episode after the first one step short (fixed upstream in Gymnasium PR 1624)
    return "SAME_STEP" in inspect.getsource(wrappers.RecordEpisodeStatistics.step)


@pytest.mark.parametrize("mode", [NEXT, SAME])
def test_record_episode_statistics_counts_full_episodes(mode):
    if mode is SAME and not _same_step_statistics_supported():
        pytest.skip(f"gymnasium {gym.__version__}'s RecordEpisodeStatistics ignores same-step autoreset")
    env = wrapper("RecordEpisodeStatistics")(_env(mode))
    env.reset(seed=0)
    episodes, returns, running = 4, [], np.zeros(6)
    steps = episodes * (MAX_STEPS + (mode is NEXT))  # next step: one reset step after each episode
    for a in _actions(steps):
        obs, rew, term, trunc, info = env.step(a)
        running += rew  # 0 on a reset step
        if "episode" in info:
            assert trunc.all() and info["_episode"].all()
            np.testing.assert_array_equal(info["episode"]["l"], MAX_STEPS)
            np.testing.assert_allclose(info["episode"]["r"], running)
            returns.append(running.copy())
            running[:] = 0
    assert len(returns) == episodes and env.episode_count == episodes * 6
    assert list(env.length_queue) == [MAX_STEPS] * (episodes * 6)


def test_record_episode_statistics_with_worlds_ending_apart():
    """Episode lengths per sub-env when worlds end at different steps (next-step resets of some
    worlds while the others step): each recorded length is its mission's step limit."""
    from uavspoof_env import make_scenario

    def sampler(rng):
        return make_scenario("paper", max_steps=int(rng.integers(2, 6)))

    env = wrapper("RecordEpisodeStatistics")(UAVSpoofVectorEnv(n_worlds=3, seed=0, scenario_sampler=sampler))
    env.reset(seed=1)
    b = env.unwrapped.batch
    seen = 0
    for a in np.random.default_rng(2).uniform(-1, 1, (40, 9, 3)):
        limits = np.repeat([m.max_steps for m in b.missions], 3)  # before the step: a reset draws new ones
        obs, rew, term, trunc, info = env.step(a)
        if "episode" in info:
            done = info["_episode"]
            np.testing.assert_array_equal(info["episode"]["l"][done], limits[done])
            seen += done.sum()
    assert seen >= 3 * 9


def test_normalize_observation_running_mean():
    """The running mean is the mean of every observation the env gave (reset observations
    included), and the normalised observation is ``(obs - mean) / sqrt(var + eps)``."""
    norm = wrapper("NormalizeObservation")
    env, twin = norm(_env()), _env()
    seen = [env.reset(seed=0)[0]]
    raw = [twin.reset(seed=0)[0]]
    for a in _actions(2 * MAX_STEPS + 2):
        seen.append(env.step(a)[0])
        raw.append(twin.step(a)[0])
    raw = np.concatenate(raw).astype(np.float64)
    rms, n, c0 = env.obs_rms, len(raw), 1e-4  # c0: the prior count (mean 0, var 1) it starts from
    assert rms.count == pytest.approx(n + c0)
    m, v = raw.mean(axis=0), raw.var(axis=0)
    np.testing.assert_allclose(rms.mean, n * m / (n + c0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(rms.var, (c0 + n * v + m**2 * c0 * n / (n + c0)) / (n + c0), rtol=1e-3, atol=1e-6)
    assert np.abs(rms.mean).max() > 1.0  # it moved from its initial zeros
    last = raw[-6:]
    np.testing.assert_allclose(seen[-1], (last - rms.mean) / np.sqrt(rms.var + env.epsilon), rtol=1e-4, atol=1e-4)


def test_normalize_observation_refuses_same_step():
    with pytest.raises((AssertionError, ValueError)):  # 1.2.2 asserts, 1.4 raises ValueError
        wrapper("NormalizeObservation")(_env(SAME))


@pytest.mark.parametrize("mode", [NEXT, SAME])
@pytest.mark.parametrize("name", ["TransformObservation", "DtypeObservation", "FlattenObservation"])
def test_observation_transforms(name, mode):
    """Observations, and with same-step autoreset the final observations, are transformed; after
    the autoreset the observations are reset ones (time 0)."""
    cls = wrapper(name)
    if mode is SAME:
        try:
            cls(_env(mode), *(() if name == "FlattenObservation" else (np.float64,)))
        except (AssertionError, ValueError) as err:  # gymnasium 1.4 takes these on next-step envs only
            pytest.skip(f"gymnasium {gym.__version__}'s {name} refuses same-step autoreset: {err}")
    if name == "TransformObservation":
        env, f = cls(_env(mode), lambda o: 2.0 * o), (lambda o: 2.0 * o)
    elif name == "DtypeObservation":
        env, f = cls(_env(mode), np.float64), (lambda o: o.astype(np.float64))
    else:
        env, f = cls(_env(mode)), (lambda o: o)
    twin = _env(mode)
    np.testing.assert_array_equal(env.reset(seed=0)[0], f(twin.reset(seed=0)[0]))
    for a in _actions(MAX_STEPS + (mode is NEXT)):  # up to the step that returns the reset observations
        obs, _, _, trunc, info = env.step(a)
        raw, _, _, _, raw_info = twin.step(a)
        np.testing.assert_array_equal(obs, f(raw))
        assert obs.dtype == env.observation_space.dtype
        if "final_obs" in info:
            for got, want in zip(info["final_obs"], raw_info["final_obs"]):
                np.testing.assert_array_equal(got, f(want))
                assert got.dtype == env.single_observation_space.dtype
    assert np.all(raw[:, T] == 0.0)  # the reset observations, transformed above


def test_normalize_reward():
    norm = wrapper("NormalizeReward")
    env, twin = norm(_env(), gamma=0.9), _env()
    env.reset(seed=0)
    twin.reset(seed=0)
    scaled = False
    for a in _actions(2 * (MAX_STEPS + 1)):
        rew = env.step(a)[1]
        raw = twin.step(a)[1]
        np.testing.assert_allclose(rew, raw / np.sqrt(env.return_rms.var + env.epsilon), rtol=1e-6)
        scaled |= bool(np.any(rew != raw))
    assert scaled and env.return_rms.var != 1.0  # its statistics moved from the initial variance


def test_action_wrappers():
    """ClipAction clips to the box, RescaleAction maps ``[0, 1]`` onto it: each steps the world as
    the equivalent raw action does."""
    clip, rescale = wrapper("ClipAction"), wrapper("RescaleAction")
    pairs = [
        (clip(_env()), lambda a: 5.0 * a, lambda a: np.clip(5.0 * a, -1, 1)),
        (rescale(_env(), np.float32(0.0), np.float32(1.0)), lambda a: (a + 1) / 2, lambda a: a),
    ]
    for env, given, raw in pairs:
        twin = _env()
        env.reset(seed=0)
        twin.reset(seed=0)
        for a in _actions(3):
            got, want = env.step(given(a))[0], twin.step(raw(a))[0]
            np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)


def test_dict_info_to_list():
    env = wrapper("DictInfoToList")(_env(SAME))
    env.reset(seed=0)
    for a in _actions(MAX_STEPS):
        *_, infos = env.step(a)
    assert isinstance(infos, list) and len(infos) == 6
    assert set(infos[0]) >= {"cost", "final_obs"} and infos[0]["final_obs"].shape == (42,)


def test_wrapper_stack_on_make_vec():
    """The stack a Gymnasium user builds, over the id's vector entry point."""
    env = gym.make_vec("UAVSpoof-Centralized-v0", num_envs=3, vectorization_mode="vector_entry_point", max_steps=MAX_STEPS)
    assert isinstance(env.unwrapped, CentralizedVectorEnv)
    env = wrapper("ClipAction")(env)
    env = wrapper("NormalizeObservation")(env)
    env = wrapper("NormalizeReward")(env)
    env = wrapper("RecordEpisodeStatistics")(env)
    env.reset(seed=0)
    for a in np.random.default_rng(0).uniform(-2, 2, (3 * (MAX_STEPS + 1), 3, 9)):
        obs, rew, term, trunc, info = env.step(a)
        assert np.isfinite(obs).all() and np.isfinite(rew).all()
    assert list(env.length_queue) == [MAX_STEPS] * 9
