"""Start-up cost of the compiled step, each in a new process: ``import uavspoof_env``, the first
step with an empty numba cache (the cold compile), and the first step once the cache exists.
Medians of ``--repeats`` processes. Writes ``results/startup.json`` and ``.md``.

    python benchmarks/startup.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile

from _results import section, table, write

PROBE = """
import time
t0 = time.perf_counter()
import uavspoof_env
t1 = time.perf_counter()
import numpy as np
from uavspoof_env import uav_spoof_v0
env = uav_spoof_v0.parallel_env()
env.reset(seed=0)
t2 = time.perf_counter()
env.step({a: np.zeros(3) for a in env.agents})
t3 = time.perf_counter()
env.step({a: np.zeros(3) for a in env.agents})
t4 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3)
"""


def probe(cache_dir: str) -> list[float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, check=True, capture_output=True, text=True).stdout
    return [float(x) for x in out.split()]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cold, warm = [], []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as d:
            cold.append(probe(d))  # empty cache: reset and the first step compile
            warm.append(probe(d))  # the cache now exists
    names = ["import uavspoof_env", "make env + reset", "first step", "second step"]
    med = lambda runs, j: statistics.median(r[j] for r in runs)  # noqa: E731
    res = {name: {"cold_s": med(cold, j), "cached_s": med(warm, j)} for j, name in enumerate(names)}
    meta = {"command": "python benchmarks/startup.py --repeats %d" % args.repeats, "repeats": args.repeats, "python": sys.version}
    data = {"meta": meta, "results": res, "cold": cold, "cached": warm}
    write("startup", data, render)


def render(data: dict) -> str:
    """``startup.md`` from ``startup.json``."""
    m = data["meta"]
    return section(
        "startup",
        f"Each stage in a new process, median of {m['repeats']} (the PettingZoo env): with numba's on-disk cache empty, "
        "and with it filled.",
        m["command"],
        f"Python {m['python'].split()[0]} (nothing else)",
        table(
            ["stage (new process)", "empty numba cache (s)", "cache exists (s)"],
            [[k, f"{q['cold_s']:.3f}", f"{q['cached_s']:.3f}"] for k, q in data["results"].items()],
        ),
    )


if __name__ == "__main__":
    main()
