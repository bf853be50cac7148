"""Deprecated: the learned policies and their evaluation are :mod:`uavspoof_env.agents`.

``import agents``, ``agents.load_policy`` and every ``agents.X`` of the earlier layout still work,
as the same modules, with a ``FutureWarning``; this package goes in the next release. The
validation suites stay in ``agents/configs/validation/``: their path is part of the keys of the
committed validation records.
"""

from uavspoof_env import _renamed

_renamed.install()
_renamed.warn("agents")


def __getattr__(name: str):
    import uavspoof_env.agents

    return getattr(uavspoof_env.agents, name)
