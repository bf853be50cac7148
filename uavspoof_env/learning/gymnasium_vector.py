"""Gymnasium ``VectorEnv`` of the learning interface: one sub-environment per UAV of a
:class:`~uavspoof_env.learning.batch.LearningBatch` (parameter sharing), as
:class:`~uavspoof_env.views.gymnasium_vector.UAVSpoofVectorEnv` is for the paper's interface.

Each ``step`` is one decision. Autoreset is same-step (``metadata["autoreset_mode"]`` is
``SAME_STEP``): a world whose episode ends is reset at the end of the decision, the step returns
the new episode's features, and ``infos["final_obs"]`` (masked by ``infos["_final_obs"]``) holds the
last ones. ``infos`` carries ``cost``, ``cost_zone``, ``cost_estimation`` and ``control_periods``,
each with its ``_`` mask, as Gymnasium's vector infos do.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from uavspoof_env.config import ScenarioConfig
from uavspoof_env.config.validation import check_options
from uavspoof_env.learning.batch import LearningBatch
from uavspoof_env.views.gymnasium_vector import AutoresetMode

INFO_KEYS = ("cost", "cost_zone", "cost_estimation")


class LearningVectorEnv(VectorEnv):
    """``n_worlds`` missions under the learning interface, ``n_worlds * num_agents`` sub-environments.
    Arguments as for :class:`~uavspoof_env.learning.batch.LearningBatch`."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: str | ScenarioConfig = "paper",
        scenario_sampler: Callable[[np.random.Generator], ScenarioConfig] | None = None,
        seed: int | None = None,
        decision_interval: int = 5,
        reward: Any = None,
        base: Any = None,
        num_threads: int = 1,
        **overrides: Any,
    ):
        self.batch = b = LearningBatch(
            n_worlds, scenario, scenario_sampler, seed, decision_interval, reward, base, num_threads, **overrides
        )
        self.num_envs = b.num_envs
        self.single_observation_space = spaces.Box(*b.observation_bounds(), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (b.action_dim,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_options(options)
        return self.batch.reset(seed), {}

    def step(self, actions):
        out = self.batch.step(actions)  # checked by agent and world before any state changes
        n = self.batch.n_agents
        done = np.repeat(out["terminated"] | out["truncated"], n)
        infos: dict[str, Any] = {}
        for key in INFO_KEYS:
            infos[key], infos["_" + key] = out[key].reshape(-1), np.ones(self.num_envs, dtype=bool)
        infos["control_periods"] = np.repeat(out["control_periods"], n)
        infos["_control_periods"] = np.ones(self.num_envs, dtype=bool)
        if out["final_features"] is not None:
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i, last in zip(np.flatnonzero(done), out["final_features"].reshape(-1, self.batch.obs_dim)):
                final_obs[i] = last
            infos["final_obs"], infos["_final_obs"] = final_obs, done
        terminated = np.repeat(out["terminated"], n)
        truncated = np.repeat(out["truncated"], n)
        return out["features"], out["reward"].reshape(-1), terminated, truncated, infos

    def close_extras(self, **kwargs):
        if hasattr(self, "batch"):
            self.batch.close()
