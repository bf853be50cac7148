"""The team monitor beside the paper's, on the same flights: the ``paper`` mission with ranging on,
flown by ``pd_only`` (which never reacts, so both monitors judge identical flights), every seed of
a case at once in one batched world (a generator per world). Per case:

- attack-free (the spoofer 1,000 km away): alarm onsets per UAV-hour of the paper's monitor (its
  alarm), of the team monitor's own CUSUM (``team_alarm``, what its threshold budgets) and of the
  team monitor's verdict "spoofed" (``team_verdict`` = 1), with Poisson 95 % intervals;
- constant biases and ramps: each UAV's pass through the zone, detected or not while inside, the
  delay from entry, and whether detection came before the estimate's error left the escape test's
  ``zeta`` (``|r - r_hat| <= zeta`` per axis);
- the stealthy attacker, which keeps the paper's CUSUM below ``(1 - eps)`` of its threshold: the
  first stays detected by each monitor.

Writes ``results/team_monitor.json`` and ``.md``.

    python benchmarks/team_monitor.py [--seeds 400] [--attack-seeds 100]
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


def overrides(case: dict) -> dict:
    o: dict = {"ranging": True, "team_monitor": True}
    if case["law"] == "none":
        o.update(bias=(0.0, 0.0), attacker=(1e6, 1e6))
    else:
        b = case["bias_m"]
        o.update(bias=(b * DIRECTION[0], b * DIRECTION[1]), bias_ramp_time=case.get("ramp_s", 0.0))
        if case["law"] == "stealthy":
            o.update(bias_law="stealthy", stealth_margin=case["eps"])
    return o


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
    rec: dict[str, list] = {"paper": [], "team_alarm": [], "spoofed": [], "inside": [], "within": []}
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
        rec["spoofed"].append((o[..., lay["team_verdict"]][..., 0] == 1) & live)
        rec["inside"].append(world.in_zone & live)
        rec["within"].append((np.abs(world.r - world.r_hat) <= zeta).all(axis=-1))
        active &= ~(out["terminated"] | out["truncated"])
    arrays = {k: np.stack(v).reshape(len(v), E * N) for k, v in rec.items()}
    arrays["steps"] = np.repeat(steps, N)
    return {"dt": c.dt, "wall_s": time.perf_counter() - t0, **arrays}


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
    delays = []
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
    return {
        "passes": n,
        "detected": detected,
        "before_zeta": in_time,
        "delay_median_s": float(np.median(delays)) if delays else None,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=400, help="attack-free missions (at least 50 UAV-hours at 400)")
    ap.add_argument("--attack-seeds", type=int, default=100, help="missions per attacked case")
    args = ap.parse_args()
    results = {}
    for case in CASES:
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
    machine = f"{platform.machine()}, {platform.processor() or 'unknown processor'}, Python {platform.python_version()}"
    meta = {"command": "python benchmarks/team_monitor.py " + " ".join(sys.argv[1:]), "machine": machine}
    meta.update(seeds=args.seeds, attack_seeds=args.attack_seeds)
    write("team_monitor", {"meta": meta, "results": results}, render)


def render(data: dict) -> str:
    """``team_monitor.md`` from ``team_monitor.json``."""
    m, res = data["meta"], data["results"]
    free = res["attack-free"]
    rate = lambda q: f"{q['per_uav_hour']:.2f} [{q['ci95'][0]:.2f}, {q['ci95'][1]:.2f}] ({q['onsets']})"  # noqa: E731
    first = table(
        ["monitor", "alarm onsets per UAV-hour [95 %] (onsets)"],
        [["paper's (its alarm)", rate(free["paper"])], ["team: its CUSUM (`team_alarm`)", rate(free["team_alarm"])],
         ["team: verdict spoofed (`team_verdict` = 1)", rate(free["spoofed"])]],
    )  # fmt: skip

    def cell(q: dict) -> str:
        if not q["passes"]:
            return "-"
        delay = "-" if q["delay_median_s"] is None else f"{q['delay_median_s']:.1f} s"
        return f"{q['detected']}/{q['passes']}, {q['before_zeta']} before zeta, median delay {delay}"

    rows = [[name, cell(q["paper"]), cell(q["team"])] for name, q in res.items() if name != "attack-free"]
    second = table(["attack", "paper's monitor: passes detected", "team monitor: passes detected"], rows)
    return section(
        "team_monitor",
        f"The `paper` mission with ranging on, flown by `pd_only`, both monitors on the same flights. Attack-free: "
        f"{m['seeds']} missions, {free['uav_hours']:.1f} UAV-hours, the spoofer 1,000 km away; the team monitor's "
        "budget is 1 onset per UAV-hour for its CUSUM and for each link's test.",
        m["command"],
        m.get("machine"),
        first,
        f"Under attack, {m['attack_seeds']} missions a case: each UAV's first pass through the zone, detected while "
        "inside (the paper's alarm; the team's verdict spoofed), how many of those before the estimate's error left "
        "`zeta`, and the median delay from entry.",
        second,
    )


if __name__ == "__main__":
    main()
