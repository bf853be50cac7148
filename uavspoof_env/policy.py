"""The policy interface every policy in the project shares (scripted and learned).

``policy.reset(seed)``, then ``actions = policy.act(observations)`` with PettingZoo dicts. A policy
reads only observations (what a real UAV has) and the environment's published settings
(``env.config``: gains, limits, graph), never the infos.

The interface lives next to the environment, as the environment flies policies itself (the
``others`` of ``UAVSpoof-SingleAgent-v0``, found by name in :mod:`uavspoof_env.registry`); the
scripted and learned policies live in the packages built on it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavspoof_env.sim.observation import config_layout


class Policy:
    """Base class: stacks the observation dict into ``(N, obs_dim)`` and back.

    ``env`` is anything with ``config`` (a :class:`~uavspoof_env.config.ScenarioConfig`) and
    ``possible_agents``. Subclasses implement :meth:`act_array`.
    """

    name = "policy"
    #: ``act_array`` keeps no state between calls and computes each row from that row alone, so
    #: one call can fly the UAVs of many worlds at once (the native ``UAVSpoof-SingleAgent-v0``
    #: vector env flies its ``others`` so)
    stateless = False

    def __init__(self, env: Any):
        self.env = env
        self.config = env.config
        self.missions: list = [env.config]  # one per world (set_missions)
        self.agents = list(env.possible_agents)
        self.layout = config_layout(env.config)

    def reset(self, seed: int | None = None) -> None:
        """Clear internal state at the start of an episode."""

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        # a policy built for another team would read the wrong slots and fly garbage: refuse it
        width = max(s.stop for s in self.layout.values())  # zones is last unless ranging adds fields
        unknown = observations.keys() - set(self.agents)
        if unknown or any(np.shape(o) != (width,) for o in observations.values()):
            got = {np.shape(o) for o in observations.values()}
            raise ValueError(
                f"observations: this {self.name} policy was built for {len(self.agents)} UAVs "
                f"({self.agents}, observations of shape ({width},)), got {len(observations)} UAVs "
                f"({list(observations)}, shapes {sorted(got)})"
            )
        if not observations:  # a finished episode leaves no agent: nothing to act on
            raise ValueError(f"observations: empty; this {self.name} policy acts on the UAVs {self.agents} while they fly")
        idx = [i for i, a in enumerate(self.agents) if a in observations]
        obs = np.stack([observations[self.agents[i]] for i in idx]).astype(float)
        if np.isnan(obs).any():  # a NaN would fly on as NaN actions
            row, col = (int(v) for v in np.argwhere(np.isnan(obs))[0])
            field = next(name for name, sl in self.layout.items() if sl.start <= col < sl.stop)
            raise ValueError(f"observations: {self.agents[idx[row]]}, field {field!r} (column {col}) is NaN")
        full = np.zeros((len(self.agents), obs.shape[1]))
        full[idx] = obs
        acts = self.act_array(full)
        return {self.agents[i]: acts[i].astype(np.float32) for i in idx}

    def act_array(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(N, action_dim)`` from observations ``(N, obs_dim)``."""
        raise NotImplementedError

    #: flies many worlds at once (:meth:`~uavspoof_env.policy.Policy.set_missions`,
    #: :meth:`~uavspoof_env.policy.Policy.act_batch`); a policy that does not
    #: is flown world by world (:class:`uavspoof_env.harness.batch_rollout.PerWorld`), to the same episodes
    batched = False

    def set_missions(self, missions: list) -> None:
        """Fly ``len(missions)`` worlds at once, world ``e`` on ``missions[e]`` (one team size and
        the settings one world compiles for; paths, spoofers, ``rho`` and gains may differ). The
        rows of :meth:`act_array` are then the UAVs of every world, world-major."""
        raise NotImplementedError(f"{self.name}: flies one world at a time (batched = False)")

    def per_row(self, name: str) -> float | np.ndarray:
        """A setting of the missions of :meth:`set_missions` (``self.missions``), repeated for each UAV
        of its world (``(rows,)``) with several missions, a number with one."""
        values = [float(getattr(m, name)) for m in self.missions]
        return values[0] if len(values) == 1 else np.repeat(values, len(self.agents))

    def act_batch(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """Actions ``(E, N, action_dim)`` for the observations ``(E, N, obs_dim)`` (float32, as the
        world gives them) of the worlds of :meth:`set_missions`; ``active (E,)`` marks the worlds
        still flying (the others' actions are not used, so a policy may skip work there)."""
        E, N, D = obs.shape
        return self.act_array(obs.reshape(E * N, D).astype(float)).reshape(E, N, -1)

    def field(self, obs: np.ndarray, name: str) -> np.ndarray:
        return obs[..., self.layout[name]]

    def zones(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every zone slot as the UAVs see it: ``(known (N, K) bool, centres (N, K, 2), radii (N,
        K))``, slot 0 from the attacker fields, the others from ``zones``; zeros where unknown."""
        extra = self.field(obs, "zones").reshape(len(obs), -1, 4)
        known = np.concatenate([self.field(obs, "attacker_known"), extra[..., 0]], axis=1) > 0.5
        centres = np.concatenate([self.field(obs, "attacker")[:, None], extra[..., 1:3]], axis=1)
        radii = np.concatenate([self.field(obs, "r_effect"), extra[..., 3]], axis=1)
        return known, centres, radii

    def stats(self, world: int | None = None) -> dict:
        """Counters a policy wants reported (solver failures, solve times), of every world or of
        world ``world`` of :meth:`set_missions`."""
        return {}
