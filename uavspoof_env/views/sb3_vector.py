"""Stable-Baselines3 ``VecEnv`` over one batched world: parameter sharing across UAVs.

Every UAV of every environment is one sub-environment, so ``num_envs = n_worlds * num_agents``
and one SB3 policy flies all of them. Episodes end per world; a finished world is reset in the
same step and ``infos[i]["terminal_observation"]`` carries the last observation, SB3's convention;
``infos[i]["cost"]`` is the safety cost. The infos are a :class:`StepInfos`, a list of dicts built
at its first read (docs/performance.md#the-sb3-view). The Gymnasium ``VectorEnv`` with the same semantics is
:class:`uavspoof_env.views.gymnasium_vector.UAVSpoofVectorEnv` with ``autoreset_mode="same_step"``.

Requires ``stable-baselines3`` (the ``train`` extra); ``import uavspoof_env`` does not import this.
"""

from __future__ import annotations

from collections import UserList
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from uavspoof_env.config import ScenarioConfig
from uavspoof_env.sim import actions as act
from uavspoof_env.sim.batch import BatchedWorlds


class StepInfos(UserList):
    """One step's info dicts, one per sub-environment, built when first read.

    A list of dicts to every reader (indexing, slices, iteration, ``len``, ``==``, mutation: it is a
    :class:`collections.UserList`), but the dicts are made only when one of them is first read, all
    at once, by ``build()``; from then on it is that list, so a wrapper's writes (VecNormalize
    normalising ``terminal_observation``) stay. A step whose infos nobody reads builds none: one
    dict per UAV of every world is most of the SB3 view's own step time at 1,024 worlds. SB3's
    training loop reads every info each step (its episode and success buffers), so it builds them
    then, as the list it builds from is made today (docs/performance.md#the-sb3-view)."""

    def __init__(self, n: Any = (), build: Callable[[], list[dict]] | None = None):
        # (no super().__init__: data is lazy) StepInfos(list) is a built one, as UserList's slices and copies make
        self._data: list[dict] | None = None
        self._build: Callable[[], list[dict]] | None = build
        if build is None:
            self._data = list(n)
            n = len(self._data)
        self._n: int = n

    @property
    def data(self) -> list[dict]:
        if self._data is None:
            assert self._build is not None
            self._data, self._build = self._build(), None
        return self._data

    @data.setter
    def data(self, value: list[dict]) -> None:
        self._data, self._build = value, None

    def __len__(self) -> int:  # known without building
        return self._n if self._data is None else len(self._data)

    def __repr__(self) -> str:
        return f"StepInfos({self.data!r})"


def step_infos(columns: dict[str, np.ndarray], dones: np.ndarray, final: np.ndarray | None, truncated: np.ndarray) -> StepInfos:
    """SB3's infos of a step: per sub-environment ``i`` a dict of ``columns[k][i]`` (as Python
    numbers; copied now, so the step's buffers can be reused), and where ``dones[i]`` the last observation
    ``final`` (rows in done order) and ``TimeLimit.truncated``."""
    n = len(dones)
    cols = {k: np.array(v).reshape(-1) for k, v in columns.items()}  # owned copies
    ends = np.flatnonzero(dones).tolist() if final is not None else []
    last = list(final.reshape(len(ends), -1)) if ends and final is not None else []
    trunc = np.asarray(truncated, dtype=bool)[ends].tolist() if ends else []

    def build() -> list[dict]:
        names, values = list(cols), [cols[k].tolist() for k in cols]
        if len(names) == 1:
            (name,), (vals,) = names, values
            infos = [{name: v} for v in vals]
        else:
            infos = [dict(zip(names, row)) for row in zip(*values)]
        for i, obs, t in zip(ends, last, trunc):
            infos[i]["terminal_observation"] = obs
            infos[i]["TimeLimit.truncated"] = t
        return infos

    return StepInfos(n, build)


class SharedWorldVecEnv(VecEnv):
    """The plumbing every SB3 view shares: one sub-environment per UAV of every world of a batch
    (``num_envs = n_worlds * n_agents``), the seed SB3 hands to the next ``reset``, actions checked
    and owned in ``step_async``, and the attribute methods, which see one env for all indices.

    A view sets ``batch`` (its batch of worlds) and ``worlds`` (the
    :class:`~uavspoof_env.sim.batch.BatchedWorlds` under it), then calls :meth:`_open`; it
    implements :meth:`_step` (the checked actions -> SB3's step tuple)."""

    batch: Any
    worlds: BatchedWorlds

    def _open(self, observation_space: spaces.Box, action_dim: int) -> None:
        b = self.batch
        self.config, self.world = b.config, b.world
        self.n_worlds, self.n_agents = b.n_worlds, b.n_agents
        self.render_mode = None  # before VecEnv.__init__, which warns when it is missing
        super().__init__(b.num_envs, observation_space, spaces.Box(-1.0, 1.0, (action_dim,), np.float32))
        self._actions: np.ndarray | None = None
        self._action_dim = action_dim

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
        self.worlds.check_started()  # refuse here, not in step_wait: a refused action must not stay stored
        dim = self._action_dim
        a = act.as_array(actions, self.batch.agent_names, dim, (self.num_envs, dim))
        # the caller's buffer may change before step_wait, and only checked actions may fly: own them
        self._actions = a.copy() if a is actions or a.base is not None else a

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait(): no actions to step with; call step_async(actions) first")
        actions, self._actions = self._actions, None
        return self._step(actions)

    def _step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        raise NotImplementedError

    def close(self) -> None:
        """Stop the world's worker threads (``num_threads > 1``); the env still steps, serially."""
        self.world.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(self, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))


class UAVSpoofVecEnv(SharedWorldVecEnv):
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
        self.batch = self.worlds = b = BatchedWorlds(n_worlds, scenario, scenario_sampler, seed, num_threads, **overrides)
        self._open(spaces.Box(-np.inf, np.inf, (b.obs_dim,), np.float32), b.action_dim)

    def _step(self, actions: np.ndarray):
        obs, out, done_w, final = self.batch.step_array(actions)  # checked in step_async
        rewards = out["reward"].reshape(-1).astype(np.float32)
        dones = np.repeat(done_w, self.n_agents)
        final = None if final is None else final.reshape(-1, final.shape[-1])
        infos = step_infos({"cost": out["cost"]}, dones, final, np.repeat(out["truncated"], self.n_agents))
        return obs, rewards, dones, infos
