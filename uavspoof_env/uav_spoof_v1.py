"""``uav_spoof_v1``: the learning interface (:mod:`uavspoof_env.learning`) as a versioned
PettingZoo module. ``uav_spoof_v0`` is the paper's interface, unchanged.

>>> from uavspoof_env import uav_spoof_v1
>>> env = uav_spoof_v1.parallel_env(scenario="paper", decision_interval=5)

The version differs from ``v0`` in what a learner sees and is paid, not in the plant: decisions
every ``decision_interval`` control periods, observations of order one independent of the team
size, the coordination action centred on ``rho``, a bounded reward and the cost summed over the
decision.
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from uavspoof_env.learning import LearningParallelEnv, LearningReward

raw_env = LearningParallelEnv
__all__ = ["LearningReward", "env", "parallel_env", "raw_env"]


def parallel_env(scenario: Any = "paper", render_mode: str | None = None, **kwargs: Any) -> LearningParallelEnv:
    """The parallel environment (the native form)."""
    return LearningParallelEnv(scenario, render_mode=render_mode, **kwargs)


def env(**kwargs: Any) -> parallel_to_aec_wrapper:
    """The AEC form, by PettingZoo's ``parallel_to_aec`` (actions are checked at the last agent's turn)."""
    return parallel_to_aec_wrapper(parallel_env(**kwargs))
