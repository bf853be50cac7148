"""Full-episode determinism (parallel_seed_test compares one step only)."""

import numpy as np

from uavspoof_env import uav_spoof_v0


def _rollout(seed, action_seed=123, steps=400, **kw):
    env = uav_spoof_v0.parallel_env(**kw)
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    trace = [obs]
    for _ in range(steps):
        acts = {a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        trace.append((obs, rew, infos))
        if not env.agents:
            break
    return trace


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        if len(a) != len(b):
            return False
        return all(_same(x, y) for x, y in zip(a, b))
    return np.array_equal(np.asarray(a), np.asarray(b))


def test_same_seed_same_episode():
    # the attacked UAV is inside the zone by step ~1200 with PD flight; random actions exercise
    # the spoofer through r_effect large enough to cover the start
    kw = dict(attacker=(200.0, 20.0), r_effect=40.0)
    assert _same(_rollout(7, **kw), _rollout(7, **kw))


def test_other_seed_other_episode():
    a, b = _rollout(7), _rollout(8)
    assert not _same(a, b)


def test_reset_without_seed_continues_the_stream():
    env = uav_spoof_v0.parallel_env()
    o1, _ = env.reset(seed=3)
    o2, _ = env.reset()
    assert not np.array_equal(o1["uav_0"], o2["uav_0"])
    o3, _ = env.reset(seed=3)
    assert np.array_equal(o1["uav_0"], o3["uav_0"])
