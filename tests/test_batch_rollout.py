"""A suite flown as batched worlds gives, record for record, the episodes flown one at a time."""

from pathlib import Path

import numpy as np
import pytest

from uavspoof_env import uav_spoof_v0
from uavspoof_env.agents.evaluate import _make, batches, suite_missions
from uavspoof_env.harness.batch_rollout import fly_batch, mission_groups
from uavspoof_env.harness.rollout import run_episode
from uavspoof_env.policy import Policy
from uavspoof_env.sim.batch import scenario_config

ROOT = Path(__file__).resolve().parent.parent
SPOOFERS = [{"attacker": (250.0, 420.0), "r_effect": 25.0, "start_time": 5.0}]
# a mixed suite: the paper's mission at two radii, random teams of 3 and 5 (one ramping), the hard
# tier's always-ramped teams of 5 and 6, and the paper's mission with a second, later spoofer
MISSIONS = (
    suite_missions("heldout", 4)[:3]
    + suite_missions("hard", 2)
    + [{"scenario": "paper", "overrides": {"r_effect": 30.0, "spoofers": SPOOFERS}, "seed": 7}]
)


class Hover(Policy):
    """A user's policy that only implements ``act_array`` (flown one world at a time)."""

    name = "hover"

    def act_array(self, obs):
        return np.zeros((len(obs), 3))


def _one_at_a_time(policy, missions):
    out = []
    for m in missions:
        env = uav_spoof_v0.parallel_env(scenario=m["scenario"], **m["overrides"])
        out.append(run_episode(env, _make(policy, env), m["seed"]))
    return out


def _comparable(rec: dict) -> dict:
    rec = dict(rec)
    rec.pop("wall_s")
    stats = {k: v for k, v in rec.pop("policy_stats", {}).items() if "_ms" not in k}  # solve times aside
    return rec | {"policy_stats": stats}


LEARNED = {  # a run folder and the library that loads it
    "reference/learning/ppo/seed_0": "stable_baselines3",  # SB3 PPO, end to end
    "reference/learning/ppo_paired/seed_100": "stable_baselines3",  # SB3 PPO over bilevel
    "reference/learning/mappo_residual/seed_0": "benchmarl",  # BenchMARL MAPPO over bilevel
    "reference/learning_rllib/rllib_ppo/seed_0": "ray",  # RLlib PPO, end to end
}


@pytest.mark.parametrize("policy", ["pd_only", "pd_detect", "bilevel", *(str(ROOT / p) for p in LEARNED)])
def test_batched_records_equal_one_at_a_time(policy):
    if "/" in policy:
        pytest.importorskip(LEARNED[Path(policy).relative_to(ROOT).as_posix()])
    missions = MISSIONS if policy in ("bilevel", "pd_detect") else MISSIONS[:4] + MISSIONS[5:]
    configs = [scenario_config(m["scenario"], m["overrides"]) for m in missions]
    assert len(mission_groups(configs)) >= 3  # several batched worlds: teams of 3, 5 (and 6), two zone slots
    batched = fly_batch(configs, [m["seed"] for m in missions], lambda env: _make(policy, env))
    single = _one_at_a_time(policy, missions)
    for m, a, b in zip(missions, single, batched):
        assert _comparable(a) == _comparable(b), m
    assert any(rec["attacked"] for rec in single)  # a spoofer was met


def test_a_policy_of_one_world_at_a_time_is_flown_per_world():
    missions = MISSIONS[:3]
    configs = [scenario_config(m["scenario"], m["overrides"]) for m in missions]
    batched = fly_batch(configs, [m["seed"] for m in missions], Hover)
    for m, b in zip(missions, batched):
        env = uav_spoof_v0.parallel_env(scenario=m["scenario"], **m["overrides"])
        assert _comparable(run_episode(env, Hover(env), m["seed"])) == _comparable(b)


def test_a_non_finite_action_names_the_world_agent_and_field():
    class Broken(Hover):
        def act_array(self, obs):
            out = np.zeros((len(obs), 3))
            out[1, 2] = np.nan
            return out

    config = scenario_config("paper", {})
    with pytest.raises(ValueError, match=r"world 0, uav_1, action\[2\] = nan"):
        fly_batch([config], [0], Broken)


def test_batches_follow_the_compiled_groups_and_feed_every_worker():
    missions = suite_missions("heldout", 12)
    cut = batches(missions, list(range(12)), workers=2, most=64)
    assert sorted(i for b in cut for i in b) == list(range(12))
    configs = [scenario_config(m["scenario"], m["overrides"]) for m in missions]
    key = {i: g for g, group in enumerate(mission_groups(configs)) for i in group}
    assert all(len({key[i] for i in b}) == 1 for b in cut)  # one world compiles for each batch
    assert all(len(b) <= 64 for b in batches(suite_missions("paper", 200), list(range(200)), workers=2, most=64))
