"""Soak: the Gymnasium vector env for millions of agent-steps on random missions, resampled at
every reset (short step limits, so worlds reset often), with random actions slightly beyond the
action box. Reports memory at the start and the end, NaN/inf counts in observations and
rewards, the covariance ``P`` of every UAV checked positive definite, and exceptions. Results are
rewritten every ``--report-every`` steps, so an interruption keeps them.

    python benchmarks/soak.py [--agent-steps 10000000] [--worlds 256] [--seed 0]
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import time
import traceback

import numpy as np
from _results import section, table, write

from uavspoof_env.config import random_scenario
from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize() / 2**20


def sampler(rng: np.random.Generator):
    mission = random_scenario(int(rng.integers(0, 2**32)), num_agents=3)
    return dataclasses.replace(mission, max_steps=int(rng.integers(100, 600)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--agent-steps", type=int, default=10_000_000)
    ap.add_argument("--worlds", type=int, default=256)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--report-every", type=int, default=1000, help="steps between result writes")
    ap.add_argument("--check-every", type=int, default=10, help="steps between checks of every UAV's P")
    args = ap.parse_args()
    env = UAVSpoofVectorEnv(n_worlds=args.worlds, scenario=sampler(np.random.default_rng(args.seed)), scenario_sampler=sampler)
    rng = np.random.default_rng(args.seed + 1)
    obs, _ = env.reset(seed=args.seed)
    stats = {"steps": 0, "agent_steps": 0, "episodes": 0, "nonfinite_obs": 0, "nonfinite_reward": 0}
    stats |= {"P_checks": 0, "P_not_pd": 0, "min_P_eigenvalue": float("inf"), "exceptions": []}
    t0 = time.perf_counter()
    rss_start = None

    def report(final: bool = False) -> None:
        s = stats | {"rss_start_mb": rss_start, "rss_now_mb": rss_mb(), "wall_s": time.perf_counter() - t0}
        s["agent_steps_per_s"] = s["agent_steps"] / max(s["wall_s"], 1e-9)
        data = {"args": vars(args), "result": s}
        write("soak", data, render)

    while stats["agent_steps"] < args.agent_steps:
        actions = rng.uniform(-1.1, 1.1, env.action_space.shape)
        try:
            obs, rew, term, trunc, _ = env.step(actions)
        except Exception:  # counted and reported: the soak goes on from a fresh reset
            stats["exceptions"].append(traceback.format_exc(limit=3))
            obs, _ = env.reset()
            continue
        stats["steps"] += 1
        stats["agent_steps"] += env.num_envs
        stats["episodes"] += int(np.count_nonzero(term | trunc)) // 3
        stats["nonfinite_obs"] += int(np.count_nonzero(~np.isfinite(obs)))
        stats["nonfinite_reward"] += int(np.count_nonzero(~np.isfinite(rew)))
        if stats["steps"] == 100:
            rss_start = rss_mb()  # after the compile and the first buffers
        if stats["steps"] % args.check_every == 0:
            eig = np.linalg.eigvalsh(env.batch.world.P.reshape(-1, 4, 4))
            stats["P_checks"] += eig.shape[0]
            stats["P_not_pd"] += int(np.count_nonzero(eig[:, 0] <= 0.0))
            stats["min_P_eigenvalue"] = min(stats["min_P_eigenvalue"], float(eig[:, 0].min()))
        if stats["steps"] % args.report_every == 0:
            report()
    report(final=True)


def render(data: dict) -> str:
    """``soak.md`` from ``soak.json`` (finished once its agent-steps reach ``--agent-steps``)."""
    a, r = data["args"], data["result"]
    done = r["agent_steps"] >= a["agent_steps"]
    rss = "-" if r["rss_start_mb"] is None else f"{r['rss_start_mb']:.0f} / {r['rss_now_mb']:.0f}"
    row = [f"{r['agent_steps']:,}", f"{r['episodes']:,}", rss, f"{r['nonfinite_obs']} / {r['nonfinite_reward']}",
           f"{r['P_checks']:,}", r["P_not_pd"], f"{r['min_P_eigenvalue']:.3g}", len(r["exceptions"]), f"{r['wall_s']:.0f}"]  # fmt: skip
    return section(
        "soak",
        f"The Gymnasium vector env ({a['worlds']} worlds of 3 UAVs, next-step autoreset) on random missions resampled at "
        "every reset with step limits of 100-600, random actions up to 1.1 times the action box, `P` of every UAV "
        f"checked every {a['check_every']} steps; {'finished' if done else 'in progress'}.",
        f"python benchmarks/soak.py --agent-steps {a['agent_steps']} --worlds {a['worlds']} --seed {a['seed']}",
        data.get("machine"),
        table(
            ["agent-steps", "episodes", "RSS start / end (MB)", "non-finite obs / rewards", "P checks (UAV-steps)",
             "P not positive definite", "min eigenvalue of P", "exceptions", "wall (s)"],
            [row],
        ),
    )  # fmt: skip


if __name__ == "__main__":
    main()
