"""Batched evaluation flies exactly the episodes of one-at-a-time evaluation."""

import numpy as np
import pytest

from uavspoof_env import baselines, uav_spoof_v0
from uavspoof_env.harness.batch_rollout import fly_batch
from uavspoof_env.harness.rollout import run_episode
from uavspoof_env.sim.world import World


@pytest.mark.parametrize("policy", ["pd_only", "pd_detect"])
def test_batched_episodes_equal_one_at_a_time(policy):
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=30.0)
    pol = baselines.make_policy(policy, env)
    single = [run_episode(env, pol, seed) for seed in (0, 3)]
    batched = fly_batch([env.config] * 2, [0, 3], lambda e: baselines.make_policy(policy, e))
    for a, b in zip(single, batched):
        a.pop("wall_s"), b.pop("wall_s")
        assert a == b
    assert any(rec["attacked"] for rec in single)  # the spoofer was met


def test_one_generator_per_world_is_the_one_env_stream():
    cfg = uav_spoof_v0.parallel_env().config
    batched = World(cfg, n_worlds=3)
    batched.seed([5, 6, 7])
    batched.reset()
    acts = np.random.default_rng(0).uniform(-1, 1, (40, 3, 3, 3))
    alone = []
    for e, seed in enumerate((5, 6, 7)):
        w = World(cfg, n_worlds=1)
        w.seed(seed)
        w.reset()
        for k in range(40):
            w.step(acts[k, e : e + 1])
        alone.append(w.x[0])
    for k in range(40):
        batched.step(acts[k])
    np.testing.assert_array_equal(batched.x, np.stack(alone))
    with pytest.raises(ValueError, match="one seed per world"):
        batched.seed([1, 2])
