"""Gymnasium ``VectorEnv`` views of one batched world (needs only gymnasium and numpy).

- :class:`UAVSpoofVectorEnv`, parameter sharing: sub-environment ``k`` is UAV ``k % num_agents``
  of world ``k // num_agents``; ``num_envs = n_worlds * num_agents``.
- :class:`CentralizedVectorEnv`, the ``vector_entry_point`` of ``UAVSpoof-Centralized-v0``: one
  sub-environment per world, with the spaces, reward and end flags of
  :class:`~uavspoof_env.views.gymnasium_env.CentralizedEnv`; ``num_envs`` is the number of worlds.
- :class:`SingleAgentVectorEnv`, the ``vector_entry_point`` of ``UAVSpoof-SingleAgent-v0``: one
  sub-environment per world, its ``learner`` UAV, the others flown by a scripted policy batched
  over all worlds, as :class:`~uavspoof_env.views.gymnasium_env.SingleAgentEnv`.

``gymnasium.make_vec(id, num_envs=1024)`` returns the second or third (``vectorization_mode=
"sync"``/``"async"`` still give Gymnasium's vectorizers over the single envs).

Autoreset (``autoreset_mode``): ``NEXT_STEP`` (the default, Gymnasium's) or ``SAME_STEP`` (the last
observations in ``infos["final_obs"]``, an object array masked by ``infos["_final_obs"]``). A world
ends as a whole, so all its UAVs' sub-environments end together; ``metadata["autoreset_mode"]``
tells Gymnasium's vector wrappers which mode is in use. Infos are arrays over the
sub-environments: ``cost``, ``cost_zone``, ``cost_estimation``, ``tracking_error`` (each with its
``_key`` mask, ``False`` on a next-step reset).
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum
from types import SimpleNamespace
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

try:  # gymnasium >= 1.1 names the autoreset modes
    from gymnasium.vector import AutoresetMode
except ImportError:  # pragma: no cover - gymnasium 1.0, whose wrappers assume next-step autoreset

    class AutoresetMode(Enum):  # type: ignore[no-redef]
        NEXT_STEP = "NextStep"
        SAME_STEP = "SameStep"
        DISABLED = "Disabled"


from uavspoof_env import registry
from uavspoof_env.config import ScenarioConfig
from uavspoof_env.config.validation import check_options
from uavspoof_env.sim import actions as act
from uavspoof_env.sim.batch import BatchedWorlds, scenario_config

INFO_KEYS = ("cost", "cost_zone", "cost_estimation", "tracking_error")
MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


def as_autoreset_mode(value: Any) -> AutoresetMode:
    """An :class:`AutoresetMode` from the enum, its value (``"NextStep"``) or name (``"next_step"``)."""
    for mode in MODES:
        if value is mode or (isinstance(value, str) and value.lower() in (mode.value.lower(), mode.name.lower())):
            return mode
    raise ValueError(
        f"autoreset_mode: must be one of {[m.value for m in MODES]} (or AutoresetMode.NEXT_STEP / SAME_STEP), got {value!r}"
    )


class UAVSpoofVectorEnv(VectorEnv):
    """``n_worlds`` missions stepped together as ``n_worlds * num_agents`` sub-environments.

    Arguments as :class:`uavspoof_env.sim.batch.BatchedWorlds`: ``n_worlds``, ``scenario``, an optional
    ``scenario_sampler(rng) -> ScenarioConfig`` drawing a new mission per world at each reset,
    ``seed``, ``num_threads``, and any :class:`ScenarioConfig` field by keyword (``max_cycles`` for
    ``max_steps``); ``autoreset_mode`` (module docstring).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        n_worlds: int = 1,
        scenario: str | ScenarioConfig = "paper",
        scenario_sampler: Callable[[np.random.Generator], ScenarioConfig] | None = None,
        seed: int | None = None,
        num_threads: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        mode = as_autoreset_mode(autoreset_mode)
        if render_mode is not None:
            raise ValueError(f"render_mode: the vector envs do not render, got {render_mode!r} (render a single env)")
        self.batch = BatchedWorlds(
            n_worlds, scenario, scenario_sampler, seed, num_threads, next_step=mode is AutoresetMode.NEXT_STEP, **overrides
        )
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}  # per instance: the wrappers read it
        self.autoreset_mode = mode
        self.num_envs, obs_dim, act_dim = self._layout()
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (act_dim,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    # the view: how sub-environments map onto the worlds' UAVs (overridden by the per-world views)
    def _layout(self) -> tuple[int, int, int]:
        return self.batch.num_envs, self.batch.obs_dim, self.batch.action_dim

    def _observations(self, obs: np.ndarray) -> np.ndarray:
        return obs

    def _step_worlds(self, actions):
        return self.batch.step(actions)

    def _per_env(self, values: np.ndarray) -> np.ndarray:
        """``(n_worlds, num_agents)`` values to ``(num_envs,)``."""
        return values.reshape(-1)

    def _flags(self, flags: np.ndarray) -> np.ndarray:
        """``(n_worlds,)`` flags to ``(num_envs,)``."""
        if not flags.any():  # most steps: zeros are cheaper than a repeat
            return np.zeros(self.num_envs, dtype=bool)
        return np.repeat(flags, self.batch.n_agents)

    def _final(self, final: np.ndarray) -> np.ndarray:
        """Last observations ``(n_ended, num_agents, obs_dim)`` to rows of the ended sub-envs."""
        return final.reshape(-1, self.batch.obs_dim)

    # API ---------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_options(options)
        return self._observations(self.batch.reset(seed)), {}

    def step(self, actions):
        obs, out, done_w, final = self._step_worlds(actions)
        infos: dict[str, Any] = {}
        mask = np.ones(self.num_envs, dtype=bool) if "autoreset" not in out else ~self._flags(out["autoreset"])
        for key in INFO_KEYS:  # a mask of its own per key: a caller may change one in place
            infos[key], infos["_" + key] = self._per_env(out[key]), mask.copy()
        if final is not None:
            done = self._flags(done_w)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i, last in zip(np.flatnonzero(done), self._final(final)):
                final_obs[i] = last
            infos["final_obs"], infos["_final_obs"] = final_obs, done
        terminated, truncated = self._flags(out["terminated"]), self._flags(out["truncated"])
        return self._observations(obs), self._per_env(out["reward"]), terminated, truncated, infos

    def close_extras(self, **kwargs):
        if hasattr(self, "batch"):  # also called from __del__ after a failed __init__
            self.batch.world.close()


class CentralizedVectorEnv(UAVSpoofVectorEnv):
    """``num_envs`` worlds, each one sub-environment controlling all its UAVs, as
    :class:`~uavspoof_env.views.gymnasium_env.CentralizedEnv`: observations and actions are the UAVs'
    concatenated in index order; the reward and the info costs are sums over the world's UAVs.
    Other arguments as :class:`UAVSpoofVectorEnv`."""

    def __init__(self, num_envs: int = 1, scenario: str | ScenarioConfig = "paper", **kwargs: Any):
        super().__init__(num_envs, scenario, **kwargs)

    def _layout(self):
        b = self.batch
        return b.n_worlds, b.n_agents * b.obs_dim, b.n_agents * b.action_dim

    def _observations(self, obs):
        return obs.reshape(self.num_envs, -1)

    def _step_worlds(self, actions):
        return self.batch.step(actions, self.action_space.shape)

    def _per_env(self, values):
        return values.sum(axis=1)

    def _flags(self, flags):
        return flags

    def _final(self, final):
        return final.reshape(len(final), -1)


class SingleAgentVectorEnv(UAVSpoofVectorEnv):
    """``num_envs`` worlds, each one sub-environment: the UAV ``learner``, the others flown by the
    policy registered as ``others`` (:mod:`uavspoof_env.registry`) whose class is ``stateless``
    (:class:`uavspoof_env.policy.Policy`), so one call flies every world: ``"pd_detect"`` or
    ``"pd_only"``; as :class:`~uavspoof_env.views.gymnasium_env.SingleAgentEnv`. For ``others="bilevel"`` or
    a policy object use ``vectorization_mode="sync"``. Other arguments as :class:`UAVSpoofVectorEnv`."""

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | ScenarioConfig = "paper",
        learner: str = "uav_1",
        others: str = "pd_detect",
        seed: int | None = None,
        num_threads: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        if not isinstance(others, str):
            raise TypeError(
                f"others: the native vector env takes the name of a stateless policy (pd_detect, pd_only), got {others!r}; "
                'for a policy object use gymnasium.make_vec(..., vectorization_mode="sync")'
            )
        config = scenario_config(scenario, overrides)
        agents = [f"uav_{i}" for i in range(config.num_agents)]
        if learner not in agents:
            raise ValueError(f"learner: must be one of {agents}, got {learner!r}")
        # built before the worlds: a policy that keeps state per world is refused first
        policy = registry.policy_factory(others, "others")(SimpleNamespace(config=config, possible_agents=agents))
        if not getattr(policy, "stateless", False):
            raise ValueError(
                f"others: the native vector env flies the others of every world with one call, so it needs a "
                f"stateless policy (pd_detect, pd_only), got {others!r}, which keeps state per world; "
                'for it use gymnasium.make_vec(..., vectorization_mode="sync")'
            )
        self.learner, self._li = learner, agents.index(learner)
        super().__init__(num_envs, config, None, seed, num_threads, autoreset_mode, render_mode)
        self.others = policy
        self._obs: np.ndarray | None = None  # every UAV's observations, what the others fly on

    def _layout(self):
        return self.batch.n_worlds, self.batch.obs_dim, self.batch.action_dim

    def _observations(self, obs):
        self._obs = obs
        return obs.reshape(self.num_envs, self.batch.n_agents, -1)[:, self._li]

    def _step_worlds(self, actions):
        b = self.batch
        b.check_started()
        a = act.as_array(actions, [self.learner], b.action_dim, self.action_space.shape)  # row e: world e
        assert self._obs is not None  # set by reset(), which check_started() asks for
        # rounded to float32 as the single env's Policy.act gives them, so both fly the same episodes
        full = self.others.act_array(self._obs.astype(float)).astype(np.float32).astype(float)
        full = full.reshape(b.n_worlds, b.n_agents, b.action_dim)
        full[:, self._li] = a
        return b.step_array(full)  # the learner's checked above; the scripted others' are finite

    def _per_env(self, values):
        return values[:, self._li]

    def _flags(self, flags):
        return flags

    def _final(self, final):
        return final[:, self._li]
