"""uavspoof-env: GPS-spoofing-resilient multi-UAV time coordination (Wan et al., arXiv:2005.07697).

``import uavspoof_env`` registers the environments and loads neither casadi nor torch:

- PettingZoo: ``uav_spoof_v0.parallel_env(...)``, ``uav_spoof_v0.env(...)``, the paper's
  interface; registry id ``uavspoof/UAVSpoof-v0`` (``pettingzoo.make("parallel",
  "uavspoof/UAVSpoof-v0")``). ``uav_spoof_v1``: the learning interface (decisions every few
  control periods, order-one observations, a bounded reward; :mod:`uavspoof_env.learning`), id
  ``uavspoof/UAVSpoof-v1``.
- Gymnasium: ``UAVSpoof-Centralized-v0`` (all UAVs as one agent) and ``UAVSpoof-SingleAgent-v0``
  (one UAV learns, the others are flown by a given policy).
- Vector envs with parameter sharing over one batched world (imported on demand):
  ``uavspoof_env.views.gymnasium_vector.UAVSpoofVectorEnv`` (Gymnasium) and
  ``uavspoof_env.views.sb3_vector.UAVSpoofVecEnv`` (Stable-Baselines3).
- Policies and ``uavspoof`` sub-commands by name (:mod:`uavspoof_env.registry`): the packages
  built on the environment register theirs as entry points (``others="pd_detect"`` of the
  single-agent id is one); the environment imports none of them.
- ``gymnasium.make_vec(id, num_envs=n)`` on either id returns its native vector env (``n``
  worlds, one sub-environment each: ``gym_vector.CentralizedVectorEnv`` or
  ``SingleAgentVectorEnv``); ``vectorization_mode="sync"`` or ``"async"`` gives Gymnasium's.
"""

from __future__ import annotations

import gymnasium
import pettingzoo

from uavspoof_env import _renamed, uav_spoof_v0
from uavspoof_env.config import PRESETS, ScenarioConfig, make_scenario, random_scenario
from uavspoof_env.sim.world import World

__version__ = "0.1.0"

GYM_IDS = ("UAVSpoof-Centralized-v0", "UAVSpoof-SingleAgent-v0")
PETTINGZOO_ID = "uavspoof/UAVSpoof-v0"
PETTINGZOO_LEARNING_ID = "uavspoof/UAVSpoof-v1"


def _register() -> None:
    # vector_entry_point: the native vector views, one sub-env per world with the single env's spaces,
    # so make_vec's num_envs means worlds in every vectorization mode (uavspoof_env.views.gymnasium_vector)
    if GYM_IDS[0] not in gymnasium.registry:
        gymnasium.register(
            GYM_IDS[0],
            entry_point="uavspoof_env.views.gymnasium_env:CentralizedEnv",
            vector_entry_point="uavspoof_env.views.gymnasium_vector:CentralizedVectorEnv",
        )
        gymnasium.register(
            GYM_IDS[1],
            entry_point="uavspoof_env.views.gymnasium_env:SingleAgentEnv",
            vector_entry_point="uavspoof_env.views.gymnasium_vector:SingleAgentVectorEnv",
        )
    if PETTINGZOO_ID not in pettingzoo.parallel_registry:
        pettingzoo.register("parallel", PETTINGZOO_ID, entry_point="uavspoof_env.uav_spoof_v0:parallel_env")
        pettingzoo.register("aec", PETTINGZOO_ID, entry_point="uavspoof_env.uav_spoof_v0:env")
    if PETTINGZOO_LEARNING_ID not in pettingzoo.parallel_registry:
        pettingzoo.register("parallel", PETTINGZOO_LEARNING_ID, entry_point="uavspoof_env.uav_spoof_v1:parallel_env")
        pettingzoo.register("aec", PETTINGZOO_LEARNING_ID, entry_point="uavspoof_env.uav_spoof_v1:env")


_register()
_renamed.install()

# the parts, and the modules at the top level, on first use (``uavspoof_env.views`` after a plain
# ``import uavspoof_env``); ``views.sb3_vector`` needs the ``train`` extra (stable-baselines3)
_SUBMODULES = (
    "agents",
    "baselines",
    "behaviour",
    "benchmarks",
    "cli",
    "config",
    "core",
    "harness",
    "learning",
    "policy",
    "registry",
    "render",
    "sim",
    "uav_spoof_v0",
    "uav_spoof_v1",
    "views",
)


def __getattr__(name: str):
    """A part or a module on first use; a module path of the earlier flat layout
    (``uavspoof_env.gym_vector``) resolves, with a ``FutureWarning``, to its new home."""
    import importlib

    if name in _SUBMODULES or f"uavspoof_env.{name}" in _renamed.MOVED:
        return importlib.import_module(f"uavspoof_env.{name}")
    raise AttributeError(f"module 'uavspoof_env' has no attribute {name!r}")


__all__ = [
    "GYM_IDS",
    "PETTINGZOO_ID",
    "PETTINGZOO_LEARNING_ID",
    "PRESETS",
    "ScenarioConfig",
    "World",
    "make_scenario",
    "random_scenario",
    "uav_spoof_v0",
]
