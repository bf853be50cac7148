"""The bi-level baseline against a moving spoofer: escape by the deadline against the attacker's speed.

The ``paper`` mission (``r_effect`` 30 and 50 m) and random missions (3 or 5 UAVs, scenario seeds
from 3e9, never used elsewhere, constant bias) with the zone's centre moving at a constant velocity
``v^a`` (``attacker_velocity``) of speed ``f v_max`` for ``f`` in 0-1.25, in a direction drawn per
seed (uniform), flown by ``bilevel``. Per speed: the attacked UAVs (those whose true position
enters the zone), how many are detected inside it, the share of those detected that leave it by
``k_a + k_esc`` and never re-enter (the static row is the baseline's own rate, which the moving
rows are compared with), and the share of missions where every UAV arrives.

``bilevel`` estimates the zone's velocity from where it is told the zone is on successive steps,
dashes out of where the zone goes and walks round it a few seconds ahead; a spoofer faster than the
UAVs (``f > 1``) can follow one out, which no escape controller can guarantee against.

Writes ``results/moving_spoofer.json``, ``results/moving_spoofer.md`` and
``results/moving_spoofer.png``. ``python benchmarks/moving_spoofer.py [--seeds 20] [--workers 2]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from _results import OUT, escape_rate, rate_cell, section, table, write

FRACTIONS = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0, 1.25)
RADII = (30.0, 50.0)
RANDOM_BASE = 3 * 10**9


def mission(family: str, r_effect: float, seed: int) -> tuple[str, dict]:
    if family == "paper":
        return "paper", {"r_effect": r_effect}
    # a constant bias: the ramps' late detections are the detection benchmark's subject, not this one's
    return "random", {"scenario_seed": RANDOM_BASE + seed, "num_agents": 3 if seed % 2 else 5, "ramp_probability": 0.0}


def episode(task: tuple[str, float, float, int]) -> dict:
    from uavspoof_env import baselines, make_scenario, uav_spoof_v0
    from uavspoof_env.harness.rollout import run_episode

    family, fraction, r_effect, seed = task
    scenario, kw = mission(family, r_effect, seed)
    v_max = make_scenario(scenario, **kw).v_max
    heading = np.random.default_rng(seed).uniform(0.0, 2 * np.pi)
    velocity = (fraction * v_max * float(np.cos(heading)), fraction * v_max * float(np.sin(heading)))
    env = uav_spoof_v0.parallel_env(scenario=scenario, attacker_velocity=velocity, **kw)
    res = run_episode(env, baselines.make_policy("bilevel", env), seed)
    return {
        "family": family,
        "fraction": fraction,
        "r_effect": env.config.r_effect,
        "seed": seed,
        "attacked": res["attacked"],
        "arrived": res["terminated"],
    }


def main() -> None:
    from uavspoof_env.harness.rollout import worker_pool

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10, help="missions per speed and radius (default 10)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    tasks = [("paper", f, r, s) for f in FRACTIONS for r in RADII for s in range(args.seeds)]
    tasks += [("random", f, 0.0, s) for f in FRACTIONS for s in range(2 * args.seeds)]
    with worker_pool(args.workers) as pool:
        eps = list(pool.map(episode, tasks))
    rows = []
    for f in FRACTIONS:
        att = [a for e in eps if e["fraction"] == f for a in e["attacked"]]
        seen = [a for a in att if a["k_a"] >= 0]
        n = detected = len(seen)
        ok = sum(a["escaped_in_time"] and not a["reentered"] for a in seen)
        rate, _ = escape_rate(ok, n)
        arrived = np.mean([e["arrived"] for e in eps if e["fraction"] == f])
        rows.append(
            {
                "fraction_of_v_max": f,
                "attacked_uavs": len(att),
                "detected": detected,
                "escaped_in_time": ok,
                **rate,
                "missions_all_arrived": float(arrived),
            }
        )
    wall = time.perf_counter() - t0
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    data = {"rows": rows, "episodes": eps, "wall_s": wall, "seeds": args.seeds, "workers": args.workers, "machine": machine}
    write("moving_spoofer", data, render)
    plot(rows)


def render(data: dict) -> str:
    """``moving_spoofer.md`` from ``moving_spoofer.json`` (the figure is ``plot``'s)."""
    rows = [
        [f"{r['fraction_of_v_max']:g}", f"{r['fraction_of_v_max'] * 5.0:.2f}", r["attacked_uavs"], r["detected"],
         rate_cell(r["escape_rate"], r["escape_rate_ci95"]), f"{r['missions_all_arrived']:.2f}"]
        for r in data["rows"]
    ]  # fmt: skip
    seeds = data["seeds"]
    return section(
        "moving_spoofer",
        "`bilevel` against a zone whose centre moves at a constant velocity (docs/decisions.md#moving-spoofer): the "
        f"`paper` mission at r_effect {' and '.join(f'{r:g}' for r in RADII)} m ({seeds} seeds per speed and radius) and "
        f"{2 * seeds} random missions of 3 or 5 UAVs per speed, a heading drawn per seed. Escape: out of the zone by "
        "k_a + k_esc and never back in, over the attacked UAVs detected inside (Wilson 95 % interval). The static row "
        "is the baseline's own rate.",
        f"python benchmarks/moving_spoofer.py --seeds {seeds} --workers {data.get('workers', 2)}",
        data.get("machine"),
        table(
            ["speed / v_max", "speed (m/s)", "attacked UAVs", "detected inside", "of those, escaped in time, no re-entry",
             "missions all arrived"],
            rows,
        ),
        wall_s=data.get("wall_s"),
    )  # fmt: skip


def plot(table: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [r["fraction_of_v_max"] for r in table if r["attacked_uavs"]]
    y = [r["escape_rate"] for r in table if r["attacked_uavs"]]
    lo = [r["escape_rate"] - r["escape_rate_ci95"][0] for r in table if r["attacked_uavs"]]
    hi = [r["escape_rate_ci95"][1] - r["escape_rate"] for r in table if r["attacked_uavs"]]
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    ax.errorbar(x, y, yerr=[lo, hi], marker="o", capsize=3, label="bilevel, Wilson 95 % interval")
    ax.axvline(1.0, color="grey", ls="--", label="spoofer as fast as the UAVs (v_max)")
    ax.set_xlabel("spoofer speed / v_max")
    ax.set_ylabel("detected UAVs out by k_a + k_esc")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("Escape against a moving spoofer (paper and random missions)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    fig.savefig(OUT / "moving_spoofer.png", dpi=120, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    main()
