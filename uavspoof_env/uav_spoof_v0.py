"""``uav_spoof_v0``: the versioned entry points, as PettingZoo environments ship them.

>>> from uavspoof_env import uav_spoof_v0
>>> env = uav_spoof_v0.parallel_env(scenario="paper", render_mode=None, r_effect=50)
"""

from __future__ import annotations

from pettingzoo.utils import parallel_to_aec

from uavspoof_env.env import UAVSpoofParallelEnv

raw_env = UAVSpoofParallelEnv


def parallel_env(**kwargs) -> UAVSpoofParallelEnv:
    """The parallel environment (the native form)."""
    return UAVSpoofParallelEnv(**kwargs)


def env(**kwargs):
    """The AEC form, through ``parallel_to_aec`` (which adds the order-enforcing wrapper)."""
    return parallel_to_aec(UAVSpoofParallelEnv(**kwargs))


__all__ = ["env", "parallel_env", "raw_env"]
