"""Gymnasium views of the PettingZoo environment (registered on ``import uavspoof_env``).

- ``UAVSpoof-Centralized-v0`` (:class:`CentralizedEnv`): one agent controls every UAV;
  observations and actions are the agents' concatenated in index order; the reward is the sum of
  the agents' rewards; ``info["cost"]`` the sum of their costs, ``info["agents"]`` the per-agent
  infos.
- ``UAVSpoof-SingleAgent-v0`` (:class:`SingleAgentEnv`): one UAV learns (``learner``, default the
  one the ``paper`` spoofer attacks, ``uav_1``), the others are flown by ``others`` (a policy name
  registered with :mod:`uavspoof_env.registry`, the installed project's ``bilevel``, ``pd_only``
  and ``pd_detect`` among them, or any object with ``reset(seed)`` and ``act(observations)``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uavspoof_env import registry
from uavspoof_env.sim import actions as act
from uavspoof_env.views.pettingzoo_env import UAVSpoofParallelEnv


class _View(gym.Env):
    metadata = UAVSpoofParallelEnv.metadata

    def __init__(self, scenario="paper", render_mode: str | None = None, **overrides: Any):
        self.par = UAVSpoofParallelEnv(scenario=scenario, render_mode=render_mode, **overrides)
        self.render_mode = render_mode
        self.config = self.par.config
        self.agents = self.par.possible_agents

    def render(self):
        return self.par.render()

    def close(self):
        self.par.close()


class CentralizedEnv(_View):
    """All UAVs as one agent."""

    def __init__(self, scenario="paper", render_mode: str | None = None, **overrides: Any):
        super().__init__(scenario, render_mode, **overrides)
        o, a = self.par.observation_space(self.agents[0]), self.par.action_space(self.agents[0])
        n = len(self.agents)
        self.observation_space = spaces.Box(-np.inf, np.inf, (n * o.shape[0],), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (n * a.shape[0],), np.float32)
        self._dim = a.shape[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        return self._flat(obs), {"agents": infos}

    def step(self, action):
        a = act.as_array(action, self.agents, self._dim, shape=self.action_space.shape)  # names the agent of a bad part
        acts = dict(zip(self.agents, a.reshape(len(self.agents), self._dim)))
        obs, rew, term, trunc, infos = self.par.step(acts)
        info = {"agents": infos, "cost": float(sum(i["cost"] for i in infos.values()))}
        return self._flat(obs), float(sum(rew.values())), any(term.values()), any(trunc.values()), info

    def _flat(self, obs: dict) -> np.ndarray:
        return np.concatenate([obs[a] for a in self.agents]).astype(np.float32)


class SingleAgentEnv(_View):
    """One UAV learns; the others fly a fixed policy."""

    def __init__(
        self,
        scenario="paper",
        render_mode: str | None = None,
        learner: str = "uav_1",
        others: Any = "pd_detect",
        **overrides: Any,
    ):
        super().__init__(scenario, render_mode, **overrides)
        if learner not in self.agents:
            raise ValueError(f"learner: must be one of {self.agents}, got {learner!r}")
        self.learner = learner
        if isinstance(others, str):  # by name: a policy package registered it (uavspoof_env.registry)
            others = registry.policy_factory(others, "others")(self.par)
        if not (hasattr(others, "act") and hasattr(others, "reset")):
            raise ValueError(f"others: expected a policy name or an object with act() and reset(), got {others!r}")
        self.others = others
        self.observation_space = self.par.observation_space(learner)
        self.action_space = self.par.action_space(learner)
        self._dim = self.par.action_space(learner).shape[0]
        self._obs: dict = {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._obs, infos = self.par.reset(seed=seed, options=options)
        self.others.reset(seed)
        return self._obs[self.learner], infos[self.learner]

    def step(self, action):
        if not self.par.agents:  # before the others' policy sees an empty observation dict
            raise RuntimeError("step(): no episode running (not reset yet, or finished); call reset() first")
        # checked before the others' policy acts: a refused action must not advance its state
        action = act.as_array(action, self.learner, self._dim)
        acts = self.others.act(self._obs)
        acts[self.learner] = action
        self._obs, rew, term, trunc, infos = self.par.step(acts)
        return self._obs[self.learner], rew[self.learner], term[self.learner], trunc[self.learner], infos[self.learner]
