"""Cost per agent-step of the PettingZoo env against team size (ring graph, random missions), with
Python's cyclic garbage collector on (the default) and off, and the time the collector spends per
step (``gc.callbacks``). At a thousand agents the API builds a thousand info dicts per step, and
the collector's full passes over every tracked object of the process are what grows; the env's own
work stays flat. Medians of rounds, sizes alternating. Writes ``results/team_size.json`` and ``.md``.

    python benchmarks/team_size.py [--sizes 30 100 300 1000] [--rounds 3] [--seconds 1]
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
from _results import section, table, write


class _GCTimer:
    def __init__(self):
        self.seconds, self.full, self._t0 = 0.0, 0, 0.0

    def __call__(self, phase, info):
        if phase == "start":
            self._t0 = time.perf_counter()
        else:
            self.seconds += time.perf_counter() - self._t0
            self.full += info["generation"] == 2


def measure(env, dicts, seconds: float, collector: bool) -> tuple[float, float, int]:
    """(µs per agent-step, µs of garbage collection per agent-step, full collections per 1000 steps)."""
    timer = _GCTimer()
    gc.callbacks.append(timer)
    if not collector:
        gc.disable()
    try:
        env.reset(seed=0)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            env.step(dicts[n % len(dicts)])
            n += 1
            if not env.agents:
                env.reset(seed=0)
        wall = time.perf_counter() - t0
    finally:
        gc.enable()
        gc.callbacks.remove(timer)
    per = 1e6 / (n * env.num_agents)
    return wall * per, timer.seconds * per, round(1000 * timer.full / n, 1)


def main() -> None:
    from uavspoof_env import uav_spoof_v0

    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=1.0)
    args = ap.parse_args()
    envs = {}
    for n in args.sizes:
        env = uav_spoof_v0.parallel_env(scenario="random", scenario_seed=0, num_agents=n, graph="ring")
        acts = np.random.default_rng(0).uniform(-1, 1, (8, n, 3)).astype(np.float32)
        envs[n] = (env, [dict(zip(env.possible_agents, a)) for a in acts])
        env.reset(seed=0)
        env.step(envs[n][1][0])
    runs: dict[str, list] = {}
    for r in range(args.rounds):
        for n in args.sizes if r % 2 == 0 else args.sizes[::-1]:
            for collector in (True, False):
                runs.setdefault(f"{n}/{'on' if collector else 'off'}", []).append(measure(*envs[n], args.seconds, collector))
    res = {}
    med = lambda key, j: float(np.median([x[j] for x in runs[key]]))  # noqa: E731
    for n in args.sizes:
        on, gc_us, full, off = med(f"{n}/on", 0), med(f"{n}/on", 1), med(f"{n}/on", 2), med(f"{n}/off", 0)
        res[n] = {"on_us": on, "gc_us": gc_us, "full_per_1000_steps": full, "off_us": off}
    import sys

    meta = {"command": "python benchmarks/team_size.py " + " ".join(sys.argv[1:]), "tracked_objects": len(gc.get_objects())}
    data = {"meta": meta, "results": res, "runs": runs}
    write("team_size", data, render)


def render(data: dict) -> str:
    """``team_size.md`` from ``team_size.json``: each size against the first."""
    res = data["results"]
    base = next(iter(res))
    on0, off0 = res[base]["on_us"], res[base]["off_us"]
    rows = [
        [n, f"{q['on_us']:.2f}", f"{q['gc_us']:.2f}", f"{q['full_per_1000_steps']:.1f}", f"{q['off_us']:.2f}",
         f"{q['on_us'] / on0:.2f}x", f"{q['off_us'] / off0:.2f}x"]
        for n, q in res.items()
    ]  # fmt: skip
    return section(
        "team_size",
        "The PettingZoo env on a ring, cost per agent-step with CPython's cyclic garbage collector on and off, and the "
        "collector's own time (`gc.callbacks`); medians of rounds, sizes alternating.",
        data["meta"]["command"],
        data["meta"].get("machine"),
        table(
            ["agents", "µs per agent-step, collector on", "of which garbage collection", "full collections per 1000 steps",
             "µs per agent-step, collector off", f"on / N={base}", f"off / N={base}"],
            rows,
        ),
    )  # fmt: skip


if __name__ == "__main__":
    main()
