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
  ``uavspoof_env.gym_vector.UAVSpoofVectorEnv`` (Gymnasium) and
  ``uavspoof_env.vector.UAVSpoofVecEnv`` (Stable-Baselines3).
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

from uavspoof_env import uav_spoof_v0
from uavspoof_env.config import PRESETS, ScenarioConfig, make_scenario, random_scenario
from uavspoof_env.world import World

__version__ = "0.1.0"

GYM_IDS = ("UAVSpoof-Centralized-v0", "UAVSpoof-SingleAgent-v0")
PETTINGZOO_ID = "uavspoof/UAVSpoof-v0"
PETTINGZOO_LEARNING_ID = "uavspoof/UAVSpoof-v1"


def _register() -> None:
    # vector_entry_point: the native vector views, one sub-env per world with the single env's spaces,
    # so make_vec's num_envs means worlds in every vectorization mode (uavspoof_env.gym_vector)
    if GYM_IDS[0] not in gymnasium.registry:
        gymnasium.register(
            GYM_IDS[0],
            entry_point="uavspoof_env.gym_envs:CentralizedEnv",
            vector_entry_point="uavspoof_env.gym_vector:CentralizedVectorEnv",
        )
        gymnasium.register(
            GYM_IDS[1],
            entry_point="uavspoof_env.gym_envs:SingleAgentEnv",
            vector_entry_point="uavspoof_env.gym_vector:SingleAgentVectorEnv",
        )
    if PETTINGZOO_ID not in pettingzoo.parallel_registry:
        pettingzoo.register("parallel", PETTINGZOO_ID, entry_point="uavspoof_env.uav_spoof_v0:parallel_env")
        pettingzoo.register("aec", PETTINGZOO_ID, entry_point="uavspoof_env.uav_spoof_v0:env")
    if PETTINGZOO_LEARNING_ID not in pettingzoo.parallel_registry:
        pettingzoo.register("parallel", PETTINGZOO_LEARNING_ID, entry_point="uavspoof_env.uav_spoof_v1:parallel_env")
        pettingzoo.register("aec", PETTINGZOO_LEARNING_ID, entry_point="uavspoof_env.uav_spoof_v1:env")


_register()

_SUBMODULES = (
    "actions",
    "batch",
    "behaviour",
    "config",
    "env",
    "features",
    "gym_envs",
    "gym_vector",
    "kernel",
    "learning",
    "learning_batch",
    "learning_gym",
    "learning_vector",
    "normals",
    "observation",
    "policy",
    "registry",
    "render",
    "stages",
    "task",
    "uav_spoof_v0",
    "uav_spoof_v1",
    "vector",
    "world",
)


def __getattr__(name: str):
    """Submodules on first use (``uavspoof_env.gym_vector.UAVSpoofVectorEnv(...)`` after a plain
    ``import uavspoof_env``); ``vector`` needs the ``train`` extra (stable-baselines3)."""
    if name in _SUBMODULES:
        import importlib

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
