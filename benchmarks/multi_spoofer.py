"""The bi-level baseline against several static spoofers: escape by the deadline from every zone.

Random missions (3 or 5 UAVs, scenario seeds from 4e9, never used elsewhere, constant biases) with
1, 2 and 3 static spoofers (``num_spoofers``; their zones may overlap or chain), flown by
``bilevel``. Every visit of a UAV to a zone is counted apart: a visit is detected when the alarm is
up while the UAV is inside that zone, and escaped in time when the UAV is out of that zone by the
deadline ``k_a + k_esc`` of that detection and does not enter it again. Per spoofer count: the
visits, how many are detected, the share of the detected ones escaped in time (Wilson 95 %
interval), the missions with a step inside a known zone after a deadline, and the missions where
every UAV arrives. The one-spoofer row is the baseline's own rate, which the others are compared with.

``--margins`` flies the same missions with other ESC margins (the radius beyond ``r_effect`` where
the escape program's potential acts; 10 m is the baseline's, docs/decisions.md#esc-weights): the
late exits of the baseline's own rate are estimates that drifted further than 10 m in the GPS-denied
escape, which a wider margin covers at the cost of a longer detour.

Writes ``results/multi_spoofer.json`` and ``results/multi_spoofer.md``.
``python benchmarks/multi_spoofer.py [--seeds 40] [--workers 2] [--margins 10 20]``
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import time

import numpy as np
from _results import escape_rate, write

COUNTS = (1, 2, 3)
RANDOM_BASE = 4 * 10**9


def visits(inside: np.ndarray, alarm: np.ndarray, k_a: np.ndarray, k_esc: np.ndarray) -> list[dict]:
    """Every visit of one UAV to one zone: ``inside``, ``alarm`` ``(T,)`` bool per step (row ``k - 1``
    is step ``k``), ``k_a``, ``k_esc`` ``(T,)`` the UAV's latest detection and escape time."""
    out = []
    t, T = 0, len(inside)
    while t < T:
        if not inside[t]:
            t += 1
            continue
        enter = t
        while t < T and inside[t]:
            t += 1
        exit_row = t if t < T else -1  # the first row outside, -1 if the episode ended inside
        seen = np.flatnonzero(alarm[enter:t] & inside[enter:t])
        row = enter + int(seen[0]) if seen.size else -1
        deadline = int(k_a[row] + k_esc[row]) if row >= 0 else -1
        again = exit_row >= 0 and bool(inside[exit_row:].any())
        out.append(
            {
                "enter_step": enter + 1,
                "detected": row >= 0,
                "deadline_step": deadline,
                "exit_step": exit_row + 1 if exit_row >= 0 else -1,
                "escaped_in_time": bool(row >= 0 and exit_row >= 0 and exit_row + 1 <= deadline and not again),
            }
        )
        if row >= 0:  # a detected visit ends the record of this zone: a later entry is its re-entry
            break
    return out


def episode(task: tuple[int, int, float]) -> dict:
    import baselines
    from baselines.esc import ESCWeights
    from uavspoof_env import uav_spoof_v0

    count, seed, margin = task
    kw = {"scenario_seed": RANDOM_BASE + seed, "num_agents": 3 if seed % 2 else 5, "ramp_probability": 0.0}
    env = uav_spoof_v0.parallel_env(scenario="random", num_spoofers=count, **kw)
    pol = baselines.make_policy("bilevel", env, weights=ESCWeights(margin=margin))
    obs, _ = env.reset(seed=seed)
    pol.reset(seed)
    w = env.world
    rows: dict[str, list] = {"inside": [], "alarm": [], "k_a": [], "k_esc": []}
    zone_steps = 0.0
    while env.agents:
        obs, _, _, _, infos = env.step(pol.act(obs))
        rows["inside"].append(w.zone_steps[0] > 0)  # (N, K)
        rows["alarm"].append(w.alarm[0].copy())
        rows["k_a"].append(w.k_a[0].copy())
        rows["k_esc"].append(w.k_esc[0].copy())
        zone_steps += sum(i["cost_zone"] for i in infos.values())
    inside, alarm = np.array(rows["inside"]), np.array(rows["alarm"])
    k_a, k_esc = np.array(rows["k_a"]), np.array(rows["k_esc"])
    found = [
        {"uav": i, "zone": j, **v}
        for i in range(w.N)
        for j in range(w.K)
        for v in visits(inside[:, i, j], alarm[:, i], k_a[:, i], k_esc[:, i])
    ]
    return {
        "spoofers": count,
        "seed": seed,
        "esc_margin_m": margin,
        "visits": found,
        "late_zone_steps": zone_steps,
        "arrived": bool(w.terminated[0]),
    }


def main() -> None:
    from baselines.rollout import worker_pool

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=40, help="random missions per spoofer count (default 40)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--margins", type=float, nargs="+", default=[10.0, 20.0], help="ESC margins, m (default 10 20)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    tasks = [(c, s, m) for m in args.margins for c in COUNTS for s in range(args.seeds)]
    with worker_pool(args.workers) as pool:
        eps = list(pool.map(episode, tasks))
    table, lines = [], []
    for m, c in itertools.product(args.margins, COUNTS):
        mine = [e for e in eps if e["spoofers"] == c and e["esc_margin_m"] == m]
        vis = [v for e in mine for v in e["visits"]]
        seen = [v for v in vis if v["detected"]]
        ok = sum(v["escaped_in_time"] for v in seen)
        rate, cell = escape_rate(ok, len(seen))
        late = sum(e["late_zone_steps"] > 0 for e in mine)
        arrived = float(np.mean([e["arrived"] for e in mine]))
        table.append(
            {
                "esc_margin_m": m,
                "spoofers": c,
                "missions": len(mine),
                "zone_visits": len(vis),
                "detected": len(seen),
                "escaped_in_time": ok,
                **rate,
                "missions_with_late_zone_steps": late,
                "missions_all_arrived": arrived,
            }
        )
        lines.append(f"| {m:g} | {c} | {len(mine)} | {len(vis)} | {len(seen)} | {cell} | {late} | {arrived:.2f} |")
    wall = time.perf_counter() - t0
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    head = [
        f"`bilevel` against 1-3 static spoofers: {args.seeds} random missions per count (3 or 5 UAVs, constant "
        "biases), the same missions for every ESC margin (10 m: the baseline's). A visit is one UAV in one zone; "
        "escaped in time: out of that zone by the deadline of its detection and never back in (Wilson 95 % "
        "interval over the detected visits).",
        "",
        "| ESC margin (m) | spoofers | missions | zone visits | detected inside | of those, escaped in time, no re-entry | missions with a late zone step | missions all arrived |",
        "|---|---|---|---|---|---|---|---|",
    ]
    margins = " ".join(f"{m:g}" for m in args.margins)
    foot = [
        "",
        f"`python benchmarks/multi_spoofer.py --seeds {args.seeds} --workers {args.workers} --margins {margins}` "
        f"({wall:.0f} s), {machine}.",
    ]
    write(
        "multi_spoofer",
        {"rows": table, "episodes": eps, "wall_s": wall, "seeds": args.seeds, "margins": args.margins, "machine": machine},
        head + lines + foot,
    )


if __name__ == "__main__":
    main()
