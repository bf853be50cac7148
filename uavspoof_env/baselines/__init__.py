"""Scripted policies: the paper's bi-level controller and its comparison policies.

>>> from uavspoof_env import baselines
>>> policy = uavspoof_env.baselines.make_policy("bilevel", env)
>>> policy.reset(seed=0); actions = policy.act(observations)

The factories below are also registered by name with the environment (the entry point group
``uavspoof_env.policies`` in ``pyproject.toml``), so ``others="bilevel"`` of
``UAVSpoof-SingleAgent-v0`` and :func:`uavspoof_env.registry.make_policy` find them.
"""

from __future__ import annotations

from typing import Any

from uavspoof_env._lazy import submodules
from uavspoof_env.policy import Policy


def make_bilevel(env: Any, **kw: Any) -> Policy:
    """The paper's bi-level controller (:class:`uavspoof_env.baselines.bilevel.BiLevel`; imports casadi)."""
    from uavspoof_env.baselines.bilevel import BiLevel

    return BiLevel(env, **kw)


def make_pd_only(env: Any, **kw: Any) -> Policy:
    """Coordination and PD on the always-GPS estimate (:class:`uavspoof_env.baselines.scripted.PDOnly`)."""
    from uavspoof_env.baselines.scripted import PDOnly

    return PDOnly(env, **kw)


def make_pd_detect(env: Any, **kw: Any) -> Policy:
    """Coordination with the attack term and PD on the resilient estimate (:class:`uavspoof_env.baselines.scripted.PDDetect`)."""
    from uavspoof_env.baselines.scripted import PDDetect

    return PDDetect(env, **kw)


POLICIES = {"bilevel": make_bilevel, "pd_only": make_pd_only, "pd_detect": make_pd_detect}


def make_policy(name: str, env: Any, **kwargs: Any) -> Policy:
    """A scripted policy by name: ``bilevel``, ``pd_only`` or ``pd_detect`` (any other name
    registered with :mod:`uavspoof_env.registry` too)."""
    if name in POLICIES:
        return POLICIES[name](env, **kwargs)
    from uavspoof_env import registry

    return registry.make_policy(name, env, **kwargs)


__getattr__ = submodules(__name__)

__all__ = ["POLICIES", "Policy", "make_bilevel", "make_pd_detect", "make_pd_only", "make_policy"]
