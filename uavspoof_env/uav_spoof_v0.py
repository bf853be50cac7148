"""``uav_spoof_v0``: the versioned entry points, as PettingZoo environments ship them.

>>> from uavspoof_env import uav_spoof_v0
>>> env = uav_spoof_v0.parallel_env(scenario="paper", render_mode=None, r_effect=50)
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from uavspoof_env.sim import actions as act
from uavspoof_env.views.pettingzoo_env import UAVSpoofParallelEnv

raw_env = UAVSpoofParallelEnv


class UAVSpoofAECEnv(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec`` conversion, checking each action when it is given.

    The plain conversion stores actions until the last agent's turn, so a bad one surfaced only
    there, naming nobody, and stayed stored: every later ``step`` raised until ``reset``. Here a
    bad action raises at its own agent's ``step`` (as :func:`uavspoof_env.sim.actions.as_array`)
    and is not stored, so the same agent can step again; only checked copies reach the world.
    After ``close()`` every turn raises ``RuntimeError``.
    """

    def __init__(self, parallel_env: UAVSpoofParallelEnv):
        super().__init__(parallel_env)
        self._dim = act.action_dim(parallel_env.config.coordination)

    def step(self, action: Any) -> None:
        self.env.check_open()  # at every turn: the base class would store actions until the last
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            if action is not None:  # PettingZoo's convention; the base class only asserts it
                raise ValueError(f"{agent}: its episode is over; step(None) expected, got {act.describe(action)}")
            return super().step(None)
        super().step(act.as_array(action, agent, self._dim).copy())  # a copy: the caller may reuse its buffer

    def observe(self, agent: str):
        if agent not in self._observations:
            raise act.unknown_agent(agent, self.possible_agents)
        return super().observe(agent)


def parallel_env(**kwargs) -> UAVSpoofParallelEnv:
    """The parallel environment (the native form)."""
    return UAVSpoofParallelEnv(**kwargs)


def env(**kwargs) -> OrderEnforcingWrapper:
    """The AEC form: :class:`UAVSpoofAECEnv` inside PettingZoo's order-enforcing wrapper, as
    ``parallel_to_aec`` builds it."""
    return OrderEnforcingWrapper(UAVSpoofAECEnv(UAVSpoofParallelEnv(**kwargs)))


__all__ = ["UAVSpoofAECEnv", "env", "parallel_env", "raw_env"]
