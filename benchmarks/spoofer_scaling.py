"""The world step's cost per agent-step with one spoofer and with several, for teams of up to
1,000 UAVs: random missions on the ring graph (``num_spoofers`` 1 and 3, the same scenario seed),
one world each, random actions, timed in alternating rounds in one process (medians of rounds).

Writes ``results/spoofer_scaling.json`` and ``.md``.
``python benchmarks/spoofer_scaling.py [--sizes 30 300 1000] [--rounds 7] [--steps 300]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from _results import write


def world(n: int, spoofers: int):
    from uavspoof_env import make_scenario
    from uavspoof_env.world import World

    c = make_scenario("random", scenario_seed=1, num_agents=n, graph="ring", num_spoofers=spoofers)
    w = World(c)
    w.seed(0)
    w.reset()
    return w


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[30, 300, 1000])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    rows, table = [], []
    rng = np.random.default_rng(0)
    for n in args.sizes:
        worlds = {k: world(n, k) for k in (1, 3)}
        acts = rng.uniform(-1, 1, (16, 1, n, 3))
        for w in worlds.values():  # compile and warm
            for j in range(20):
                w.step(acts[j % 16])
        times: dict[int, list[float]] = {1: [], 3: []}
        for _ in range(args.rounds):
            for k, w in worlds.items():
                t0 = time.perf_counter()
                for j in range(args.steps):
                    w.step(acts[j % 16])
                times[k].append((time.perf_counter() - t0) / (args.steps * n) * 1e9)
        med = {k: float(np.median(v)) for k, v in times.items()}
        ratio = float(np.median(np.array(times[1]) / np.array(times[3])))
        rows.append({"num_agents": n, "ns_per_agent_step": med, "one_over_three_median_of_rounds": ratio})
        table.append(f"| {n} | {med[1]:.0f} | {med[3]:.0f} | {ratio:.2f}x |")
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    head = [
        "`World.step` per agent-step, random missions on the ring graph with one spoofer and with three (scenario "
        f"seed 1), random actions; medians of {args.rounds} alternating rounds of {args.steps} steps.",
        "",
        "| UAVs | one spoofer (ns per agent-step) | three spoofers (ns per agent-step) | one / three (median of rounds) |",
        "|---|---|---|---|",
    ]
    foot = ["", f"`python benchmarks/spoofer_scaling.py --sizes {' '.join(map(str, args.sizes))} --rounds {args.rounds} "
            f"--steps {args.steps}`, {machine}."]  # fmt: skip
    write("spoofer_scaling", {"rows": rows, "machine": machine, "rounds": args.rounds, "steps": args.steps}, head + table + foot)


if __name__ == "__main__":
    main()
