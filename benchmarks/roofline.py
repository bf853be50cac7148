"""How close the world step comes to the machine's memory bandwidth: at each ``--worlds`` count,
in one process, the sustained bandwidth of a streaming copy and of a triad over arrays the size of
the world's state (so small counts measure the caches they fit in, large ones main memory), the
bytes the step moves per agent-step, and the step's achieved bandwidth as a fraction of each.

Bytes moved: every array the compiled step reads or writes for the worlds it steps, counted once
per step (read, and once more where it is written back): the state (``fields``, ``flags``,
``counters``, ``zone_uav``, ``zones``, ``k``, ``terminated``), the mission data it reads
(``paths``, ``mission``, ``max_steps``), the actions it reads and the outcomes and observations it
writes. That is the least traffic the step can cause with this layout: a write to a line not in
cache also reads it (write-allocate), and neither the noise stream (drawn in registers) nor the
shared parameters (in cache) are counted. The copy moves ``2 n`` bytes for ``n`` copied and the
triad ``a = b + s c`` ``3 n`` (compiled with numba, one thread, as the step is).

Medians of ``--rounds`` rounds, each the best of a few blocks of steps (the machine is shared).
Writes ``results/roofline.json`` and ``.md``.

    python benchmarks/roofline.py [--worlds 1 32 1024 8192] [--rounds 5]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time

import numba
import numpy as np
from _results import section, table, write

READ_ONLY = ("paths", "mission", "max_steps")  # mission data the step reads
READ_WRITE = ("fields", "flags", "counters", "zone_uav", "zones", "k", "terminated")  # the state it updates


@numba.njit(cache=True)
def _copy(a, b):
    for i in range(a.size):
        a[i] = b[i]


@numba.njit(cache=True)
def _triad(a, b, c, s):
    for i in range(a.size):
        a[i] = b[i] + s * c[i]


def _best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bandwidth(n_bytes: int, repeats: int = 5) -> dict[str, float]:
    """GB/s of the copy and the triad over float64 arrays of ``n_bytes`` each (at least 4 KiB), the
    best of ``repeats`` passes, each pass repeated to last about a millisecond."""
    n = max(512, n_bytes // 8)
    a, b, c = np.zeros(n), np.ones(n), np.full(n, 2.0)
    _copy(a, b)
    _triad(a, b, c, 3.0)
    inner = max(1, int(2e5 // n))

    def copy():
        for _ in range(inner):
            _copy(a, b)

    def triad():
        for _ in range(inner):
            _triad(a, b, c, 3.0)

    return {
        "copy_GBps": 2 * 8 * n * inner / _best_of(copy, repeats) / 1e9,
        "triad_GBps": 3 * 8 * n * inner / _best_of(triad, repeats) / 1e9,
    }


def step_bytes(world, obs: np.ndarray, actions: np.ndarray) -> dict[str, int]:
    """Bytes the step moves, by array (see the module docstring)."""
    from uavspoof_env.sim import kernel

    moved = {name: getattr(world, name).nbytes for name in READ_ONLY}
    moved |= {name: 2 * getattr(world, name).nbytes for name in READ_WRITE}
    moved["actions"] = actions.nbytes
    moved["outcomes"] = len(kernel.OUTCOME_KEYS) * world.E * world.N * 8 + world.E  # out, truncated
    moved["observations"] = obs.nbytes
    return moved


def measure(n_worlds: int, rounds: int) -> dict:
    from uavspoof_env import make_scenario
    from uavspoof_env.sim.world import World

    w = World(make_scenario("paper"), n_worlds=n_worlds)
    w.seed(0)
    w.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, w._action_shape)
    for _ in range(3):
        w.step(actions)
    moved = step_bytes(w, w.observations(), actions)
    total = sum(moved.values())
    agent_steps = n_worlds * w.N
    steps = max(5, 40_000 // agent_steps)
    times, fractions = [], {"copy": [], "triad": []}
    bws = []
    for _ in range(rounds):
        t = _best_of(lambda: [w.step(actions) for _ in range(steps)], 3) / steps
        bw = bandwidth(total)
        achieved = total / t / 1e9
        times.append(t)
        bws.append(bw)
        fractions["copy"].append(achieved / bw["copy_GBps"])
        fractions["triad"].append(achieved / bw["triad_GBps"])
        if w.k.max() > 2000:  # keep the worlds in flight
            w.reset()
    t = statistics.median(times)
    return {
        "worlds": n_worlds,
        "uavs": w.N,
        "bytes_per_step": total,
        "bytes_per_agent_step": total / agent_steps,
        "bytes_by_array": moved,
        "step_us": t * 1e6,
        "ns_per_agent_step": t / agent_steps * 1e9,
        "achieved_GBps": total / t / 1e9,
        "copy_GBps": statistics.median(b["copy_GBps"] for b in bws),
        "triad_GBps": statistics.median(b["triad_GBps"] for b in bws),
        "fraction_of_copy": statistics.median(fractions["copy"]),
        "fraction_of_triad": statistics.median(fractions["triad"]),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, nargs="+", default=[1, 32, 1024, 8192])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    rows = []
    for n in args.worlds:
        rows.append(measure(n, args.rounds))
        print(f"{n} worlds: {rows[-1]['fraction_of_copy']:.2f} of the copy's bandwidth", flush=True)
    machine = f"{platform.machine()}, {platform.processor() or 'unknown processor'}, Python {platform.python_version()}"
    meta = {"command": "python benchmarks/roofline.py " + " ".join(sys.argv[1:]), "machine": machine, "rounds": args.rounds}
    write("roofline", {"meta": meta, "rows": rows}, render)


def render(data: dict) -> str:
    """``roofline.md`` from ``roofline.json``."""
    m = data["meta"]
    body = table(
        ["worlds", "bytes per agent-step", "step (µs)", "ns per agent-step", "achieved (GB/s)", "copy (GB/s)",
         "triad (GB/s)", "fraction of copy", "fraction of triad"],
        [[f"{r['worlds']:,}", f"{r['bytes_per_agent_step']:.0f}", f"{r['step_us']:.1f}", f"{r['ns_per_agent_step']:.1f}",
          f"{r['achieved_GBps']:.2f}", f"{r['copy_GBps']:.1f}", f"{r['triad_GBps']:.1f}", f"{r['fraction_of_copy']:.2f}",
          f"{r['fraction_of_triad']:.2f}"] for r in data["rows"]],
    )  # fmt: skip
    return section(
        "roofline",
        f"The `paper` world step (`World.step`, 3 UAVs a world, one thread) against the machine's memory bandwidth in "
        f"the same process: the bytes the step moves (the state it reads and writes back, the mission data and actions "
        f"it reads, the outcomes and observations it writes, each counted once), its achieved bandwidth, and a numba "
        f"copy and triad over arrays of the same total size (so 1 and 32 worlds measure the caches, 8,192 main "
        f"memory). Medians of {m['rounds']} rounds.",
        m["command"],
        m.get("machine"),
        body,
    )


if __name__ == "__main__":
    main()
