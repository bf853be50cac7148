"""Learned policies (stable-baselines3, BenchMARL, RLlib): training, loading and evaluation.

>>> policy = agents.load_policy("reference/learning/ppo/seed_0", env)

Nothing is imported until used, so ``agents.evaluate`` runs the scripted policies on the base
install; learned policies need the ``train`` extra (``pip install -e ".[train]"``), BenchMARL
ones the ``clients`` extra.
"""

__all__ = ["LearnedPolicy", "load_policy"]


def __getattr__(name: str):
    if name in __all__:
        from agents import policy

        return getattr(policy, name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
