"""Learned policies (stable-baselines3): training, loading and evaluation.

>>> policy = agents.load_policy("reference/models/ppo_end_to_end", env)

Nothing is imported until used, so ``agents.evaluate`` runs the scripted policies on the base
install; learned policies need the ``train`` extra (``pip install -e ".[train]"``).
"""

__all__ = ["LearnedPolicy", "load_policy"]


def __getattr__(name: str):
    if name in __all__:
        from agents import policy

        return getattr(policy, name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
