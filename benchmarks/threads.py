"""Serial against threaded stepping of the Gymnasium ``VectorEnv``, with the machine idle and with
another process holding a core (a busy loop), in alternating rounds in one process. The threaded
step splits the worlds into ``num_threads`` chunks on a thread pool (the compiled kernel runs
without the GIL); a threading layer that spins, as OpenMP's does, collapses when a core is taken.
Reports world-steps/s, medians of rounds, and the threaded/serial ratio per condition. Writes
``results/threads.json`` and ``.md``.

    python benchmarks/threads.py [--worlds 1024 2048 8192] [--threads 2] [--seconds 1] [--rounds 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np
from _results import section, table, write


def rate(vec, acts, seconds: float) -> float:
    """World-steps per second of ``vec`` over about ``seconds``."""
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        vec.step(acts[n % len(acts)])
        n += 1
    return n * vec.batch.n_worlds / (time.perf_counter() - t0)


def main() -> None:
    from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv

    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, nargs="+", default=[1024, 2048, 8192])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    envs = {}
    for n in args.worlds:
        for t in (1, args.threads):
            vec = UAVSpoofVectorEnv(n_worlds=n, seed=0, num_threads=t)
            vec.reset(seed=0)
            acts = np.random.default_rng(0).uniform(-1, 1, (8, vec.num_envs, 3)).astype(np.float32)
            for i in range(3):
                vec.step(acts[i])
            envs[(n, t)] = (vec, acts)
    runs: dict[str, list[float]] = {}
    for r in range(args.rounds):
        for busy in (False, True):
            hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
            try:
                time.sleep(0.2 if busy else 0.0)
                keys = list(envs) if r % 2 == 0 else list(envs)[::-1]
                for n, t in keys:
                    vec, acts = envs[(n, t)]
                    runs.setdefault(f"{n}/{t}/{'busy' if busy else 'idle'}", []).append(rate(vec, acts, args.seconds))
            finally:
                if hog is not None:
                    hog.kill()
                    hog.wait()
        print(f"round {r} done", flush=True)
    res = {}
    for n in args.worlds:
        for cond in ("idle", "busy"):
            s, p = np.array(runs[f"{n}/1/{cond}"]), np.array(runs[f"{n}/{args.threads}/{cond}"])
            ratio = float(np.median(p / s))
            used = envs[(n, args.threads)][0].batch.world.num_threads  # fewer than asked for small batches
            res[f"{n}/{cond}"] = {"serial": s.tolist(), "threaded": p.tolist(), "threads_used": used, "ratio_median": ratio}
    meta = {"command": "python benchmarks/threads.py " + " ".join(sys.argv[1:]), "threads": args.threads, "rounds": args.rounds}
    data = {"meta": meta, "results": res}
    write("threads", data, render)


def render(data: dict) -> str:
    """``threads.md`` from ``threads.json``."""
    m = data["meta"]
    rows = []
    for key, q in data["results"].items():
        n, cond = key.split("/")
        label = "idle" if cond == "idle" else "another process busy-loops on a core"
        rows.append([n, label, f"{np.median(q['serial']):,.0f}", f"{np.median(q['threaded']):,.0f}", q["threads_used"],
                     f"{q['ratio_median']:.2f}x"])  # fmt: skip
    return section(
        "threads",
        f"The Gymnasium vector env, serial against `num_threads={m['threads']}`, medians of {m['rounds']} rounds, with "
        "the machine idle and with another process busy on one core. Threads used: fewer than asked for where the "
        "batch is small.",
        m["command"],
        m.get("machine"),
        table(
            ["worlds", "condition", "serial (world-steps/s)", f"num_threads={m['threads']} (world-steps/s)", "threads used",
             "threaded / serial"],
            rows,
        ),
    )  # fmt: skip


if __name__ == "__main__":
    main()
