"""Environment steps per second during SB3 PPO training: the project's vector env against the
SuperSuit route (``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``), same PPO settings,
same number of agent-environments, alternating rounds in one process. Writes
``results/train_throughput.json`` and ``.md``.

    python benchmarks/train_throughput.py [--worlds 8] [--steps 24576] [--rounds 3]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from _results import section, table, write


def _ppo(env):
    from stable_baselines3 import PPO

    return PPO(
        "MlpPolicy", env, n_steps=256, batch_size=2048, n_epochs=5, policy_kwargs=dict(net_arch=[64, 64]), verbose=0, device="cpu"
    )


def ours(worlds: int, steps: int) -> float:
    from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

    model = _ppo(UAVSpoofVecEnv(n_worlds=worlds, seed=0))
    t0 = time.perf_counter()
    model.learn(steps)
    return steps / (time.perf_counter() - t0)


def supersuit(worlds: int, steps: int) -> float:
    import supersuit as ss

    from uavspoof_env import uav_spoof_v0

    vec = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(uav_spoof_v0.parallel_env()), worlds, num_cpus=0, base_class="stable_baselines3"
    )
    model = _ppo(vec)
    t0 = time.perf_counter()
    model.learn(steps)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=8)
    ap.add_argument("--steps", type=int, default=24576)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    torch.set_num_threads(1)
    a, b = [], []
    for r in range(args.rounds):
        for fn, acc in ((ours, a), (supersuit, b)) if r % 2 == 0 else ((supersuit, b), (ours, a)):
            acc.append(fn(args.worlds, args.steps))
        print(f"round {r}: ours {a[-1]:,.0f} steps/s, supersuit {b[-1]:,.0f} steps/s", flush=True)
    res = {
        "worlds": args.worlds,
        "agent_envs": 3 * args.worlds,
        "steps_per_round": args.steps,
        "ours": a,
        "supersuit": b,
        "ours_median": float(np.median(a)),
        "supersuit_median": float(np.median(b)),
        "ratio_median": float(np.median(np.array(a) / np.array(b))),
        "algorithm": "PPO n_steps=256 batch 2048 5 epochs [64,64]",
    }
    write("train_throughput", res, render)


def render(data: dict) -> str:
    """``train_throughput.md`` from ``train_throughput.json``."""
    cmd = f"python benchmarks/train_throughput.py --worlds {data['worlds']} --steps {data['steps_per_round']} --rounds {len(data['ours'])}"
    return section(
        "train_throughput",
        f"The same SB3 PPO ({data['algorithm']}) on {data['agent_envs']} agent-environments, through the project's vector "
        f"env and through the SuperSuit route, {data['steps_per_round']:,} agent-steps a round, alternating rounds; "
        "agent-steps per second of the whole training loop, PPO's update included.",
        cmd,
        data.get("machine"),
        table(
            ["route", "agent-steps/s (median of rounds)"],
            [
                ["`uavspoof_env.views.sb3_vector.UAVSpoofVecEnv`", f"{data['ours_median']:,.0f}"],
                ["SuperSuit", f"{data['supersuit_median']:,.0f}"],
                ["ratio (median of per-round ratios)", f"{data['ratio_median']:.1f}x"],
            ],
        ),
    )


if __name__ == "__main__":
    main()
