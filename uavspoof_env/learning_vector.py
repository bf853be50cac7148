"""Stable-Baselines3 ``VecEnv`` of the learning interface: one sub-environment per UAV of a
:class:`~uavspoof_env.learning_batch.LearningBatch` (parameter sharing), as
:class:`~uavspoof_env.vector.UAVSpoofVecEnv` is for the paper's interface.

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
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from uavspoof_env.config import ScenarioConfig
from uavspoof_env.learning_batch import BasePolicy, LearningBatch


class LearningVecEnv(VecEnv):
    """``n_worlds`` missions under the learning interface. Arguments as for
    :class:`~uavspoof_env.learning_batch.LearningBatch`."""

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
        self.config, self.world = b.config, b.world
        self.n_worlds, self.n_agents = b.n_worlds, b.n_agents
        self.render_mode = None
        obs_space = spaces.Box(*b.observation_bounds(), dtype=np.float32)
        super().__init__(b.num_envs, obs_space, spaces.Box(-1.0, 1.0, (b.action_dim,), np.float32))
        self._actions: np.ndarray | None = None

    @property
    def missions(self) -> list[ScenarioConfig]:
        return self.batch.missions

    def seed(self, seed: int | None = None):
        self.world.seed(seed)
        return [seed] * self.num_envs

    def reset(self) -> np.ndarray:
        obs = self.batch.reset(self._seeds[0])
        self._reset_seeds()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        from uavspoof_env import actions as act

        b = self.batch
        b.batch.check_started()
        a = act.as_array(actions, b.agent_names, b.action_dim, (b.num_envs, b.action_dim))
        self._actions = np.array(a, dtype=float)  # own a checked copy: the caller's buffer may change

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait(): no actions to step with; call step_async(actions) first")
        out = self.batch.step(self._actions)
        self._actions = None
        n = self.n_agents
        dones = np.repeat(out["terminated"] | out["truncated"], n)
        periods = np.repeat(out["control_periods"], n).tolist()
        infos = [
            {"cost": c, "cost_zone": z, "cost_estimation": e, "control_periods": p}
            for c, z, e, p in zip(
                out["cost"].reshape(-1).tolist(),
                out["cost_zone"].reshape(-1).tolist(),
                out["cost_estimation"].reshape(-1).tolist(),
                periods,
            )
        ]
        if out["final_features"] is not None:
            trunc = np.repeat(out["truncated"], n)
            for i, last in zip(np.flatnonzero(dones).tolist(), out["final_features"].reshape(-1, self.batch.obs_dim)):
                infos[i]["terminal_observation"] = last
                infos[i]["TimeLimit.truncated"] = bool(trunc[i])
        return out["features"], out["reward"].reshape(-1).astype(np.float32), dones, infos

    def close(self) -> None:
        self.batch.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(self, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))
