"""The paper's interface (``uav_spoof_v0``) through each client's API, one module per client.

- :mod:`~uavspoof_env.views.pettingzoo_env`: the PettingZoo parallel environment (and AEC).
- :mod:`~uavspoof_env.views.gymnasium_env`: ``UAVSpoof-Centralized-v0`` and ``UAVSpoof-SingleAgent-v0``.
- :mod:`~uavspoof_env.views.gymnasium_vector`: Gymnasium ``VectorEnv`` views of one batched world.
- :mod:`~uavspoof_env.views.sb3_vector`: the Stable-Baselines3 ``VecEnv`` (the ``train`` extra),
  and the base every SB3 view shares.
"""

from uavspoof_env._lazy import submodules

__getattr__ = submodules(__name__)
