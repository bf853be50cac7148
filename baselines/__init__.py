"""Scripted policies: the paper's bi-level controller and its comparison policies.

>>> import baselines
>>> policy = baselines.make_policy("bilevel", env)
>>> policy.reset(seed=0); actions = policy.act(observations)
"""

from __future__ import annotations

from baselines.policy import Policy


def _bilevel(env, **kw):
    from baselines.bilevel import BiLevel  # imports casadi

    return BiLevel(env, **kw)


def _scripted(name):
    def make(env, **kw):
        from baselines import scripted

        return {"pd_only": scripted.PDOnly, "pd_detect": scripted.PDDetect}[name](env, **kw)

    return make


POLICIES = {"bilevel": _bilevel, "pd_only": _scripted("pd_only"), "pd_detect": _scripted("pd_detect")}


def make_policy(name: str, env, **kwargs) -> Policy:
    """A scripted policy by name: ``bilevel``, ``pd_only`` or ``pd_detect``."""
    if name not in POLICIES:
        raise ValueError(f"policy: unknown policy {name!r}; choose from {sorted(POLICIES)}")
    return POLICIES[name](env, **kwargs)


__all__ = ["POLICIES", "Policy", "make_policy"]
