"""Stable-Baselines3 ``VecEnv`` over one batched world: parameter sharing across UAVs.

Every UAV of every environment is one sub-environment, so ``num_envs = n_worlds * num_agents``
and one SB3 policy flies all of them. Episodes end per world; a finished world is reset in place
and ``infos[i]["terminal_observation"]`` carries the last observation, SB3's convention.

Requires ``stable-baselines3`` (the ``train`` extra); ``import uavspoof_env`` does not import this.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from uavspoof_env import actions as act
from uavspoof_env.config import ScenarioConfig, make_scenario
from uavspoof_env.observation import obs_dim
from uavspoof_env.world import World


class UAVSpoofVecEnv(VecEnv):
    """``n_worlds`` missions stepped together; ``scenario_sampler(rng) -> ScenarioConfig`` (optional)
    draws a new mission (paths, spoofer, ``rho``, step limit) for each world at every reset."""

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: str | ScenarioConfig = "paper",
        scenario_sampler: Callable[[np.random.Generator], ScenarioConfig] | None = None,
        seed: int | None = None,
        **overrides: Any,
    ):
        self.config = make_scenario(scenario, **overrides)
        self.world = World(self.config, num_envs=n_worlds)
        self.world.seed(seed)
        self.sampler = scenario_sampler
        self.n_worlds, self.n_agents = n_worlds, self.config.num_agents
        self.agent_names = [f"uav_{i}" for i in range(self.n_agents)]
        dim = act.action_dim(self.config.coordination)
        super().__init__(
            n_worlds * self.n_agents,
            spaces.Box(-np.inf, np.inf, (obs_dim(self.n_agents),), np.float32),
            spaces.Box(-1.0, 1.0, (dim,), np.float32),
        )
        self.missions = [self.config] * n_worlds  # the mission each world flies
        self._actions: np.ndarray | None = None

    def seed(self, seed: int | None = None):
        self.world.seed(seed)
        return [seed] * self.num_envs

    def _reset_worlds(self, ids: np.ndarray) -> None:
        if self.sampler is not None:
            for e in ids:
                self.missions[e] = self.sampler(self.world.rng)
                self.world.set_mission(self.missions[e], env_ids=[e])
        self.world.reset(ids)

    def reset(self) -> np.ndarray:
        if self._seeds[0] is not None:
            self.world.seed(self._seeds[0])
        self._reset_seeds()
        self._reset_worlds(np.arange(self.n_worlds))
        return self.world.observations().reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float).reshape(self.n_worlds, self.n_agents, -1)

    def step_wait(self):
        a = self._actions
        act.validate(a, self.agent_names, self.action_space.shape[0])
        u, z = act.to_physical(a, self.world)
        out = self.world.step(u, z)
        obs = self.world.observations().reshape(self.num_envs, -1)
        rewards = out["reward"].reshape(-1).astype(np.float32)
        done_w = out["terminated"] | out["truncated"]
        dones = np.repeat(done_w, self.n_agents)
        infos = [{"cost": c} for c in out["cost"].reshape(-1).tolist()]
        if done_w.any():
            ids = np.flatnonzero(done_w)
            trunc = np.repeat(out["truncated"], self.n_agents)
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(trunc[i])
            self._reset_worlds(ids)
            fresh = self.world.observations().reshape(self.num_envs, -1)
            obs[dones] = fresh[dones]
        return obs, rewards, dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(self, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))
