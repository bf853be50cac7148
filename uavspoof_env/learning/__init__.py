"""The learning interface (``uav_spoof_v1``): decisions every few control periods, order-one
features, a bounded reward, the safety cost apart; one module per client, as for the paper's.

- :mod:`~uavspoof_env.learning.pettingzoo_env`: :class:`~uavspoof_env.learning.pettingzoo_env.LearningParallelEnv` and
  :class:`~uavspoof_env.learning.pettingzoo_env.LearningReward`.
- :mod:`~uavspoof_env.learning.batch`: :class:`~uavspoof_env.learning.batch.LearningBatch`, the
  batch of worlds the vector, TorchRL and BenchMARL views share.
- :mod:`~uavspoof_env.learning.gymnasium_vector` and :mod:`~uavspoof_env.learning.sb3_vector`:
  the Gymnasium and Stable-Baselines3 vector views.
- :mod:`~uavspoof_env.learning.features`: the team-size independent features.
"""

from uavspoof_env._lazy import submodules
from uavspoof_env.learning.pettingzoo_env import LearningParallelEnv, LearningReward, parallel_env

__all__ = ["LearningParallelEnv", "LearningReward", "parallel_env"]

__getattr__ = submodules(__name__)
