"""The bi-level baseline inside the training loop: one policy per world of a vector env.

The set-ups a learner trains (docs/learned-policies.md#learners-and-set-ups): ``end_to_end``; ``residual``, a
bounded correction of the baseline's acceleration; ``shielded``, the same correction added only
where the baseline's safety level is clear (``uavspoof_env.baselines.bilevel.BiLevel.guard``); ``engaged``, added
only where it is engaged (the learner changes the escape and the walk round a known zone, and
nothing else). ``escape_structured`` (:mod:`uavspoof_env.agents.escape_structured`) corrects no
acceleration: its action sets the baseline's escape decisions where they are taken.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np

SETUPS = ("end_to_end", "residual", "shielded", "engaged", "escape_structured")
BASED = ("residual", "shielded", "engaged")  # the set-ups that correct the baseline's acceleration
# the set-ups whose action sets the baseline's escape decisions (uavspoof_env.agents.escape_structured)
STRUCTURED = ("escape_structured",)
OVER_BASELINE = BASED + STRUCTURED  # every set-up that flies the baseline
SHIELD = {"shielded": "clear", "engaged": "engaged"}  # LearningBatch(shield=...) of each set-up that has one


def check_setup(setup: str) -> str:
    if setup not in SETUPS:
        raise ValueError(f"setup: must be one of {SETUPS}, got {setup!r}")
    return setup


class BaselinePool:
    """Bi-level actions for every agent of a :class:`~uavspoof_env.views.sb3_vector.UAVSpoofVecEnv`."""

    def __init__(self, venv):
        from uavspoof_env.baselines.bilevel import BiLevel  # here: the set-up names import without casadi

        self.venv = venv
        agents = [f"uav_{i}" for i in range(venv.n_agents)]
        self.policies = [BiLevel(SimpleNamespace(config=self._flown(m), possible_agents=agents)) for m in venv.missions]

    def _flown(self, mission):
        """The mission as the world flies it: the kernel maps actions to ``z`` with the world's
        ``z_top`` (3 rho of the batch's config), not the sampled mission's."""
        return dataclasses.replace(mission, z_max=self.venv.config.z_top)

    def reset(self, worlds) -> None:
        for e in worlds:
            self.policies[e].set_mission(self._flown(self.venv.missions[e]))
            self.policies[e].reset()

    def act(self, raw_obs: np.ndarray) -> np.ndarray:
        n = self.venv.n_agents
        obs = raw_obs.reshape(self.venv.n_worlds, n, -1).astype(float)
        return np.concatenate([p.act_array(o) for p, o in zip(self.policies, obs)]).astype(np.float32)

    def guard(self) -> np.ndarray:
        """Where each world's baseline had its safety level engaged at its last act ``(E * N,)``."""
        return np.concatenate([p.guard for p in self.policies])

    def get_state(self) -> list[dict]:
        """Every world's baseline state (:meth:`uavspoof_env.baselines.bilevel.BiLevel.get_state`)."""
        return [p.get_state() for p in self.policies]

    def set_state(self, states: list[dict]) -> None:
        """Restore :meth:`get_state` once the vector env's missions are restored."""
        for policy, mission, state in zip(self.policies, self.venv.missions, states):
            policy.set_mission(self._flown(mission))
            policy.set_state(state)
