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
from _results import section, table, write


def world(n: int, spoofers: int):
    from uavspoof_env import make_scenario
    from uavspoof_env.sim.world import World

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
    rows = []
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
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    data = {"rows": rows, "machine": machine, "rounds": args.rounds, "steps": args.steps}
    write("spoofer_scaling", data, render)


def render(data: dict) -> str:
    """``spoofer_scaling.md`` from ``spoofer_scaling.json``."""
    rows = [
        [r["num_agents"], f"{r['ns_per_agent_step']['1']:.0f}", f"{r['ns_per_agent_step']['3']:.0f}",
         f"{r['one_over_three_median_of_rounds']:.2f}x"]
        for r in data["rows"]
    ]  # fmt: skip
    sizes = " ".join(str(r["num_agents"]) for r in data["rows"])
    return section(
        "spoofer_scaling",
        "`World.step` per agent-step with one spoofer and with three: random missions on the ring graph (scenario seed "
        f"1), one world, random actions; medians of {data['rounds']} alternating rounds of {data['steps']} steps in one "
        "process. The cost per agent-step still falls with the team as with one spoofer.",
        f"python benchmarks/spoofer_scaling.py --sizes {sizes} --rounds {data['rounds']} --steps {data['steps']}",
        data.get("machine"),
        table(
            ["UAVs", "one spoofer (ns per agent-step)", "three spoofers (ns per agent-step)", "one / three (median of rounds)"],
            rows,
        ),
    )


if __name__ == "__main__":
    main()
