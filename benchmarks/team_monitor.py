"""The team monitor beside the paper's, on the same flights: the ``paper`` mission with ranging on,
flown by ``pd_only`` (which never reacts, so both monitors judge identical flights), every seed of
a case at once in one batched world (a generator per world). Per case:

- attack-free (the spoofer 1,000 km away): alarm onsets per UAV-hour of the paper's monitor (its
  alarm), of the team monitor's own CUSUM (``team_alarm``, what its threshold budgets) and of the
  team monitor's verdict "spoofed" or "ambiguous" (``team_verdict`` > 0: what gates GPS with
  ``gps_monitor="team"``), with Poisson 95 % intervals;
- constant biases and ramps: each UAV's pass through the zone, detected or not while inside, the
  delay from entry, and whether detection came before the estimate's error left the escape test's
  ``zeta`` (``|r - r_hat| <= zeta`` per axis);
- the stealthy attacker, which keeps the paper's CUSUM below ``(1 - eps)`` of its threshold: the
  first stays detected by each monitor.

Then ``bilevel`` on either monitor (``gps_monitor``: whose alarm gates GPS and starts the escape),
on the same missions: the attack-free mission with the zone where it is and no bias (how many are
sent out of a harmless zone), the paper's attack at ``r_effect`` 30 m, and the stealthy attacker at
10 and 30 m (how many missions complete, and the estimate's error at the end).

Writes ``results/team_monitor.json`` and ``.md``.

    python benchmarks/team_monitor.py [--seeds 400] [--attack-seeds 100] [--bilevel-seeds 100]
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time

import numpy as np
from _results import section, table, write

DIRECTION = (1.0 / math.sqrt(2.0), 1.0 / math.sqrt(2.0))  # the paper's bias direction
CASES = (
    [{"name": "attack-free", "law": "none"}]
    + [{"name": f"constant {b:g} m", "law": "offset", "bias_m": b, "ramp_s": 0.0} for b in (5.0, 10.0, 20.0)]
    + [{"name": f"ramp {r:g} s to {b:g} m", "law": "offset", "bias_m": b, "ramp_s": r} for r in (10.0, 30.0) for b in (10.0, 20.0)]
    + [{"name": f"stealthy {b:g} m, eps 0.1", "law": "stealthy", "bias_m": b, "eps": 0.1} for b in (10.0, 30.0)]
)  # fmt: skip
# what the team monitor cannot see (docs/decisions.md#isolation-by-ranging): one zone round the whole
# team with one common bias (every UAV inside from the start); links lost; and a spoofer that knows
# the team monitor, keeping each link's shift below the CUSUM's allowance with a bias of a metre or two
BLIND_CASES = (
    [{"name": f"whole team in one zone, common {b:g} m", "law": "offset", "bias_m": b, "ramp_s": 0.0, "extra": {"r_effect": 5000.0}}
     for b in (10.0, 30.0)]
    + [{"name": f"links lost {p:.0%}, {what}", "law": "offset", "bias_m": b, "ramp_s": r, "extra": {"range_drop": p}}
       for p in (0.3, 0.7) for what, b, r in (("constant 5 m", 5.0, 0.0), ("ramp 30 s to 10 m", 10.0, 30.0))]
    + [{"name": f"team-aware, constant {b:g} m", "law": "offset", "bias_m": b, "ramp_s": 0.0} for b in (1.0, 1.5, 2.0)]
)  # fmt: skip


def overrides(case: dict) -> dict:
    o: dict = {"ranging": True, "team_monitor": True}
    if case["law"] == "none":
        o.update(bias=(0.0, 0.0), attacker=(1e6, 1e6))
    else:
        b = case["bias_m"]
        o.update(bias=(b * DIRECTION[0], b * DIRECTION[1]), bias_ramp_time=case.get("ramp_s", 0.0))
        if case["law"] == "stealthy":
            o.update(bias_law="stealthy", stealth_margin=case["eps"])
    return o | case.get("extra", {})


def fly(case: dict, seeds: list[int]) -> dict:
    """Every seed of ``case`` at once: per step and UAV the paper's alarm, the team's CUSUM alarm and
    verdict, inside the zone, and whether the estimate is within zeta."""
    from uavspoof_env import baselines, uav_spoof_v0
    from uavspoof_env.sim.observation import config_layout
    from uavspoof_env.sim.world import World

    env = uav_spoof_v0.parallel_env(scenario="paper", **overrides(case))
    c = env.config
    policy = baselines.make_policy("pd_only", env)
    lay = config_layout(c)
    E, N = len(seeds), c.num_agents
    world = World(c, n_worlds=E)
    world.seed(list(seeds))
    world.reset()
    policy.reset(None)
    zeta = np.asarray(c.zeta[:2])
    rec: dict[str, list] = {"paper": [], "team_alarm": [], "spoofed": [], "inside": [], "within": [], "error": []}
    steps = np.zeros(E, dtype=np.int64)
    active = np.ones(E, dtype=bool)
    t0 = time.perf_counter()
    while active.any():
        obs = world.observations()
        out = world.step(policy.act_array(obs.reshape(E * N, -1).astype(float)).astype(np.float32).reshape(E, N, -1))
        steps[active] += 1
        o = world.observations()
        live = np.repeat(active[:, None], N, axis=1)
        rec["paper"].append(world.alarm & live)
        rec["team_alarm"].append((o[..., lay["team_alarm"]][..., 0] > 0) & live)
        rec["spoofed"].append((o[..., lay["team_verdict"]][..., 0] > 0) & live)  # spoofed or ambiguous: the gate
        rec["inside"].append(world.in_zone & live)
        rec["within"].append((np.abs(world.r - world.r_hat) <= zeta).all(axis=-1))
        rec["error"].append(np.hypot(*np.moveaxis(world.r - world.r_hat, -1, 0)))
        active &= ~(out["terminated"] | out["truncated"])
    arrays = {k: np.stack(v).reshape(len(v), E * N) for k, v in rec.items()}
    arrays["steps"] = np.repeat(steps, N)
    return {"dt": c.dt, "wall_s": time.perf_counter() - t0, **arrays}


BILEVEL_CASES = (
    {"name": "harmless zone (bias 0)", "overrides": {"bias": (0.0, 0.0)}},
    {"name": "paper's attack, r_effect 30 m", "overrides": {"r_effect": 30.0}},
    {"name": "stealthy 10 m, eps 0.1", "overrides": {"bias": (10.0 * DIRECTION[0], 10.0 * DIRECTION[1]), "bias_law": "stealthy", "stealth_margin": 0.1}},
    {"name": "stealthy 30 m, eps 0.1", "overrides": {"bias": (30.0 * DIRECTION[0], 30.0 * DIRECTION[1]), "bias_law": "stealthy", "stealth_margin": 0.1}},
)  # fmt: skip


MONITORS = {  # the bilevel table's columns: the settings of each monitor
    "paper": {"gps_monitor": "paper"},
    "paper, re-acquiring": {"gps_monitor": "paper", "reacquire_window": 20},
    "team": {"gps_monitor": "team"},
}


def fly_bilevel(overrides: dict, monitor: str, seeds: list[int]) -> dict:
    """``bilevel`` on every seed at once (batched worlds, the records of one at a time), on the
    monitor ``MONITORS[monitor]``."""
    from uavspoof_env import baselines
    from uavspoof_env.harness.batch_rollout import fly_batch
    from uavspoof_env.sim.batch import scenario_config

    o = {"ranging": True, "team_monitor": True, **MONITORS[monitor], **overrides}
    config = scenario_config("paper", o)

    def at_end(w, e: int) -> dict:
        return {"zone_known": bool(w.attacker_known[e].any()), "error_m": float(np.hypot(*(w.r[e] - w.r_hat[e]).T).max())}

    t0 = time.perf_counter()
    recs = fly_batch([config] * len(seeds), seeds, lambda env: baselines.make_policy("bilevel", env), at_end)
    passes = [a for r in recs for a in r.get("attacked", [])]
    return {
        "missions": len(recs),
        "completed": int(sum(r["terminated"] for r in recs)),
        "sent_out": int(sum(r["zone_known"] for r in recs)),
        "passes": len(passes),
        "escaped_in_time": int(sum(a["escaped_in_time"] for a in passes)),
        "error_end_median_m": float(np.median([r["error_m"] for r in recs])),
        "wall_s": time.perf_counter() - t0,
    }


def _onsets(x: np.ndarray) -> int:
    return int((x & ~np.vstack([np.zeros((1, x.shape[1]), dtype=bool), x[:-1]])).sum())


def _poisson(n: int, hours: float) -> list[float]:
    from scipy import stats

    lo = stats.chi2.ppf(0.025, 2 * n) / 2 if n else 0.0
    return [lo / hours, stats.chi2.ppf(0.975, 2 * n + 2) / 2 / hours]


def _passes(r: dict, key: str) -> dict:
    """Each UAV's first pass through the zone: detected inside it, the delay, detected with the
    estimate still within zeta."""
    inside, hit, within, dt = r["inside"], r[key], r["within"], r["dt"]
    n = detected = in_time = 0
    delays, errors = [], []
    for col in np.flatnonzero(inside.any(axis=0)):
        enter = int(np.argmax(inside[:, col]))
        leave = enter + int(np.argmax(~inside[enter:, col])) if not inside[enter:, col].all() else inside.shape[0]
        n += 1
        seen = np.flatnonzero(hit[enter:leave, col])
        if len(seen):
            detected += 1
            at = enter + int(seen[0])
            delays.append((at - enter) * dt)
            in_time += bool(within[enter : at + 1, col].all())
        if "error" in r:
            errors.append(float(r["error"][enter:leave, col].max()))
    out = {
        "passes": n,
        "detected": detected,
        "before_zeta": in_time,
        "delay_median_s": float(np.median(delays)) if delays else None,
    }
    if errors:  # the estimate's largest error in the pass (the flights ignore the alarm: what GPS fusion let in)
        out["error_in_pass_median_m"] = float(np.median(errors))
    return out


def main() -> None:
    from uavspoof_env import make_scenario

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=400, help="attack-free missions (at least 50 UAV-hours at 400)")
    ap.add_argument("--attack-seeds", type=int, default=100, help="missions per attacked case")
    ap.add_argument("--bilevel-seeds", type=int, default=100, help="bilevel missions per case and monitor")
    args = ap.parse_args()
    results = {}
    for case in CASES + BLIND_CASES:
        seeds = list(range(args.seeds if case["law"] == "none" else args.attack_seeds))
        r = fly(case, seeds)
        if case["law"] == "none":
            hours = float(r["steps"].sum() * r["dt"] / 3600.0)
            row = {"uav_hours": hours, "wall_s": r["wall_s"]}
            for key in ("paper", "team_alarm", "spoofed"):
                n = _onsets(r[key])
                row[key] = {"onsets": n, "per_uav_hour": n / hours, "ci95": _poisson(n, hours)}
        else:
            row = {"wall_s": r["wall_s"], "paper": _passes(r, "paper"), "team": _passes(r, "spoofed")}
        results[case["name"]] = {"case": case, **row}
        print(case["name"], "done", flush=True)
    bilevel = {}
    for case in BILEVEL_CASES:
        seeds = list(range(args.bilevel_seeds))
        bilevel[case["name"]] = {m: fly_bilevel(case["overrides"], m, seeds) for m in MONITORS}
        print("bilevel:", case["name"], "done", flush=True)
    machine = f"{platform.machine()}, {platform.processor() or 'unknown processor'}, Python {platform.python_version()}"
    meta = {"command": "python benchmarks/team_monitor.py " + " ".join(sys.argv[1:]), "machine": machine}
    meta["team_false_alarms"] = make_scenario("paper").team_false_alarms
    meta.update(seeds=args.seeds, attack_seeds=args.attack_seeds, bilevel_seeds=args.bilevel_seeds)
    write("team_monitor", {"meta": meta, "results": results, "bilevel": bilevel}, render)


def render(data: dict) -> str:
    """``team_monitor.md`` from ``team_monitor.json``."""
    m, res = data["meta"], data["results"]
    free = res["attack-free"]
    rate = lambda q: f"{q['per_uav_hour']:.2f} [{q['ci95'][0]:.2f}, {q['ci95'][1]:.2f}] ({q['onsets']})"  # noqa: E731
    first = table(
        ["monitor", "alarm onsets per UAV-hour [95 %] (onsets)"],
        [["paper's (its alarm)", rate(free["paper"])], ["team: its CUSUM (`team_alarm`)", rate(free["team_alarm"])],
         ["team: verdict spoofed or ambiguous (`team_verdict` > 0, its gate)", rate(free["spoofed"])]],
    )  # fmt: skip

    def cell(q: dict) -> str:
        if not q["passes"]:
            return "-"
        delay = "-" if q["delay_median_s"] is None else f"{q['delay_median_s']:.1f} s"
        return f"{q['detected']}/{q['passes']}, {q['before_zeta']} before zeta, median delay {delay}"

    blind = {c["name"] for c in BLIND_CASES}
    rows = [[name, cell(q["paper"]), cell(q["team"])] for name, q in res.items() if name != "attack-free" and name not in blind]
    second = table(["attack", "paper's monitor: passes detected", "team monitor: passes detected"], rows)

    def error(q: dict) -> str:
        e = q["team"].get("error_in_pass_median_m")
        return "-" if e is None else f"{e:.1f} m"

    blind_rows = [[name, cell(q["paper"]), cell(q["team"]), error(q)] for name, q in res.items() if name in blind]
    fourth = table(["blind spot", "paper's monitor: passes detected", "team monitor: passes detected",
                    "largest error in the pass, median"], blind_rows)  # fmt: skip

    def flown(q: dict) -> str:
        out = f"{q['completed']}/{q['missions']} completed, {q['sent_out']} sent out of a zone"
        if q["passes"]:
            out += f", {q['escaped_in_time']}/{q['passes']} attacked UAVs out in time"
        return out + f", end error median {q['error_end_median_m']:.1f} m"

    names = {"paper": "gps_monitor='paper'", "paper, re-acquiring": "gps_monitor='paper', reacquire_window=20",
             "team": "gps_monitor='team'"}  # fmt: skip
    columns = [m for m in names if all(m in q for q in data["bilevel"].values())]
    third = table(
        ["mission"] + [f"bilevel, {names[m]}" for m in columns],
        [[name] + [flown(q[m]) for m in columns] for name, q in data["bilevel"].items()],
    )
    return section(
        "team_monitor",
        f"The `paper` mission with ranging on, flown by `pd_only`, both monitors on the same flights. Attack-free: "
        f"{m['seeds']} missions, {free['uav_hours']:.1f} UAV-hours, the spoofer 1,000 km away; the team monitor's "
        f"budget (`team_false_alarms`, {m['team_false_alarms']:g} per UAV-hour) is that of its CUSUM and of each link's test; "
        "its gate, the verdict spoofed or ambiguous, rises at the first inconsistent link, so it counts the links' false "
        "alarms.",
        m["command"],
        m.get("machine"),
        first,
        f"Under attack, {m['attack_seeds']} missions a case: each UAV's first pass through the zone, detected while "
        "inside (the paper's alarm; the team's verdict spoofed or ambiguous), how many of those before the estimate's error left "
        "`zeta`, and the median delay from entry.",
        second,
        f"`bilevel` on either monitor, {m['bilevel_seeds']} missions a row, the same missions for each: how many "
        "complete, how many are sent out of a zone (the zone became known), the attacked UAVs out of the zone by the "
        "escape deadline without re-entry, and the largest estimation error at the end. The paper's monitor also with "
        "GPS re-acquisition (`reacquire_window`).",
        third,
        *(
            [
                f"What the team monitor cannot see, {m['attack_seeds']} missions a case, flown as above (`pd_only`): one "
                "zone round the whole team with one common bias, every UAV inside from the start; links lost at random "
                "(`range_drop`); and a spoofer that knows the team monitor and keeps each link's shift under the "
                "CUSUM's allowance, a bias of a metre or two. The last column: the estimate's largest error in the "
                "pass, the flights fusing GPS by the paper's gate.",
                fourth,
            ]
            if blind_rows
            else []
        ),
    )


if __name__ == "__main__":
    main()
