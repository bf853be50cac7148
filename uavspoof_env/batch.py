"""Stepping logic shared by the vector views (:mod:`uavspoof_env.vector` for Stable-Baselines3,
:mod:`uavspoof_env.gym_vector` for Gymnasium): one batched world, every UAV of every world a
sub-environment (parameter sharing), finished worlds reset in the same step.

Sub-environment ``k`` is UAV ``k % num_agents`` of world ``k // num_agents``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from uavspoof_env import actions as act
from uavspoof_env.config import ScenarioConfig, make_scenario
from uavspoof_env.world import World


class BatchedWorlds:
    """``n_worlds`` missions stepped together; ``scenario_sampler(rng) -> ScenarioConfig`` (optional)
    draws a new mission (paths, spoofer, ``rho``, step limit) for each world at every reset."""

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: str | ScenarioConfig = "paper",
        scenario_sampler: Callable[[np.random.Generator], ScenarioConfig] | None = None,
        seed: int | None = None,
        num_threads: int = 1,
        **overrides: Any,
    ):
        self.config = make_scenario(scenario, **overrides)
        self.world = World(self.config, num_envs=n_worlds, num_threads=num_threads)
        self.world.seed(seed)
        self.sampler = scenario_sampler
        self.n_worlds, self.n_agents = n_worlds, self.config.num_agents
        self.num_envs = n_worlds * self.n_agents
        self.agent_names = [f"uav_{i}" for i in range(self.n_agents)]
        self.action_dim = act.action_dim(self.config.coordination)
        self.obs_dim = self.world.obs_dim
        self.missions = [self.config] * n_worlds  # the mission each world flies

    def reset_worlds(self, ids: np.ndarray) -> None:
        if self.sampler is not None:
            for e in ids:
                self.missions[e] = self.sampler(self.world.rng)
                self.world.set_mission(self.missions[e], env_ids=[e])
        self.world.reset(ids)

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self.world.seed(seed)
        self.reset_worlds(np.arange(self.n_worlds))
        return self.observations()

    def observations(self) -> np.ndarray:
        """``(num_envs, obs_dim)`` float32 (a view onto the world's fresh buffer)."""
        return self.world.observations().reshape(self.num_envs, self.obs_dim)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray, dict[int, np.ndarray] | None]:
        """Step with ``(num_envs, action_dim)`` normalised actions. Returns the observations (of the
        fresh episode where a world was reset), the world's step outcome, which worlds ended, and
        the last observation of each sub-environment whose world ended, by sub-environment index
        (``None`` when no world ended)."""
        a = np.asarray(actions)
        if a.dtype.kind != "f":
            a = a.astype(float)
        if a.shape != (self.num_envs, self.action_dim):
            raise ValueError(f"actions: expected shape ({self.num_envs}, {self.action_dim}), got {a.shape}")
        a = a.reshape(self.n_worlds, self.n_agents, self.action_dim)
        act.validate(a, self.agent_names, self.action_dim)
        out = self.world.step(a)
        obs = self.observations()
        done = out["terminated"] | out["truncated"]
        if not done.any():
            return obs, out, done, None
        ended = np.flatnonzero(np.repeat(done, self.n_agents))
        final = dict(zip(ended.tolist(), obs[ended]))  # copies: the reset rewrites those rows
        self.reset_worlds(np.flatnonzero(done))
        return self.observations(), out, done, final
