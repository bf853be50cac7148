"""Tianshou: PPO on the centralised id over ``SubprocVectorEnv``, and its ``PettingZooEnv`` wrapper on the AEC env.

    pip install -e ".[clients]" torch==2.13.0   # torch pinned on the same line (docs/integrations.md#install)
    python examples/tianshou_ppo.py --steps 2000

1. ``UAVSpoof-Centralized-v0`` (one agent flies every UAV) in ``SubprocVectorEnv`` workers. A
   spawned worker (macOS and Windows by default, ``--context spawn`` here) is a fresh process that
   never imported the package, so the id is given as ``"uavspoof_env:UAVSpoof-Centralized-v0"``
   (Gymnasium imports the module, which registers the ids).
2. ``tianshou.env.PettingZooEnv`` over the AEC env ``uav_spoof_v0.env()``, one PPO per UAV under
   ``MultiAgentOnPolicyAlgorithm``. Observations reach each algorithm as ``{"agent_id", "obs"}``
   (no ``mask``: the actions are continuous).
"""

from __future__ import annotations

import argparse
from functools import partial

import gymnasium as gym
import numpy as np
import torch
from tianshou.algorithm import PPO
from tianshou.algorithm.modelfree.reinforce import ProbabilisticActorPolicy
from tianshou.algorithm.multiagent.marl import MultiAgentOnPolicyAlgorithm
from tianshou.algorithm.optim import AdamOptimizerFactory
from tianshou.data import Collector, CollectStats, VectorReplayBuffer
from tianshou.env import DummyVectorEnv, PettingZooEnv, SubprocVectorEnv
from tianshou.trainer import OnPolicyTrainerParams
from tianshou.utils.logger.logger_base import LazyLogger
from tianshou.utils.net.common import Net
from tianshou.utils.net.continuous import ContinuousActorProbabilistic, ContinuousCritic
from torch.distributions import Independent, Normal

ENV_ID = "uavspoof_env:UAVSpoof-Centralized-v0"  # the "module:id" form works in any process


class RecordingLogger(LazyLogger):
    """Keeps every update's statistics (the losses) in ``self.updates``."""

    def __init__(self) -> None:
        super().__init__()
        self.update_interval = 1
        self.updates: list[dict] = []

    def write(self, step_type: str, step: int, data: dict) -> None:
        if step_type.startswith("update"):
            self.updates.append(dict(data))


def last_losses(logger: RecordingLogger) -> dict[str, float]:
    """The total PPO loss of the last update, per learner (``"loss"``, or ``"uav_0/loss"``, ... for the multi-agent one)."""
    smoothed = logger.updates[-1]["smoothed_loss"] if logger.updates else {}
    return {k: float(v) for k, v in smoothed.items() if k == "loss" or k.endswith("/loss")}


def _gaussian(loc_scale):
    loc, scale = loc_scale
    return Independent(Normal(loc, scale), 1)


def make_ppo(obs_space: gym.spaces.Box, act_space: gym.spaces.Box, hidden=(64, 64), lr: float = 3e-4) -> PPO:
    actor = ContinuousActorProbabilistic(
        preprocess_net=Net(state_shape=obs_space.shape, hidden_sizes=list(hidden)), action_shape=act_space.shape, unbounded=True
    )
    critic = ContinuousCritic(preprocess_net=Net(state_shape=obs_space.shape, hidden_sizes=list(hidden)))
    # the action space is already [-1, 1]: clip the Gaussian sample, no rescaling
    policy = ProbabilisticActorPolicy(
        actor=actor, dist_fn=_gaussian, action_space=act_space, action_scaling=False, action_bound_method="clip"
    )
    return PPO(policy=policy, critic=critic, optim=AdamOptimizerFactory(lr=lr), gae_lambda=0.95, gamma=0.99)


def _train(algorithm, train_envs, steps: int, batch_size: int, logger: RecordingLogger):
    collector = Collector[CollectStats](algorithm, train_envs, VectorReplayBuffer(steps, len(train_envs)))
    return algorithm.run_training(
        OnPolicyTrainerParams(
            training_collector=collector,
            test_collector=None,
            max_epochs=1,
            epoch_num_steps=steps,
            collection_step_num_env_steps=steps // 2,  # two collect-and-update rounds
            update_step_num_repetitions=2,
            batch_size=batch_size,
            test_in_training=False,
            logger=logger,
            show_progress=False,
        )
    )


def centralised_ppo(steps: int = 2000, seed: int = 0, n_envs: int = 2, max_steps: int = 200, context: str | None = None):
    """PPO on the centralised id, ``n_envs`` subprocess workers (``context``: ``"fork"``, ``"spawn"``
    or the platform's default)."""
    np.random.seed(seed)
    torch.manual_seed(seed)
    # a partial of gym.make, not a lambda of this file: a spawned worker then imports gymnasium, not this script
    train_envs = SubprocVectorEnv([partial(gym.make, ENV_ID, max_steps=max_steps)] * n_envs, context=context)
    train_envs.seed(seed)
    probe = gym.make(ENV_ID, max_steps=max_steps)
    algorithm = make_ppo(probe.observation_space, probe.action_space)
    logger = RecordingLogger()
    try:
        result = _train(algorithm, train_envs, steps, 256, logger)
    finally:
        train_envs.close()
    print(
        f"centralised PPO (SubprocVectorEnv x{n_envs}): {result.train_step} env-steps, {result.update_step} updates, last losses {last_losses(logger)}"
    )
    return result, logger, algorithm


def pettingzoo_ppo(steps: int = 1500, seed: int = 0, max_steps: int = 100):
    """One PPO per UAV through Tianshou's PettingZoo wrapper on the AEC env."""
    from uavspoof_env import uav_spoof_v0

    def make():
        return PettingZooEnv(uav_spoof_v0.env(max_steps=max_steps))

    np.random.seed(seed)
    torch.manual_seed(seed)
    env = make()
    marl = MultiAgentOnPolicyAlgorithm(
        algorithms=[make_ppo(env.observation_space, env.action_space) for _ in env.agents], env=env
    )
    train_envs = DummyVectorEnv([make])
    train_envs.seed(seed)
    logger = RecordingLogger()
    result = _train(marl, train_envs, steps, 128, logger)
    print(
        f"PettingZooEnv(AEC), {len(env.agents)} PPO learners: {result.train_step} agent-turns, {result.update_step} updates, last losses {last_losses(logger)}"
    )
    return result, logger, marl


def main(steps: int = 2000, seed: int = 0, context: str | None = None) -> dict:
    c = centralised_ppo(steps, seed, context=context)
    p = pettingzoo_ppo(steps, seed)
    return {"centralised": c, "pettingzoo": p}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=2000, help="env-steps to train each part for (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="default 0")
    p.add_argument(
        "--context", choices=["fork", "spawn"], default=None, help="start method of the workers (default: the platform's)"
    )
    a = p.parse_args()
    main(a.steps, a.seed, a.context)
