"""Stepping logic shared by the vector views (:mod:`uavspoof_env.views.sb3_vector` for Stable-Baselines3,
:mod:`uavspoof_env.views.gymnasium_vector` for Gymnasium): one batched world whose missions end and restart
world by world.

Autoreset, per world (all UAVs of a world end together):

- same step (default; SB3's convention): a world that ends is reset inside the step that ended it,
  the step returns the new episode's observations and the last ones separately;
- next step (``next_step=True``; Gymnasium's default): the step that ends a world returns its last
  observations; the next step resets it instead of stepping it (its actions are ignored, its
  reward, costs and end flags are 0) and returns the reset observations.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from uavspoof_env.config import ScenarioConfig, check_n_worlds, make_scenario
from uavspoof_env.sim import actions as act
from uavspoof_env.sim import kernel
from uavspoof_env.sim.world import World


def scenario_config(scenario: str | ScenarioConfig, overrides: dict[str, Any]) -> ScenarioConfig:
    """:func:`make_scenario`, with ``max_cycles`` accepted as PettingZoo's name for ``max_steps``
    (as the PettingZoo env does)."""
    if "max_cycles" in overrides:
        if "max_steps" in overrides:
            raise ValueError("max_cycles: give max_cycles or max_steps, not both")
        overrides = {**overrides, "max_steps": overrides["max_cycles"]}
        del overrides["max_cycles"]
    return make_scenario(scenario, **overrides)


class BatchedWorlds:
    """``n_worlds`` missions stepped together; ``scenario_sampler(rng) -> ScenarioConfig`` (optional)
    draws a new mission (paths, spoofer, ``rho``, step limit) for each world at every reset.
    ``next_step`` selects next-step autoreset (module docstring)."""

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: str | ScenarioConfig = "paper",
        scenario_sampler: Callable[[np.random.Generator], ScenarioConfig] | None = None,
        seed: int | None = None,
        num_threads: int = 1,
        *,
        next_step: bool = False,
        **overrides: Any,
    ):
        self.config = scenario_config(scenario, overrides)
        n_worlds = check_n_worlds(n_worlds, self.config.num_agents)  # an int, a bound on memory
        self.world = World(self.config, n_worlds=n_worlds, num_threads=num_threads)
        self.world.seed(seed)
        self.sampler = scenario_sampler
        self.n_worlds, self.n_agents = n_worlds, self.config.num_agents
        self.num_envs = n_worlds * self.n_agents
        self.agent_names = [f"uav_{i}" for i in range(self.n_agents)]
        self.action_dim = act.action_dim(self.config.coordination)
        self.obs_dim = self.world.obs_dim
        self.missions = [self.config] * n_worlds  # the mission each world flies
        self.next_step = bool(next_step)
        # no episode until reset (the state is all zeros: UAVs at the origin, P = 0): step count -1.
        # Kept in the world's own state, so a restored world state (a checkpoint) counts as started.
        self.world.k[:] = -1
        self._restart: np.ndarray | None = None  # next step: worlds that ended, reset at the next step

    def reset_worlds(self, ids: np.ndarray) -> None:
        if self.sampler is not None:
            for e in ids:
                mission = self.sampler(self.world.rng)
                if not isinstance(mission, ScenarioConfig):
                    raise TypeError(f"scenario_sampler: must return a ScenarioConfig, returned {type(mission).__name__}")
                self.world.set_mission(mission, env_ids=[e])  # refuses settings it would not fly
                self.missions[e] = mission
        self.world.reset(ids)

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self.world.seed(seed)
        self.reset_worlds(np.arange(self.n_worlds))
        self._restart = None
        return self.observations()

    def observations(self) -> np.ndarray:
        """``(num_envs, obs_dim)`` float32 (a view onto the world's fresh buffer)."""
        return self.world.observations().reshape(self.num_envs, self.obs_dim)

    def check_started(self) -> None:
        if self.world.k[0] < 0:  # every world is reset at the first reset()
            raise RuntimeError("step() called before reset(); call reset() first")

    def step(
        self, actions: Any, shape: tuple[int, ...] | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray, np.ndarray | None]:
        """Step with normalised actions of ``shape`` (default ``(num_envs, action_dim)``, one row
        per UAV; any shape with the same rows in world-major order). Returns the observations
        ``(num_envs, obs_dim)``, the world's step outcome (``(n_worlds, n_agents)`` arrays and the
        ``(n_worlds,)`` flags ``terminated``, ``truncated``; with next-step autoreset also
        ``autoreset``, the worlds this step reset, when there are any), which worlds ended, and
        with same-step autoreset the last observations of those worlds ``(n_ended, n_agents,
        obs_dim)`` (a copy; ``None`` when none ended)."""
        self.check_started()
        # real, finite numbers of the shape, else an error naming agent and world: before any state changes
        return self.step_array(
            act.as_array(actions, self.agent_names, self.action_dim, shape or (self.num_envs, self.action_dim))
        )

    def step_array(self, actions: np.ndarray):
        """:meth:`step` for actions already checked by :func:`uavspoof_env.sim.actions.as_array` (float,
        finite, one row per UAV in world-major order): the views that check earlier call this."""
        a = actions.reshape(self.n_worlds, self.n_agents, self.action_dim)
        restart, self._restart = self._restart, None
        if restart is None:
            out = self.world.step(a)
        else:  # next step: the reset replaces this step for the worlds that ended at the last one
            if len(restart) < self.n_worlds:
                out = self.world.step(a)
                for value in out.values():
                    value[restart] = 0
            else:  # all of them (one world, or a common step limit): no step to throw away
                zeros = np.zeros((self.n_worlds, self.n_agents))
                out = {key: zeros.copy() for key in kernel.OUTCOME_KEYS}
                out["terminated"], out["truncated"] = np.zeros((2, self.n_worlds), dtype=bool)
            self.reset_worlds(restart)
            out["autoreset"] = np.zeros(self.n_worlds, dtype=bool)
            out["autoreset"][restart] = True
        obs = self.observations()
        done = out["terminated"] | out["truncated"]
        if not done.any():
            return obs, out, done, None
        ended = np.flatnonzero(done)
        if self.next_step:
            self._restart = ended
            return obs, out, done, None
        final = obs.reshape(self.n_worlds, self.n_agents, self.obs_dim)[ended]  # a copy: the reset rewrites those rows
        self.reset_worlds(ended)
        return self.observations(), out, done, final
