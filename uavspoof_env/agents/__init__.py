"""Learned policies (stable-baselines3, BenchMARL, RLlib): training, loading and evaluation.

>>> from uavspoof_env import agents
>>> policy = agents.load_policy("reference/learning/ppo/seed_0", env)

Nothing is imported until used, so ``uavspoof_env.agents.evaluate`` runs the scripted policies on the base
install; learned policies need the ``train`` extra (``pip install -e ".[train]"``), BenchMARL
ones the ``clients`` extra.
"""

from uavspoof_env._lazy import submodules

__all__ = ["LearnedPolicy", "load_policy"]
_submodule = submodules(__name__)


def __getattr__(name: str):
    if name in __all__:
        from uavspoof_env.agents import policy

        return getattr(policy, name)
    return _submodule(name)
