"""Stable-Baselines3: PPO through the native VecEnv, and through the SuperSuit route.

    pip install torch==2.13.0 && pip install -e ".[train]"
    python examples/sb3_ppo.py --steps 2048

Both routes share one policy over every UAV (parameter sharing): each UAV of each world is one
SB3 sub-environment.

1. ``uavspoof_env.views.sb3_vector.UAVSpoofVecEnv``: the batched world itself, one compiled step for all
   worlds (about 2x the training throughput of route 2, docs/performance.md#training-throughput).
2. SuperSuit: ``pettingzoo_env_to_vec_env_v1`` then ``concat_vec_envs_v1(..., base_class="stable_baselines3")``.
   **SuperSuit's SB3 wrapper cannot take** ``PPO(..., seed=...)``: SB3 calls ``env.seed(seed)``,
   which SuperSuit's wrapper forwards to its ``ConcatVecEnv``, which has no ``seed`` method
   (``AttributeError: 'ConcatVecEnv' object has no attribute 'seed'``; SuperSuit 3.11). That is
   SuperSuit's bug. The workaround, :func:`seed_supersuit`: leave ``seed`` out of ``PPO(...)``,
   seed torch/numpy/random with SB3's ``set_random_seed`` and the envs through SuperSuit's own
   ``reset(seed=...)``; later resets continue the seeded streams, so runs repeat exactly.
"""

from __future__ import annotations

import argparse

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecMonitor

from uavspoof_env import uav_spoof_v0
from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

PPO_ARGS = {"n_steps": 128, "batch_size": 128, "n_epochs": 2, "device": "cpu", "verbose": 0}


def native_ppo(steps: int = 2048, seed: int = 0, n_worlds: int = 2, max_steps: int = 200) -> PPO:
    """PPO on the project's SB3 VecEnv: ``n_worlds`` missions of 3 UAVs, so ``3 n_worlds`` sub-envs."""
    env = VecMonitor(UAVSpoofVecEnv(n_worlds=n_worlds, scenario="paper", seed=seed, max_steps=max_steps))
    model = PPO("MlpPolicy", env, seed=seed, **PPO_ARGS)  # seed= works here
    model.learn(steps)
    return model


def supersuit_env(n_copies: int = 2, max_steps: int = 200):
    import supersuit as ss

    vec = ss.pettingzoo_env_to_vec_env_v1(uav_spoof_v0.parallel_env(max_steps=max_steps))
    return ss.concat_vec_envs_v1(vec, n_copies, num_cpus=0, base_class="stable_baselines3")


def seed_supersuit(vec, seed: int) -> None:
    """The workaround for ``PPO(seed=...)`` on SuperSuit's wrapper: seed everything but through ``env.seed``."""
    set_random_seed(seed)  # python, numpy, torch (what PPO(seed=...) does besides env.seed)
    vec.venv.reset(seed=seed)  # SuperSuit's ConcatVecEnv seeds copy i with seed + i
    vec.action_space.seed(seed)


def supersuit_ppo(steps: int = 2048, seed: int = 0, n_copies: int = 2, max_steps: int = 200) -> PPO:
    """PPO through SuperSuit, seeded with the workaround (``PPO(seed=seed)`` would raise)."""
    vec = VecMonitor(supersuit_env(n_copies, max_steps))
    seed_supersuit(vec.venv, seed)
    model = PPO("MlpPolicy", vec, **PPO_ARGS)  # no seed=: SuperSuit's bug, see the module docstring
    model.learn(steps)
    return model


def main(steps: int = 2048, seed: int = 0) -> dict:
    out = {}
    for name, fn in (("native VecEnv", native_ppo), ("SuperSuit", supersuit_ppo)):
        model = fn(steps, seed)
        episodes = [e["r"] for e in model.ep_info_buffer]
        print(
            f"{name}: {model.num_timesteps} agent-steps on {model.n_envs} sub-envs, "
            f"{len(episodes)} episodes ended, mean episode return {np.mean(episodes) if episodes else float('nan'):.2f}"
        )
        out[name] = model
    return out


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=2048, help="agent-steps to train each route for (default 2048)")
    p.add_argument("--seed", type=int, default=0, help="default 0")
    a = p.parse_args()
    main(a.steps, a.seed)
