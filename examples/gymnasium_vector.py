"""Gymnasium vector envs: ``gymnasium.make_vec`` in its three modes, and a wrapper stack.

    pip install -e .
    python examples/gymnasium_vector.py --steps 300

Both ids register a native vector env (``vector_entry_point``): one batched world, every world one
sub-environment with the single env's spaces, stepped by one compiled call. ``"sync"`` and
``"async"`` are Gymnasium's own vectorizers over copies of the single env; all three fly the same
kind of episode. The ``"uavspoof_env:"`` prefix imports the package that registers the ids, so the
same line works in a process (a Ray or subprocess worker) that never imported it.

Autoreset is Gymnasium's default, ``NEXT_STEP``: the step after an episode ends returns the reset
observation (reward 0), which is what ``NormalizeObservation`` and the other observation wrappers
require and what ``RecordEpisodeStatistics`` counts correctly on gymnasium 1.2.2 and 1.4.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import vector as wrappers

ID = "uavspoof_env:UAVSpoof-Centralized-v0"


def run(env: gym.vector.VectorEnv, steps: int, seed: int = 0) -> float:
    """Random actions for ``steps`` steps; the mean reward per sub-env and step."""
    env.action_space.seed(seed)
    env.reset(seed=seed)
    total = 0.0
    for _ in range(steps):
        total += float(np.mean(env.step(env.action_space.sample())[1]))
    return total / steps


def modes(steps: int, num_envs: int = 4, max_steps: int = 50) -> dict[str, str]:
    """One short random run in each ``vectorization_mode``."""
    out = {}
    for mode in ("vector_entry_point", "sync", "async"):
        env = gym.make_vec(ID, num_envs=num_envs, vectorization_mode=mode, max_steps=max_steps)
        try:
            out[mode] = f"{type(env).__name__}: {env.num_envs} envs, mean reward {run(env, steps):.3f}"
        finally:
            env.close()
    return out


def wrapped(steps: int, num_envs: int = 64, max_steps: int = 50):
    """The native vector env under the usual training stack, after ``steps`` random steps:
    ``(RecordEpisodeStatistics, NormalizeObservation)`` layers of it."""
    env = gym.make_vec(ID, num_envs=num_envs, vectorization_mode="vector_entry_point", max_steps=max_steps)
    env = norm = wrappers.NormalizeObservation(wrappers.ClipAction(env))
    env = wrappers.RecordEpisodeStatistics(wrappers.NormalizeReward(env, gamma=0.99))
    run(env, steps)
    return env, norm


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300, help="steps per run (default: %(default)s)")
    args = ap.parse_args(argv)
    for mode, line in modes(args.steps).items():
        print(f"{mode:>18}: {line}")
    stats, norm = wrapped(args.steps)
    print(
        f"{'wrapper stack':>18}: {stats.episode_count} episodes, lengths {sorted({int(n) for n in stats.length_queue})}, "
        f"running observation mean |m| = {float(np.abs(norm.obs_rms.mean).mean()):.1f}"
    )


if __name__ == "__main__":
    main()
