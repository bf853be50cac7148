"""The same evaluation sweep on the process pool and on Ray, with 1 and 2 workers, side by side.

``uavspoof evaluate``'s code path (:func:`uavspoof_env.agents.evaluate.evaluate`), a fresh output folder each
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

from _results import section, table, write

SETUPS = (("process", 1), ("process", 2), ("ray", 1), ("ray", 2))


def sweep(backend: str, workers: int, policy: str, episodes: int) -> tuple[float, float]:
    """(Ray start-up s, sweep s) of one evaluation in a fresh folder."""
    import ray

    from uavspoof_env.agents.evaluate import evaluate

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
    data = {"args": vars(args), "runs": runs, "medians": med}
    write("ray_scaling", data, render)


def render(data: dict) -> str:
    """``ray_scaling.md`` from ``ray_scaling.json``."""
    a, med = data["args"], data["medians"]
    rows = []
    for key, (start, t) in med.items():
        backend, workers = key.split("/")
        base = med[f"process/{workers}"][1]
        ray = backend == "ray"
        rows.append([backend, workers, f"{t:.1f}", f"{a['episodes'] / t:.2f}", f"{base / t:.2f}x" if ray else "1.00x",
                     f"{start:.1f}" if ray else "-", f"{(t - base) / a['episodes'] * 1e3:.0f}" if ray else "-"])  # fmt: skip
    return section(
        "ray_scaling",
        f"`{a['policy']}` on the held-out suite, {a['episodes']} episodes per sweep, medians of {a['rounds']} interleaved "
        "rounds, on the process pool and on a local Ray instance (in the `ray` environment). Ray's start-up is timed "
        "apart, so the difference from the process pool at the same worker count is Ray's overhead per episode.",
        f"python benchmarks/ray_scaling.py --episodes {a['episodes']} --policy {a['policy']} --rounds {a['rounds']}",
        data.get("machine"),
        table(
            ["backend", "workers", "sweep (s)", "episodes/s", "vs process pool, same workers", "Ray start-up (s)",
             "Ray overhead per episode (ms)"],
            rows,
        ),
    )  # fmt: skip


if __name__ == "__main__":
    main()
