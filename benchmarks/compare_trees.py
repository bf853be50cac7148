"""Two checkouts of the project side by side: the Gymnasium ``VectorEnv`` step of each, timed in
alternating rounds (one worker process per checkout, so each imports its own ``uavspoof_env``),
and whether both fly the same worlds bit for bit (a hash of the state, observations and rewards
after every block of steps; the state arrays are looked up under their current names or those of
older checkouts). For A/B measurements of a change, e.g. against a ``git worktree`` of
an older commit. Writes ``results/compare_trees.json`` and ``.md``.

    git worktree add /tmp/before <commit>
    python benchmarks/compare_trees.py /tmp/before . [--worlds 1024 8192] [--rounds 9] [--steps 200]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from _results import table, write

WORKER = r"""
import hashlib, json, sys, time
import numpy as np
try:
    from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv
except ImportError:  # a checkout from before the package was split into parts
    from uavspoof_env.gym_vector import UAVSpoofVectorEnv

n_worlds, steps = int(sys.argv[1]), int(sys.argv[2])
vec = UAVSpoofVectorEnv(n_worlds=n_worlds, seed=0)
vec.reset(seed=0)
w = vec.batch.world
# the world's state arrays: fields, flags, counters (named X, B, I in older checkouts)
state = [getattr(w, new) if hasattr(w, new) else getattr(w, old) for new, old in (("fields", "X"), ("flags", "B"), ("counters", "I"))]
acts = np.random.default_rng(0).uniform(-1.2, 1.2, (16, vec.num_envs, 3)).astype(np.float32)
h, k = hashlib.sha256(), 0
for line in sys.stdin:  # one line per round: time a block of steps, report its time and the hash so far
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, rew, term, trunc, info = vec.step(acts[k % 16])
        k += 1
    dt = (time.perf_counter() - t0) / steps
    h.update(obs.tobytes()); h.update(rew.tobytes())
    for arr in state:
        h.update(arr.tobytes())
    print(json.dumps({"us_per_step": dt * 1e6, "hash": h.hexdigest()}), flush=True)
"""


def start(tree: Path, n_worlds: int, steps: int) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(tree.resolve())}
    return subprocess.Popen(
        [sys.executable, "-c", WORKER, str(n_worlds), str(steps)],
        cwd=tree,
        env=env,
        text=True,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
    )


def ask(proc: subprocess.Popen) -> dict:
    proc.stdin.write("go\n")
    proc.stdin.flush()
    return json.loads(proc.stdout.readline())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("a", type=Path, help="checkout A (the reference, e.g. the commit before a change)")
    ap.add_argument("b", type=Path, help="checkout B")
    ap.add_argument("--worlds", type=int, nargs="+", default=[1024, 8192])
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--steps", type=int, default=200, help="steps per round")
    args = ap.parse_args()
    res = {}
    for n in args.worlds:
        procs = {"a": start(args.a, n, args.steps), "b": start(args.b, n, args.steps)}
        try:
            for p in procs.values():  # warm-up round: compiles or loads the kernel, not timed
                ask(p)
            times: dict[str, list[float]] = {"a": [], "b": []}
            hashes = {}
            for r in range(args.rounds):
                for name in ("a", "b") if r % 2 == 0 else ("b", "a"):
                    out = ask(procs[name])
                    times[name].append(out["us_per_step"])
                    hashes[name] = out["hash"]
        finally:
            for p in procs.values():
                p.stdin.close()
                p.wait()
        ta, tb = np.array(times["a"]), np.array(times["b"])
        ratio = float(np.median(ta / tb))
        same = hashes["a"] == hashes["b"]
        res[str(n)] = {"a_us": ta.tolist(), "b_us": tb.tolist(), "a_over_b_median": ratio, "bit_identical": same}
        print(f"{n} worlds: A / B {ratio:.2f}x, same worlds bit for bit: {same}", flush=True)
    meta = {"command": "python benchmarks/compare_trees.py " + " ".join(sys.argv[1:]), "a": str(args.a), "b": str(args.b)}
    data = {"meta": meta, "results": res}
    write("compare_trees", data, render)


def render(data: dict) -> str:
    """``compare_trees.md`` from ``compare_trees.json``: the table alone."""
    rows = [
        [n, f"{np.median(r['a_us']):,.1f}", f"{np.median(r['b_us']):,.1f}", f"{r['a_over_b_median']:.2f}x",
         "yes" if r["bit_identical"] else "no"]
        for n, r in data["results"].items()
    ]  # fmt: skip
    header = ["worlds", "A (µs per step)", "B (µs per step)", "A / B (median of rounds)", "same worlds bit for bit"]
    return table(header, rows) + "\n"


if __name__ == "__main__":
    main()
