"""Evaluation speed: the held-out suite flown one episode at a time through the PettingZoo API
(:func:`uavspoof_env.harness.rollout.run_episode`, what ``uavspoof evaluate`` did) and as batched worlds
(:func:`uavspoof_env.harness.batch_rollout.fly_batch`), per policy, in the same process, one core each, the
two paths alternating over rounds. Also checks that both give the same records, and gives the
escape controller's share of ``bilevel``'s batched time (its solves are the floor: they run one
UAV at a time). Writes ``results/evaluate_speed.json`` and ``.md``.

    python benchmarks/evaluate_speed.py [--episodes 100] [--rounds 1] [--policy NAME_OR_RUN_FOLDER ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _results import table, write

ROOT = Path(__file__).resolve().parent.parent
POLICIES = (
    "pd_only",
    "pd_detect",
    "bilevel",
    "reference/learning/ppo/seed_0",  # SB3 PPO, end to end
    "reference/learning/mappo/seed_0",  # BenchMARL MAPPO, end to end
    "reference/learning/ppo_paired/seed_100",  # SB3 PPO over bilevel (the headline row)
)


def _same(a: list[dict], b: list[dict]) -> bool:
    def strip(r):
        return {k: v for k, v in r.items() if k not in ("wall_s", "policy_stats")}

    return all(strip(x) == strip(y) for x, y in zip(a, b))


def per_episode(policy: str, missions: list[dict]) -> tuple[float, list[dict]]:
    from uavspoof_env import uav_spoof_v0
    from uavspoof_env.agents.evaluate import _make
    from uavspoof_env.harness.rollout import run_episode

    t0, out = time.perf_counter(), []
    for m in missions:
        env = uav_spoof_v0.parallel_env(scenario=m["scenario"], **m["overrides"])
        out.append(run_episode(env, _make(policy, env), m["seed"]))
    return time.perf_counter() - t0, out


def batched(policy: str, missions: list[dict]) -> tuple[float, list[dict], float]:
    """Wall time, records, and the escape solves' time (``bilevel`` and policies flown over it)."""
    from uavspoof_env.agents.evaluate import _make
    from uavspoof_env.harness.batch_rollout import fly_batch
    from uavspoof_env.sim.batch import scenario_config

    built: list = []

    def make(env):
        built.append(_make(policy, env))
        return built[-1]

    configs = [scenario_config(m["scenario"], m["overrides"]) for m in missions]
    t0 = time.perf_counter()
    out = fly_batch(configs, [m["seed"] for m in missions], make)
    wall = time.perf_counter() - t0
    esc = 0.0
    for p in built:
        base = getattr(p, "base", None) or p
        esc += float(np.sum(getattr(base, "solve_times", [])))
    return wall, out, esc


def main() -> None:
    import torch

    from uavspoof_env.agents.evaluate import suite_missions

    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--policy", nargs="+", default=list(POLICIES))
    args = ap.parse_args()
    torch.set_num_threads(1)
    missions = suite_missions("heldout", args.episodes)
    policies = [p if p in ("pd_only", "pd_detect", "bilevel") else str(ROOT / p) for p in args.policy]
    batched(policies[0], missions[:2])  # compile the kernel (and build the ESC programs) before timing
    res: dict[str, dict] = {}
    for name, policy in zip(args.policy, policies):
        runs: dict[str, list] = {"per_episode_s": [], "batched_s": [], "esc_s": []}
        same = True
        for r in range(args.rounds):
            order = ("one", "batch") if r % 2 == 0 else ("batch", "one")
            for path in order:
                if path == "one":
                    wall, one = per_episode(policy, missions)
                    runs["per_episode_s"].append(wall)
                else:
                    wall, many, esc = batched(policy, missions)
                    runs["batched_s"].append(wall)
                    runs["esc_s"].append(esc)
            same &= _same(one, many)
        steps = sum(rec["steps"] * len(rec["arrival_step"]) for rec in many)
        one_s, batch_s, esc_s = (float(np.median(runs[k])) for k in ("per_episode_s", "batched_s", "esc_s"))
        res[name] = {
            "agent_steps": steps,
            "per_episode_s": one_s,
            "batched_s": batch_s,
            "speed_up": one_s / batch_s,
            "esc_share_of_batched": esc_s / batch_s,
            "records_equal": same,
            "runs": runs,
        }
        print(name, res[name], flush=True)
    meta = {
        "command": "python benchmarks/evaluate_speed.py " + " ".join(sys.argv[1:]),
        "suite": "heldout",
        "episodes": args.episodes,
    }
    data = {"meta": meta, "results": res}
    write("evaluate_speed", data, render)


def render(data: dict) -> str:
    """``evaluate_speed.md`` from ``evaluate_speed.json``: the table alone (the performance page
    describes the run around it)."""
    rows = [
        [f"`{name}`", f"{r['agent_steps']:,}", f"{r['per_episode_s']:.1f}", f"{r['batched_s']:.1f}", f"{r['speed_up']:.1f}x",
         f"{r['esc_share_of_batched']:.0%}" if r["esc_share_of_batched"] else "-", "yes" if r["records_equal"] else "NO"]
        for name, r in data["results"].items()
    ]  # fmt: skip
    header = [
        "policy",
        "agent-steps",
        "per episode (s)",
        "batched (s)",
        "speed-up",
        "ESC solves' share of batched",
        "records equal",
    ]
    return table(header, rows) + "\n"


if __name__ == "__main__":
    main()
