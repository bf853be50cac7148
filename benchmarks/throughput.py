"""Throughput of the environment against its peers, all measured in one process, in rounds.

- PettingZoo env (3 agents, random actions) against mpe2 ``simple_spread_v3`` (3 agents,
  continuous actions), both through the parallel API.
- The project's vector envs over one batched world (the Gymnasium ``VectorEnv`` and the SB3
  ``VecEnv``, which must build a list of per-UAV info dicts) at 1, 32 and 1024 worlds against VMAS
  ``simple_spread`` (3 agents) on the CPU with the same numbers of environments.

Rounds alternate the contestants so that machine noise hits both; medians are reported, and each
ratio is the median of the per-round ratios. Writes ``results/throughput.json`` and ``.md``.

    python benchmarks/throughput.py [--seconds 1.0] [--rounds 5]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "results"


def _timed(step, reset, seconds: float) -> float:
    """Steps per second of ``step`` over about ``seconds`` (calls ``reset`` when it returns True)."""
    reset()
    n, t0 = 0, time.perf_counter()
    while True:
        for _ in range(50):
            if step():
                reset()
        n += 50
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


def ours_parallel(seconds: float) -> float:
    from uavspoof_env import uav_spoof_v0

    env = uav_spoof_v0.parallel_env()
    acts = np.random.default_rng(0).uniform(-1, 1, (4096, 3, 3)).astype(np.float32)
    i = [0]

    def step():
        a = acts[i[0] % 4096]
        i[0] += 1
        _, _, term, trunc, _ = env.step({ag: a[j] for j, ag in enumerate(env.possible_agents)})
        return not env.agents

    return _timed(step, lambda: env.reset(seed=0), seconds)


def mpe2_parallel(seconds: float) -> float:
    from mpe2 import simple_spread_v3

    env = simple_spread_v3.parallel_env(N=3, continuous_actions=True, max_cycles=10**9)
    acts = np.random.default_rng(0).uniform(0, 1, (4096, 3, 5)).astype(np.float32)
    i = [0]

    def step():
        a = acts[i[0] % 4096]
        i[0] += 1
        env.step({ag: a[j] for j, ag in enumerate(env.possible_agents)})
        return not env.agents

    return _timed(step, lambda: env.reset(seed=0), seconds)


def ours_vector(n_worlds: int, seconds: float, kind: str = "gym") -> float:
    if kind == "gym":
        from uavspoof_env.gym_vector import UAVSpoofVectorEnv

        vec = UAVSpoofVectorEnv(n_worlds=n_worlds, seed=0)
        reset = lambda: vec.reset(seed=0)  # noqa: E731
    else:
        from uavspoof_env.vector import UAVSpoofVecEnv

        vec = UAVSpoofVecEnv(n_worlds=n_worlds, seed=0)
        reset = vec.reset
    acts = np.random.default_rng(0).uniform(-1, 1, (16, vec.num_envs, 3)).astype(np.float32)
    i = [0]

    def step():
        vec.step(acts[i[0] % 16])
        i[0] += 1
        return False  # auto-resets inside

    return _timed(step, reset, seconds) * n_worlds


def vmas_vector(n_envs: int, seconds: float) -> float:
    import torch
    import vmas

    torch.set_num_threads(1)
    env = vmas.make_env("simple_spread", num_envs=n_envs, device="cpu", continuous_actions=True, n_agents=3, seed=0)
    acts = [[torch.rand(n_envs, 2) * 2 - 1 for _ in range(3)] for _ in range(16)]
    i = [0]

    def step():
        env.step(acts[i[0] % 16])
        i[0] += 1
        return False

    return _timed(step, env.reset, seconds) * n_envs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=1.0, help="per measurement")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 32, 1024])
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    torch.set_num_threads(1)  # both contestants single-threaded numpy/torch on this 2-core machine
    # each case: contestants measured in turn (order reversed every other round); the peer is last
    cases = {"parallel": {"ours": ours_parallel, "peer": mpe2_parallel}}
    for n in args.counts:
        cases[f"vector_{n}"] = {
            "ours": lambda s, n=n: ours_vector(n, s, "gym"),
            "ours_sb3": lambda s, n=n: ours_vector(n, s, "sb3"),
            "peer": lambda s, n=n: vmas_vector(n, s),
        }
    runs: dict[str, dict[str, list[float]]] = {k: {name: [] for name in c} for k, c in cases.items()}
    for r in range(args.rounds):
        for key, contestants in cases.items():
            names = list(contestants) if r % 2 == 0 else list(contestants)[::-1]
            for name in names:
                runs[key][name].append(contestants[name](args.seconds))
            line = ", ".join(f"{name} {runs[key][name][-1]:,.0f}" for name in contestants)
            print(f"round {r} {key} (env-steps/s): {line}", flush=True)
            _write(runs, args)  # an interruption keeps the finished rounds


def _write(runs, args) -> None:
    rows = {}
    table = [
        "| case | ours env-steps/s | ours agent-steps/s | peer | peer env-steps/s | ratio (median of rounds) |",
        "|---|---|---|---|---|---|",
    ]
    for key, r in runs.items():
        n = len(r["peer"])
        if not n:
            continue
        peer = np.array(r["peer"][:n])
        rows[key] = {"peer": r["peer"], "peer_median": float(np.median(peer))}
        for name in (k for k in r if k != "peer"):
            ours = np.array(r[name][:n])
            if len(ours) < n:
                continue
            ratio = float(np.median(ours / peer))
            rows[key][name] = r[name]
            rows[key][f"{name}_median"] = float(np.median(ours))
            rows[key][f"{name}_ratio_median"] = ratio
            if key == "parallel":
                label, peer_name = "PettingZoo parallel env, 1 env", "mpe2 simple_spread_v3"
            else:
                count = key.split("_")[1]
                view = "Gymnasium VectorEnv" if name == "ours" else "SB3 VecEnv"
                label, peer_name = f"{view}, {count} worlds", f"VMAS simple_spread ({count} envs)"
            o = float(np.median(ours))
            table.append(f"| {label} | {o:,.0f} | {3 * o:,.0f} | {peer_name} | {np.median(peer):,.0f} | {ratio:.2f}x |")
    meta = {
        "command": "python benchmarks/throughput.py " + " ".join(f"--{k} {v}" for k, v in vars(args).items() if k != "counts"),
        "machine": platform.platform(),
        "processor": platform.processor(),
        "python": platform.python_version(),
        "seconds_per_measurement": args.seconds,
        "rounds": max(len(r["peer"]) for r in runs.values()),
        "agents": 3,
        "actions": "uniform random, pre-generated",
    }
    OUT.mkdir(exist_ok=True)
    (OUT / "throughput.json").write_text(json.dumps({"meta": meta, "results": rows}, indent=2))
    (OUT / "throughput.md").write_text("\n".join(table) + "\n")


if __name__ == "__main__":
    main()
