"""The bi-level baseline against several static spoofers: escape by the deadline from every zone.

Random missions (3 or 5 UAVs, scenario seeds from 4e9, never used elsewhere, constant biases) with
1, 2 and 3 static spoofers (``num_spoofers``; their zones may overlap or chain), flown by
``bilevel``. Every visit of a UAV to a zone is counted apart: a visit is detected when the alarm is
up while the UAV is inside that zone, and escaped in time when the UAV is out of that zone by the
deadline ``k_a + k_esc`` of that detection and does not enter it again. Per spoofer count: the
visits, how many are detected, the share of the detected ones escaped in time (Wilson 95 %
interval), the missions with a step inside a known zone after a deadline, and the missions where
every UAV arrives. The one-spoofer row is the baseline's own rate, which the others are compared with.

Each detected visit that fails is a late exit (out after the deadline, or never) or a re-entry (out
in time, then back in). And each detected visit is set against a dash that knows the truth: from
the UAV's true state at the detection, full acceleration ``u_max`` in a fixed direction behind the
velocity governor, no noise, the best of 144 directions (:func:`dash_steps`). A visit the dash
cannot leave by the deadline is counted as *beyond a dash*: there the deadline, set by the
estimate's covariance (short when a UAV meets a second zone on an estimate already degraded by the
first), leaves less time than the kinematics need. The dash is not a proof that no controller could
make it (a turning command can beat a fixed direction), so those visits stay in the rate too.

``--escapes`` names the escape rules flown (``BiLevel(escape=...)``, docs/decisions.md#spoofer-list):
``auto``, the baseline's, flies the paper's escape with one spoofer and the held escape with
several; ``held`` flies the held escape with one spoofer too, and ``paper`` the paper's handover
with several (the rows where a rule is ``auto``'s are not flown twice).
``--margins`` flies the same missions with other ESC margins (the radius beyond ``r_effect`` where
the escape program's potential acts; 10 m is the baseline's, docs/decisions.md#esc-weights).

``--ramp-probability 1`` gives every spoofer a bias ramped in over 5-20 s (the generator's draw):
late detections, where the filter has absorbed part of the bias before the alarm, written to
``results/multi_spoofer_ramps.*``; ``--attacker-speed-max V`` moves every spoofer at ``U(0, V)``
m/s in a heading of its own, written to ``results/multi_spoofer_moving.*``.

Writes ``results/multi_spoofer.json`` and ``results/multi_spoofer.md``.
``python benchmarks/multi_spoofer.py [--seeds 100] [--workers 2] [--margins 10] [--escapes auto held paper]``
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import time

import numpy as np
from _results import escape_rate, rate_cell, section, table, write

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
        out_in_time = row >= 0 and exit_row >= 0 and exit_row + 1 <= deadline
        escaped = out_in_time and not again
        out.append(
            {
                "enter_step": enter + 1,
                "detected": row >= 0,
                "detection_step": row + 1 if row >= 0 else -1,
                "deadline_step": deadline,
                "exit_step": exit_row + 1 if exit_row >= 0 else -1,
                "escaped_in_time": bool(escaped),
                "failure": None if row < 0 or escaped else "re-entry" if out_in_time else "late exit",
            }
        )
        if row >= 0:  # a detected visit ends the record of this zone: a later entry is its re-entry
            break
    return out


def dash_steps(x: np.ndarray, centre: np.ndarray, r: float, config, n_dir: int = 144, max_steps: int = 600) -> int:
    """The fewest steps a dash with the truth known takes out of the zone ``(centre, r)`` from the
    true state ``x = (r^x, r^y, v^x, v^y)``: full acceleration ``u_max`` in a fixed direction,
    behind the velocity governor, the plant of Eq. (1a) without noise, the best of ``n_dir``
    directions (``max_steps`` if none is out by then)."""
    from uavspoof_env.core import model

    m = model.system_matrices(config.dt)
    th = np.linspace(0.0, 2 * np.pi, n_dir, endpoint=False)
    u_dir = config.u_max * np.stack([np.cos(th), np.sin(th)], 1)
    X = np.tile(np.asarray(x, dtype=float), (n_dir, 1))
    for k in range(1, max_steps + 1):
        u = model.velocity_governor_rows(X[:, 2:], u_dir, config.dt, config.v_max, config.u_max)
        X = X @ m["A"].T + u @ m["B"].T
        if (np.linalg.norm(X[:, :2] - centre, axis=1) > r).any():
            return k
    return max_steps


def episode(task: tuple) -> dict:
    from uavspoof_env import baselines, uav_spoof_v0
    from uavspoof_env.baselines.esc import ESCWeights
    from uavspoof_env.sim import kernel

    count, seed, margin, escape, ramps, speed, monitor = task
    kw = {"scenario_seed": RANDOM_BASE + seed, "num_agents": 3 if seed % 2 else 5, "ramp_probability": ramps}
    if monitor == "team":  # the team monitor's verdict gates GPS (docs/decisions.md#gps-re-acquisition)
        kw.update(ranging=True, team_monitor=True, gps_monitor="team")
    if speed:
        kw["attacker_speed_max"] = speed
    env = uav_spoof_v0.parallel_env(scenario="random", num_spoofers=count, **kw)
    pol = baselines.make_policy("bilevel", env, weights=ESCWeights(margin=margin), escape=escape)
    obs, _ = env.reset(seed=seed)
    pol.reset(seed)
    w = env.world
    rows: dict[str, list] = {"inside": [], "alarm": [], "k_a": [], "k_esc": [], "x": [], "error": []}
    zone_steps = 0.0
    while env.agents:
        obs, _, _, _, infos = env.step(pol.act(obs))
        rows["inside"].append(w.zone_steps[0] > 0)  # (N, K)
        rows["alarm"].append(w.alarm[0].copy())
        rows["k_a"].append(w.k_a[0].copy())
        rows["k_esc"].append(w.k_esc[0].copy())
        rows["x"].append(w.x[0].copy())
        rows["error"].append(np.linalg.norm(w.x[0, :, :2] - w.x_hat[0, :, :2], axis=1))
        zone_steps += sum(i["cost_zone"] for i in infos.values())
    inside, alarm = np.array(rows["inside"]), np.array(rows["alarm"])
    k_a, k_esc = np.array(rows["k_a"]), np.array(rows["k_esc"])
    x, error = np.array(rows["x"]), np.array(rows["error"])
    found = []
    for i, j in itertools.product(range(w.N), range(w.K)):  # (static zones: where each one is at the end)
        centre, r = w.zones[0, j, kernel.Z_NOW : kernel.Z_NOW + 2], float(w.zones[0, j, kernel.Z_R_EFFECT])
        for v in visits(inside[:, i, j], alarm[:, i], k_a[:, i], k_esc[:, i]):
            if v["detected"]:
                row, last = v["detection_step"] - 1, min(v["deadline_step"], len(error)) - 1
                v["steps_left"] = v["deadline_step"] - v["detection_step"]
                # none against a moving zone: the dash is computed for a zone that stays where it is
                v["dash_steps"] = None if speed else dash_steps(x[row, i], centre, r, env.config)
                v["error_at_detection_m"] = float(error[row, i])
                v["error_at_deadline_m"] = float(error[last, i])
            found.append({"uav": i, "zone": j, **v})
    return {
        "spoofers": count,
        "seed": seed,
        "esc_margin_m": margin,
        "escape": escape,
        "visits": found,
        "late_zone_steps": zone_steps,
        "arrived": bool(w.terminated[0]),
    }


def main() -> None:
    from uavspoof_env.harness.rollout import worker_pool

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=100, help="random missions per spoofer count (default 100)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--margins", type=float, nargs="+", default=[10.0], help="ESC margins, m (default 10)")
    ap.add_argument(
        "--escapes",
        nargs="+",
        default=["auto", "held", "paper"],
        choices=["auto", "held", "paper"],
        help="escape rules (default auto held paper)",
    )
    ap.add_argument(
        "--ramp-probability", type=float, default=0.0, help="share of spoofers with a ramped bias (default 0: constant)"
    )
    ap.add_argument(
        "--attacker-speed-max", type=float, default=0.0, help="each spoofer's speed drawn U(0, this), m/s (default 0: static)"
    )
    ap.add_argument(
        "--gps-monitor", choices=["paper", "team"], default="paper", help="whose alarm gates GPS (team: with ranging on)"
    )
    args = ap.parse_args()
    t0 = time.perf_counter()
    same = {("held", c) for c in COUNTS if c > 1} | {("paper", 1)}  # the rows where the rule is auto's
    cases = [(m, e, c) for m in args.margins for e in args.escapes for c in COUNTS if (e, c) not in same]
    family = (args.ramp_probability, args.attacker_speed_max, args.gps_monitor)
    tasks = [(c, s, m, e, *family) for m, e, c in cases for s in range(args.seeds)]
    with worker_pool(args.workers) as pool:
        eps = list(pool.map(episode, tasks))
    rows = []
    for m, esc, c in cases:
        mine = [e for e in eps if e["spoofers"] == c and e["esc_margin_m"] == m and e["escape"] == esc]
        vis = [v for e in mine for v in e["visits"]]
        seen = [v for v in vis if v["detected"]]
        ok = sum(v["escaped_in_time"] for v in seen)
        rate, _ = escape_rate(ok, len(seen))
        dashed = all(v["dash_steps"] is not None for v in seen)  # (not against moving zones)
        # the visits where a dash with the truth known is out in time
        reach = [v for v in seen if v["dash_steps"] <= v["steps_left"]] if dashed else []
        rate_reach, _ = (
            escape_rate(sum(v["escaped_in_time"] for v in reach), len(reach))
            if dashed
            else ({"escape_rate": None, "escape_rate_ci95": None}, "-")
        )
        late_exits = sum(v["failure"] == "late exit" for v in seen)
        reentries = sum(v["failure"] == "re-entry" for v in seen)
        late = sum(e["late_zone_steps"] > 0 for e in mine)
        arrived = float(np.mean([e["arrived"] for e in mine]))
        rows.append(
            {
                "esc_margin_m": m,
                "escape": esc,
                "spoofers": c,
                "missions": len(mine),
                "zone_visits": len(vis),
                "detected": len(seen),
                "escaped_in_time": ok,
                **rate,
                "late_exits": late_exits,
                "reentries": reentries,
                "beyond_a_dash": len(seen) - len(reach) if dashed else None,
                "escape_rate_within_a_dash": rate_reach["escape_rate"],
                "escape_rate_within_a_dash_ci95": rate_reach["escape_rate_ci95"],
                "missions_with_late_zone_steps": late,
                "missions_all_arrived": arrived,
            }
        )
    wall = time.perf_counter() - t0
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    data = {
        "rows": rows,
        "episodes": eps,
        "wall_s": wall,
        "seeds": args.seeds,
        "workers": args.workers,
        "margins": args.margins,
        "escapes": args.escapes,
        "ramp_probability": args.ramp_probability,
        "attacker_speed_max_m_s": args.attacker_speed_max,
        "machine": machine,
    }
    if args.gps_monitor != "paper":
        data["gps_monitor"] = args.gps_monitor
    write(result_name(data), data, render)


def result_name(data: dict) -> str:
    """``multi_spoofer``, ``multi_spoofer_ramps`` (ramped biases) or ``multi_spoofer_moving`` (moving spoofers),
    ``_team`` after it with the team monitor gating GPS."""
    ramps, moving = data.get("ramp_probability", 0.0), data.get("attacker_speed_max_m_s", 0.0)
    team = data.get("gps_monitor", "paper") == "team"
    return "multi_spoofer" + ("_ramps" if ramps else "") + ("_moving" if moving else "") + ("_team" if team else "")


def render(data: dict) -> str:
    """``multi_spoofer*.md`` from its JSON."""
    ramps, moving = data.get("ramp_probability", 0.0), data.get("attacker_speed_max_m_s", 0.0)
    rows = [
        [f"{r['esc_margin_m']:g}", r.get("escape", "auto"), r["spoofers"], r["missions"], r["zone_visits"], r["detected"],
         rate_cell(r["escape_rate"], r["escape_rate_ci95"]), r["late_exits"], r["reentries"],
         "-" if moving or r["beyond_a_dash"] is None else r["beyond_a_dash"],
         rate_cell(r["escape_rate_within_a_dash"], r["escape_rate_within_a_dash_ci95"]), r["missions_with_late_zone_steps"],
         f"{r['missions_all_arrived']:.2f}"]
        for r in data["rows"]
    ]  # fmt: skip
    bias = "constant biases" if not ramps else f"a ramped bias in {ramps:.0%} of spoofers"
    if moving:
        bias += f", each spoofer moving at U(0, {moving:g}) m/s"
    flags = f" --ramp-probability {ramps:g}" if ramps else ""
    flags += f" --attacker-speed-max {moving:g}" if moving else ""
    team = data.get("gps_monitor", "paper") == "team"
    flags += " --gps-monitor team" if team else ""
    if team:
        bias += "; ranging on, the team monitor's verdict gating GPS"
    margins = " ".join(f"{m:g}" for m in data["margins"])
    cmd = (
        f"python benchmarks/multi_spoofer.py --seeds {data['seeds']} --workers {data.get('workers', 2)} --margins {margins} "
        f"--escapes {' '.join(data.get('escapes', ['auto']))}{flags}"
    )
    return section(
        result_name(data),
        f"`bilevel` against 1-3 {'moving' if moving else 'static'} spoofers (docs/decisions.md#spoofer-list): "
        f"{data['seeds']} random missions per count (3 or 5 UAVs, {bias}; zones that may overlap or chain), the same "
        "missions for every escape rule and ESC margin (`auto` and 10 m: the baseline's, so the one-spoofer `auto` row "
        "is the baseline's own rate; `held`: the held escape with one spoofer too; with several `auto` is the held "
        "escape). A visit is one UAV in one zone; escaped in time: out of that zone by the deadline of its detection and "
        "never back in (Wilson 95 % interval over the detected visits); a failed visit is a late exit (out after the "
        "deadline, or never) or a re-entry (out in time, then back in). Beyond a dash: detected visits that a dash "
        "knowing the truth (from the true state at detection, full acceleration in the best fixed direction, no noise) "
        "cannot leave by the deadline" + (" (not computed against moving zones: both dash columns are '-')." if moving else "."),
        cmd,
        data.get("machine"),
        table(
            ["ESC margin (m)", "escape", "spoofers", "missions", "zone visits", "detected inside",
             "of those, escaped in time, no re-entry", "late exits", "re-entries", "beyond a dash",
             "escaped in time, of those within a dash", "missions with a late zone step", "missions all arrived"],
            rows,
        ),
        wall_s=data.get("wall_s"),
    )  # fmt: skip


if __name__ == "__main__":
    main()
