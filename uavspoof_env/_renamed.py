"""The module paths of the earlier flat layout, importable for one more release.

Before the package was split into parts, the environment's modules sat flat in ``uavspoof_env``
and the scripted policies, the harness and the learned policies installed as the top-level
packages ``baselines`` and ``agents``, names that can collide with other projects' packages.
Every old path in :data:`MOVED` still imports, as the same module object as its new home, with a
``FutureWarning`` that names the new path; the next release removes them. The layout is on the
architecture page of the docs.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings
from typing import Any

MOVED: dict[str, str] = {
    "agents": "uavspoof_env.agents",
    "agents.aim": "uavspoof_env.agents.aim",
    "agents.benchmarl": "uavspoof_env.agents.benchmarl",
    "agents.cli": "uavspoof_env.agents.cli",
    "agents.envs": "uavspoof_env.agents.envs",
    "agents.evaluate": "uavspoof_env.agents.evaluate",
    "agents.features": "uavspoof_env.learning.features",
    "agents.lagrangian": "uavspoof_env.agents.lagrangian",
    "agents.paired": "uavspoof_env.agents.paired",
    "agents.policy": "uavspoof_env.agents.policy",
    "agents.reference": "uavspoof_env.agents.reference",
    "agents.replay": "uavspoof_env.agents.replay",
    "agents.report": "uavspoof_env.agents.report",
    "agents.residual": "uavspoof_env.agents.residual",
    "agents.rllib": "uavspoof_env.agents.rllib",
    "agents.stats": "uavspoof_env.agents.stats",
    "agents.train": "uavspoof_env.agents.train",
    "baselines": "uavspoof_env.baselines",
    "baselines.avoid": "uavspoof_env.baselines.avoid",
    "baselines.backends": "uavspoof_env.harness.backends",
    "baselines.batch_rollout": "uavspoof_env.harness.batch_rollout",
    "baselines.bilevel": "uavspoof_env.baselines.bilevel",
    "baselines.cli": "uavspoof_env.harness.cli",
    "baselines.detection": "uavspoof_env.benchmarks.detection",
    "baselines.detection.flights": "uavspoof_env.benchmarks.detection.flights",
    "baselines.detection.measures": "uavspoof_env.benchmarks.detection.measures",
    "baselines.detection.report": "uavspoof_env.benchmarks.detection.report",
    "baselines.detection.stats": "uavspoof_env.benchmarks.detection.stats",
    "baselines.esc": "uavspoof_env.baselines.esc",
    "baselines.figures": "uavspoof_env.harness.figures",
    "baselines.pd": "uavspoof_env.baselines.pd",
    "baselines.policy": "uavspoof_env.policy",
    "baselines.reproduce": "uavspoof_env.harness.reproduce",
    "baselines.rollback": "uavspoof_env.baselines.rollback",
    "baselines.rollout": "uavspoof_env.harness.rollout",
    "baselines.scripted": "uavspoof_env.baselines.scripted",
    "baselines.store": "uavspoof_env.harness.store",
    "uavspoof_env.actions": "uavspoof_env.sim.actions",
    "uavspoof_env.batch": "uavspoof_env.sim.batch",
    "uavspoof_env.cli_commands": "uavspoof_env.cli.commands",
    "uavspoof_env.env": "uavspoof_env.views.pettingzoo_env",
    "uavspoof_env.features": "uavspoof_env.learning.features",
    "uavspoof_env.gym_envs": "uavspoof_env.views.gymnasium_env",
    "uavspoof_env.gym_vector": "uavspoof_env.views.gymnasium_vector",
    "uavspoof_env.kernel": "uavspoof_env.sim.kernel",
    "uavspoof_env.learning_batch": "uavspoof_env.learning.batch",
    "uavspoof_env.learning_gym": "uavspoof_env.learning.gymnasium_vector",
    "uavspoof_env.learning_vector": "uavspoof_env.learning.sb3_vector",
    "uavspoof_env.normals": "uavspoof_env.sim.normals",
    "uavspoof_env.observation": "uavspoof_env.sim.observation",
    "uavspoof_env.stages": "uavspoof_env.sim.stages",
    "uavspoof_env.task": "uavspoof_env.sim.task",
    "uavspoof_env.vector": "uavspoof_env.views.sb3_vector",
    "uavspoof_env.world": "uavspoof_env.sim.world",
}


def warn(old: str) -> None:
    """The warning an old path gives when it is imported."""
    warnings.warn(
        f"{old} has moved to {MOVED[old]}; import it from there (the old path goes in the next release)",
        FutureWarning,
        stacklevel=3,
    )


class _Aliases(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Resolves an old path to its new module; first in ``sys.meta_path`` so that a submodule of an
    old package path (baselines.detection.flights) is never loaded a second time under the old name."""

    def find_spec(self, name: str, path: Any = None, target: Any = None):
        if name not in MOVED or name in ("baselines", "agents"):  # those two are real packages (the shims)
            return None
        return importlib.util.spec_from_loader(name, self)

    def create_module(self, spec):
        warn(spec.name)
        return importlib.import_module(MOVED[spec.name])

    def exec_module(self, module) -> None:  # the new module is already executed
        pass


def install() -> None:
    """Put the resolver in front of ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Aliases) for f in sys.meta_path):
        sys.meta_path.insert(0, _Aliases())
