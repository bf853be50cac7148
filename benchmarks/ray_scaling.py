"""The same evaluation sweep on the process pool and on Ray, with 1 and 2 workers, side by side.

``uavspoof evaluate``'s code path (:func:`agents.evaluate.evaluate`), a fresh output folder each
time (nothing reused), rounds interleaved over the four set-ups; medians. Ray's instance is
started before the timed sweep (its start-up is reported on its own), so the difference from the
process pool at the same worker count is Ray's overhead per episode. Needs the ``ray`` extra.
Writes ``results/ray_scaling.json`` and ``.md``.

    python benchmarks/ray_scaling.py [--episodes 40] [--policy pd_detect] [--rounds 3]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import tempfile
import time

from _results import write

SETUPS = (("process", 1), ("process", 2), ("ray", 1), ("ray", 2))


def sweep(backend: str, workers: int, policy: str, episodes: int) -> tuple[float, float]:
    """(Ray start-up s, sweep s) of one evaluation in a fresh folder."""
    import ray

    from agents.evaluate import evaluate

    t0 = time.perf_counter()
    if backend == "ray":
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    t1 = time.perf_counter()
    with (
        tempfile.TemporaryDirectory() as out,
        contextlib.redirect_stdout(io.StringIO()),
        contextlib.redirect_stderr(io.StringIO()),
    ):
        evaluate([policy], "heldout", episodes, out, workers=workers, backend=backend)
    t2 = time.perf_counter()
    if backend == "ray":
        ray.shutdown()
    return t1 - t0, t2 - t1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--policy", default="pd_detect")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    sweep("process", 1, args.policy, 2)  # compile and warm the caches first
    runs: dict[str, list] = {f"{b}/{w}": [] for b, w in SETUPS}
    for _ in range(args.rounds):
        for b, w in SETUPS:
            runs[f"{b}/{w}"].append(sweep(b, w, args.policy, args.episodes))
            print(b, w, runs[f"{b}/{w}"][-1], flush=True)
    med = {k: (statistics.median(s for s, _ in v), statistics.median(t for _, t in v)) for k, v in runs.items()}
    rows = [
        f"`{args.policy}` on the held-out suite, {args.episodes} episodes per sweep, medians of {args.rounds} interleaved rounds (2-core machine).",
        "",
        "| backend | workers | sweep (s) | episodes/s | vs process pool, same workers | Ray start-up (s) | Ray overhead per episode (ms) |",
        "|---|---|---|---|---|---|---|",
    ]
    for b, w in SETUPS:
        start, t = med[f"{b}/{w}"]
        base = med[f"process/{w}"][1]
        over = f"{(t - base) / args.episodes * 1e3:.0f}" if b == "ray" else "-"
        rows.append(
            f"| {b} | {w} | {t:.1f} | {args.episodes / t:.2f} | {base / t:.2f}x | {start:.1f} |"
            if b == "ray"
            else f"| {b} | {w} | {t:.1f} | {args.episodes / t:.2f} | 1.00x | - |"
        )
        rows[-1] += f" {over} |"
    write("ray_scaling", {"args": vars(args), "runs": runs, "medians": med}, rows)


if __name__ == "__main__":
    main()
