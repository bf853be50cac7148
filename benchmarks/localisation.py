"""The bi-level baseline with the spoofer's location estimated from signal strength, against it revealed.

The ``paper`` mission (``r_effect`` 30 and 50 m) and random missions (3 or 5 UAVs, scenario seeds
from 5e9, never used elsewhere, constant bias), each flown by ``bilevel`` twice on the same seed:
with the zone's centre revealed at the detection (the paper's) and estimated on board from the
received signal strength the team pools (``attacker_location="estimated"``, shadowing
``--shadowing`` dB, path-loss exponent 2). Per mode: the attacked UAVs detected inside the zone,
the share of them out of it by ``k_a + k_esc`` and never back in (Wilson 95 % interval), and
the missions where every UAV arrives; the ratio of the two escape rates. And the localisation
error ``||x_hat^a - x^a||`` against the time since the zone's first detection (median and
quartiles over missions), with the widened radius the UAVs fly against.

Writes ``results/localisation.json``, ``.md`` and ``.png``.
``python benchmarks/localisation.py [--seeds 20] [--shadowing 4] [--workers 2]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from _results import OUT, escape_rate, rate_cell, section, table, write

RADII = (30.0, 50.0)
RANDOM_BASE = 5 * 10**9
SINCE_S = (0.0, 1.0, 2.0, 5.0, 10.0, 20.0, 40.0)


def mission(family: str, r_effect: float, seed: int) -> tuple[str, dict]:
    if family == "paper":
        return "paper", {"r_effect": r_effect}
    return "random", {"scenario_seed": RANDOM_BASE + seed, "num_agents": 3 if seed % 2 else 5, "ramp_probability": 0.0}


def episode(task: tuple[str, float, int, str, float]) -> dict:
    from uavspoof_env import baselines, uav_spoof_v0
    from uavspoof_env.harness.rollout import attack_metrics
    from uavspoof_env.sim import kernel

    family, r_effect, seed, mode, shadowing = task
    scenario, kw = mission(family, r_effect, seed)
    env = uav_spoof_v0.parallel_env(scenario=scenario, attacker_location=mode, rss_shadowing=shadowing, **kw)
    pol = baselines.make_policy("bilevel", env)
    obs, _ = env.reset(seed=seed)
    pol.reset(seed)
    w = env.world
    tr: dict[str, list] = {"in_zone": [], "alarm": [], "k_a": [], "k_esc": [], "x": [], "x_hat": [], "gps_trusted": []}
    first, errors = None, []
    while env.agents:
        obs, *_ = env.step(pol.act(obs))
        for key in tr:
            tr[key].append(getattr(w, key)[0].copy())
        if first is None and w.zone_known[0, :, 0].any():
            first = int(w.k[0])
        if first is not None and mode == "estimated" and w.zones[0, 0, kernel.Z_EST_OK] > 0:
            est = w.zones[0, 0, kernel.Z_EST : kernel.Z_EST + 2]
            errors.append(((int(w.k[0]) - first) * w.config.dt, float(np.linalg.norm(est - w.zone_centre[0])),
                           float(w.zones[0, 0, kernel.Z_EST_R] - w.zones[0, 0, kernel.Z_R_EFFECT])))  # fmt: skip
    arr = {k: np.array(v) for k, v in tr.items()}
    attacked = [attack_metrics(arr, i) for i in range(w.N) if arr["in_zone"][:, i].any()]
    at = {}
    for since in SINCE_S:  # the error at each time since the first detection
        rows = [e for e in errors if e[0] >= since]
        if rows:
            at[str(since)] = {"error_m": rows[0][1], "widening_m": rows[0][2]}
    return {
        "family": family,
        "r_effect": env.config.r_effect,
        "seed": seed,
        "mode": mode,
        "attacked": attacked,
        "arrived": bool(w.terminated[0]),
        "error_since_detection": at,
    }


def main() -> None:
    from uavspoof_env.harness.rollout import worker_pool

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=20, help="missions per radius (paper) and twice as many random (default 20)")
    ap.add_argument("--shadowing", type=float, default=4.0, help="shadowing standard deviation, dB (default 4)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    cases = [("paper", r, s) for r in RADII for s in range(args.seeds)] + [("random", 0.0, s) for s in range(2 * args.seeds)]
    tasks = [(f, r, s, m, args.shadowing) for f, r, s in cases for m in ("revealed", "estimated")]
    with worker_pool(args.workers) as pool:
        eps = list(pool.map(episode, tasks))
    rows, rates = [], {}
    for mode in ("revealed", "estimated"):
        mine = [e for e in eps if e["mode"] == mode]
        seen = [a for e in mine for a in e["attacked"] if a["k_a"] >= 0]
        ok = sum(a["escaped_in_time"] and not a["reentered"] for a in seen)
        rate, _ = escape_rate(ok, len(seen))
        arrived = float(np.mean([e["arrived"] for e in mine]))
        rates[mode] = float("nan") if rate["escape_rate"] is None else rate["escape_rate"]
        rows.append({"mode": mode, "missions": len(mine), "detected": len(seen), "escaped_in_time": ok, **rate,
                     "missions_all_arrived": arrived})  # fmt: skip
    ratio = rates["estimated"] / rates["revealed"]
    curve = []
    for since in SINCE_S:
        errs = [e["error_since_detection"][str(since)] for e in eps if str(since) in e["error_since_detection"]]
        if errs:
            q = np.percentile([x["error_m"] for x in errs], [25, 50, 75])
            wq = float(np.median([x["widening_m"] for x in errs]))
            curve.append({"since_s": since, "n": len(errs), "error_q25_m": q[0], "error_median_m": q[1], "error_q75_m": q[2],
                          "widening_median_m": wq})  # fmt: skip
    wall = time.perf_counter() - t0
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    data = {"rows": rows, "ratio": ratio, "curve": curve, "episodes": eps, "wall_s": wall, "machine": machine,
            "seeds": args.seeds, "shadowing_db": args.shadowing, "workers": args.workers}  # fmt: skip
    write("localisation", data, render)
    plot(curve)


def render(data: dict) -> str:
    """``localisation.md`` from ``localisation.json`` (the figure is ``plot``'s)."""
    modes = table(
        ["location", "missions", "detected inside", "of those, escaped in time, no re-entry", "missions all arrived"],
        [[r["mode"], r["missions"], r["detected"], rate_cell(r["escape_rate"], r["escape_rate_ci95"]),
          f"{r['missions_all_arrived']:.2f}"] for r in data["rows"]],
    )  # fmt: skip
    curve = table(
        ["since detection (s)", "missions", "error, median [quartiles] (m)", "radius widened by, median (m)"],
        [[f"{c['since_s']:g}", c["n"], f"{c['error_median_m']:.1f} [{c['error_q25_m']:.1f}, {c['error_q75_m']:.1f}]",
          f"{c['widening_median_m']:.1f}"] for c in data["curve"]],
    )  # fmt: skip
    seeds, shadowing = data["seeds"], data["shadowing_db"]
    return section(
        "localisation",
        "`bilevel` with the zone's centre revealed at detection, and estimated from the signal strength the team pools "
        f"(docs/decisions.md#estimated-location; shadowing {shadowing:g} dB, path-loss exponent 2), on the same missions "
        f"and seeds: the `paper` mission at r_effect {' and '.join(f'{r:g}' for r in RADII)} m ({seeds} seeds each) and "
        f"{2 * seeds} random missions of 3 or 5 UAVs, each flown in both modes. Escape: out of the zone by k_a + k_esc "
        "and never back in, over the attacked UAVs detected inside (Wilson 95 % interval).",
        f"python benchmarks/localisation.py --seeds {seeds} --shadowing {shadowing:g} --workers {data.get('workers', 2)}",
        data.get("machine"),
        modes,
        f"Escape rate, estimated over revealed: {data['ratio']:.3f}.",
        "Localisation error against the time since the zone's first detection (estimated location):",
        curve,
        wall_s=data.get("wall_s"),
    )


def plot(curve: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [c["since_s"] for c in curve]
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    ax.plot(x, [c["error_median_m"] for c in curve], marker="o", label="error of the estimated centre, median")
    ax.fill_between(x, [c["error_q25_m"] for c in curve], [c["error_q75_m"] for c in curve], alpha=0.3, label="quartiles")
    ax.plot(x, [c["widening_median_m"] for c in curve], ls="--", label="radius widened by (2 std), median")
    ax.set_xlabel("time since the zone's first detection (s)")
    ax.set_ylabel("m")
    ax.set_title("Locating the spoofer from signal strength")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    fig.savefig(OUT / "localisation.png", dpi=120, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    main()
