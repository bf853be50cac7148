"""Gymnasium ``VectorEnv`` over one batched world: parameter sharing across UAVs.

Sub-environment ``k`` is UAV ``k % num_agents`` of world ``k // num_agents``; ``num_envs =
n_worlds * num_agents``. Autoreset is ``SAME_STEP``: when a world's episode ends, its UAVs'
observations are already those of the next episode and ``infos["final_obs"]`` (an object array,
masked by ``infos["_final_obs"]``) holds the last ones, Gymnasium's convention. Infos are arrays
over the sub-environments: ``cost``, ``cost_zone``, ``cost_estimation``, ``tracking_error``
(each with its ``_key`` mask). Needs only gymnasium and numpy.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

try:  # gymnasium >= 1.1 names the autoreset modes
    from gymnasium.vector import AutoresetMode

    SAME_STEP: Any = AutoresetMode.SAME_STEP
except ImportError:  # pragma: no cover
    SAME_STEP = "SameStep"

from uavspoof_env.batch import BatchedWorlds
from uavspoof_env.config import ScenarioConfig

INFO_KEYS = ("cost", "cost_zone", "cost_estimation", "tracking_error")


class UAVSpoofVectorEnv(VectorEnv):
    """``n_worlds`` missions stepped together as ``n_worlds * num_agents`` sub-environments.

    Arguments as :class:`uavspoof_env.batch.BatchedWorlds`: ``n_worlds``, ``scenario``, an optional
    ``scenario_sampler(rng) -> ScenarioConfig`` drawing a new mission per world at each reset,
    ``seed``, and any :class:`ScenarioConfig` field by keyword.
    """

    metadata = {"autoreset_mode": SAME_STEP}

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: str | ScenarioConfig = "paper",
        scenario_sampler: Callable[[np.random.Generator], ScenarioConfig] | None = None,
        seed: int | None = None,
        num_threads: int = 1,
        **overrides: Any,
    ):
        self.batch = b = BatchedWorlds(n_worlds, scenario, scenario_sampler, seed, num_threads, **overrides)
        self.num_envs = b.num_envs
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (b.obs_dim,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (b.action_dim,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._all = np.ones(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        return self.batch.reset(seed), {}

    def step(self, actions):
        b = self.batch
        obs, out, done_w, final = b.step(actions)
        infos: dict[str, Any] = {}
        for key in INFO_KEYS:
            infos[key], infos["_" + key] = out[key].reshape(-1), self._all
        if final is not None:
            done = np.repeat(done_w, b.n_agents)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = final[i]
            infos["final_obs"], infos["_final_obs"] = final_obs, done
        terminated = np.repeat(out["terminated"], b.n_agents)
        truncated = np.repeat(out["truncated"], b.n_agents)
        return obs, out["reward"].reshape(-1), terminated, truncated, infos

    def close_extras(self, **kwargs):
        pass
