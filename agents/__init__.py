"""Learned policies (stable-baselines3): training, loading and evaluation. Imports torch.

>>> policy = agents.load_policy("docs/models/ppo_end_to_end", env)
"""

from agents.policy import LearnedPolicy, load_policy

__all__ = ["LearnedPolicy", "load_policy"]
