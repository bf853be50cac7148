"""Stable-Baselines3 ``VecEnv`` of the learning interface: one sub-environment per UAV of a
:class:`~uavspoof_env.learning.batch.LearningBatch` (parameter sharing), as
:class:`~uavspoof_env.views.sb3_vector.UAVSpoofVecEnv` is for the paper's interface.

Each ``step`` is one decision (``decision_interval`` control periods). A world whose episode ends
is reset in the same step; ``infos[i]["terminal_observation"]`` holds its last features and
``infos[i]["TimeLimit.truncated"]`` whether the step limit ended it. Every info carries ``cost``
(summed over the decision), ``cost_zone``, ``cost_estimation`` and ``control_periods``.

Requires ``stable-baselines3`` (the ``train`` extra); ``import uavspoof_env`` does not import this.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from uavspoof_env.config import ScenarioConfig
from uavspoof_env.learning.batch import BasePolicy, LearningBatch
from uavspoof_env.views.sb3_vector import SharedWorldVecEnv, step_infos


class LearningVecEnv(SharedWorldVecEnv):
    """``n_worlds`` missions under the learning interface. Arguments as for
    :class:`~uavspoof_env.learning.batch.LearningBatch`."""

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: str | ScenarioConfig = "paper",
        scenario_sampler: Callable[[np.random.Generator], ScenarioConfig] | None = None,
        seed: int | None = None,
        decision_interval: int = 5,
        reward: Any = None,
        base: BasePolicy | Callable[[LearningBatch], BasePolicy] | None = None,
        num_threads: int = 1,
        **overrides: Any,
    ):
        self.batch = b = LearningBatch(
            n_worlds, scenario, scenario_sampler, seed, decision_interval, reward, base, num_threads, **overrides
        )
        self.worlds = b.batch
        self._open(spaces.Box(*b.observation_bounds(), dtype=np.float32), b.action_dim)

    def _step(self, actions: np.ndarray):
        out = self.batch.step(actions)
        n = self.n_agents
        dones = np.repeat(out["terminated"] | out["truncated"], n)
        columns = {k: out[k] for k in ("cost", "cost_zone", "cost_estimation")}
        columns["control_periods"] = np.repeat(out["control_periods"], n)
        final = out["final_features"]
        final = None if final is None else final.reshape(-1, self.batch.obs_dim)
        infos = step_infos(columns, dones, final, np.repeat(out["truncated"], n))
        return out["features"], out["reward"].reshape(-1).astype(np.float32), dones, infos
