"""The simulation: the batched world, the compiled step and what it is built from.

- :mod:`~uavspoof_env.sim.world`: :class:`~uavspoof_env.sim.world.World`, the state of many
  worlds and the missions they fly; :mod:`~uavspoof_env.sim.batch`, worlds that end and restart
  one by one (what the vector views step).
- :mod:`~uavspoof_env.sim.kernel`: the one numba pass over all worlds and UAVs, composed of the
  named stages of :mod:`~uavspoof_env.sim.stages` and the task of :mod:`~uavspoof_env.sim.task`.
- :mod:`~uavspoof_env.sim.observation` and :mod:`~uavspoof_env.sim.actions`: the observation
  layout and the action mapping; :mod:`~uavspoof_env.sim.normals`: numpy's generator written out
  for compiled code.

The paper's equations themselves are in :mod:`uavspoof_env.core`.
"""

from uavspoof_env._lazy import submodules

__getattr__ = submodules(__name__)
