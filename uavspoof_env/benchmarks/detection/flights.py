"""What the detection benchmark flies: the cases on the ``paper`` mission, each flown by ``pd_only``
with every seed at once in one batched world (a generator per world), and the ``bilevel`` episodes
of the false-alarm cost, one at a time (the policy keeps state per UAV).

Every ``pd_only`` case flies with inter-UAV ranging and the team monitor on: they draw from
generators of their own and gate nothing, so the flights and the paper's monitor are as without
them, and the team monitor judges the same flights (its gate, the verdict "spoofed" or
"ambiguous", is its alarm here)."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

BIASES = (2.0, 5.0, 10.0, 20.0)  # m, along the paper's bias direction (1, 1) / sqrt(2)
RAMPS = (0.0, 10.0, 30.0)  # s: 0 the paper's constant bias, otherwise a linear ramp to the full bias
CAPTURE_DISTANCES = (20.0, 50.0, 100.0)  # m from the zone's centre to the capture point, along (1, 1) / sqrt(2)
STEALTH_MARGINS = (0.01, 0.05, 0.1, 0.2, 0.5)  # eps: the stealthy attacker keeps S_k <= (1 - eps) h
STEALTH_BIASES = (10.0, 30.0)  # m: the offset the stealthy attacker aims at, along (1, 1) / sqrt(2)
SILENT_ALPHA = 1e-300  # in-loop threshold chi2_2(alpha) / (1 - delta) = 1625, which S_k never reaches here
FAR_AWAY = (1e6, 1e6)  # m: the spoofer of the attack-free runs, 1000 km off
SEEDS = 500  # a case; every seed of a case flies at once
COST_SEEDS = 200  # bilevel episodes per monitor for the false-alarm cost
STEALTH_COST_SEEDS = 50  # bilevel episodes per target bias against the stealthy attacker
STEALTH_COST_EPS = 0.1  # the stealthy attacker's eps there (the setting's default)
COST_CHUNK = 10  # bilevel episodes per task of the process pool
TEAM = {"ranging": True, "team_monitor": True}  # the team monitor beside the paper's, gating nothing
TEAM_ALARM_SCORE = 1e9  # the team CUSUM's score at a step it alarms (it restarts at 0 then)
REACQUIRE_WINDOW = 20  # steps: the paper's monitor with GPS re-acquisition (reacquire_window)
# the bilevel missions' monitors: the paper's live, its alarm off, the team's gating GPS, the paper's re-acquiring
COST_MONITORS = ("live", "recorded", "team", "reacquire")
SCENARIO, POLICY = "paper", "pd_only"
DIRECTION = (1.0 / math.sqrt(2.0), 1.0 / math.sqrt(2.0))  # the paper's bias direction


def cases(biases=BIASES, ramps=RAMPS) -> list[dict]:
    """The offset law's flights: attack-free, then each bias and ramp, each with the live monitor
    (the default ``alpha``: its alarms drop GPS) and recorded (the alarm switched off)."""
    out = []
    for monitor in ("live", "recorded"):
        out.append({"name": f"attack-free/{monitor}", "monitor": monitor, "law": "offset", "bias_m": 0.0, "ramp_s": 0.0})
        for b in biases:
            for r in ramps:
                name = f"bias {b:g} m, ramp {r:g} s/{monitor}"
                out.append({"name": name, "monitor": monitor, "law": "offset", "bias_m": b, "ramp_s": r})
    return out


def law_cases(capture=CAPTURE_DISTANCES, ramps=RAMPS, margins=STEALTH_MARGINS, stealth_biases=STEALTH_BIASES) -> list[dict]:
    """The other bias laws' flights, live monitor only: capture at each distance and ramp, and the
    stealthy attacker at each target bias and ``eps`` (it reads the live monitor's state, so a
    recorded run, whose threshold is out of reach, would let it inject the full offset)."""
    out = []
    for dist in capture:
        for r in ramps:
            name = f"capture {dist:g} m, ramp {r:g} s/live"
            out.append({"name": name, "monitor": "live", "law": "capture", "capture_m": dist, "ramp_s": r})
    for b in stealth_biases:
        for eps in margins:
            name = f"stealthy {b:g} m, eps {eps:g}/live"
            out.append({"name": name, "monitor": "live", "law": "stealthy", "bias_m": b, "eps": eps, "ramp_s": 0.0})
    return out


def attack_free(case: dict) -> bool:
    return case["law"] == "offset" and case["bias_m"] == 0.0


def overrides(case: dict, max_steps: int | None = None) -> dict:
    """The case's settings on top of the ``paper`` mission."""
    from uavspoof_env import make_scenario

    o: dict[str, Any] = dict(TEAM)
    if attack_free(case):
        o.update(bias=(0.0, 0.0), attacker=FAR_AWAY)
    elif case["law"] == "capture":
        ax, ay = make_scenario(SCENARIO).attacker
        dist = case["capture_m"]
        o.update(bias_law="capture", capture_point=(ax + dist * DIRECTION[0], ay + dist * DIRECTION[1]))
        o["bias_ramp_time"] = case["ramp_s"]
    else:
        b = case["bias_m"]
        o.update(bias=(b * DIRECTION[0], b * DIRECTION[1]), bias_ramp_time=case["ramp_s"])
        if case["law"] == "stealthy":
            o.update(bias_law="stealthy", stealth_margin=case["eps"])
    if case["monitor"] == "recorded":
        o["alpha"] = SILENT_ALPHA
    if max_steps is not None:
        o["max_steps"] = max_steps
    return o


def fly_case(task: dict) -> dict:
    """Fly all seeds of one case with ``pd_only`` in one batched world and return, per UAV
    (column ``e * N + i``; under attack only the UAVs that entered the zone), the CUSUM state,
    alarm and zone flag per step ``(T, columns)``, the steps each episode lasted, where the
    attack-free alarms began and, for the stealthy law, the true estimation error ``r - r_hat``
    ``(T, columns, 2)``."""
    from uavspoof_env import baselines, make_scenario, uav_spoof_v0
    from uavspoof_env.sim.world import World

    case, seeds = task["case"], task["seeds"]
    env = uav_spoof_v0.parallel_env(scenario=SCENARIO, **overrides(case, task.get("max_steps")))
    policy = baselines.make_policy(POLICY, env)
    c = env.config
    zone = make_scenario(SCENARIO)  # the mission's true geometry, for the attack-free runs
    free, stealthy = attack_free(case), case["law"] == "stealthy"
    E, N = len(seeds), c.num_agents
    world = World(c, n_worlds=E)
    world.seed(list(seeds))
    world.reset()
    policy.reset(None)
    S, alarm, inside, pos, err, team, team_S = [], [], [], [], [], [], []
    from uavspoof_env.core.team import CLEAR
    from uavspoof_env.sim.observation import config_layout

    lay = config_layout(c)
    col_verdict, col_S, col_alarm = lay["team_verdict"].start, lay["team_S"].start, lay["team_alarm"].start
    steps = np.zeros(E, dtype=np.int64)
    active = np.ones(E, dtype=bool)
    t0 = time.perf_counter()
    while active.any():
        obs = world.observations().reshape(E * N, -1).astype(float)
        out = world.step(policy.act_array(obs).astype(np.float32).reshape(E, N, -1))
        steps[active] += 1
        S.append(world.S.copy())
        alarm.append(world.alarm.copy())
        o = world.observations()
        team.append(o[..., col_verdict] != CLEAR)  # spoofed or ambiguous: what gates GPS with gps_monitor="team"
        # its CUSUM as a score: it restarts at 0 on an alarm, so an alarm step scores above every threshold
        team_S.append(np.where(o[..., col_alarm] > 0, TEAM_ALARM_SCORE, o[..., col_S]).astype(np.float32))
        if free:
            r = world.r.copy()
            pos.append(r.astype(np.float32))
            inside.append(np.hypot(r[..., 0] - zone.attacker[0], r[..., 1] - zone.attacker[1]) < zone.r_effect)
        else:
            inside.append(world.in_zone.copy())
        if stealthy:
            err.append((world.r - world.r_hat).astype(np.float32))
        active &= ~(out["terminated"] | out["truncated"])
    wall = time.perf_counter() - t0
    T = len(S)
    valid = np.repeat((np.arange(T)[:, None] < steps[None, :]), N, axis=1)  # (T, E * N)
    res = {
        "case": case,
        "dt": c.dt,
        "delta": c.delta,
        "threshold": world.threshold,
        "zeta": tuple(c.zeta[:2]),
        "steps": steps,
        "wall_s": wall,
        "S": np.stack(S).reshape(T, E * N),
        "alarm": np.stack(alarm).reshape(T, E * N) & valid,
        "team": np.stack(team).reshape(T, E * N) & valid,
        "team_S": np.stack(team_S).reshape(T, E * N),
        "inside": np.stack(inside).reshape(T, E * N) & valid,
        "valid": valid,
    }
    if err:
        res["err"] = np.stack(err).reshape(T, E * N, 2)
    if pos:
        xy = np.stack(pos).reshape(T, E * N, 2)
        onset = res["alarm"] & ~np.vstack([np.zeros((1, E * N), dtype=bool), res["alarm"][:-1]])
        res["onset_xy"] = xy[onset]
        res["team_onset_inside"] = res["inside"][res["team"] & ~np.vstack([np.zeros((1, E * N), dtype=bool), res["team"][:-1]])]
        res["onset_inside"] = res["inside"][onset]
        res["control_points"] = np.asarray(zone.control_points)
    else:  # only the UAVs that met the spoofer are measured: keep their columns
        cols = res["inside"].any(axis=0)
        res.update({k: res[k][:, cols] for k in ("S", "alarm", "inside", "valid", "err", "team", "team_S") if k in res})
    return res


def cost_overrides(monitor: str, max_steps: int | None = None, stealthy_m: float | None = None) -> dict:
    """The ``bilevel`` missions: the ``paper`` zone where it is, bias 0 (nothing is spoofed, and only
    a false alarm inside can reveal the zone; ``recorded`` switches the alarm off) or, given
    ``stealthy_m``, the stealthy attacker aiming at that offset. ``team``: the team monitor's
    verdict gates GPS (``gps_monitor="team"``); ``reacquire``: the paper's monitor with GPS
    re-acquisition."""
    o: dict[str, Any] = {"bias": (0.0, 0.0)}
    if stealthy_m is not None:
        o = {"bias": (stealthy_m * DIRECTION[0], stealthy_m * DIRECTION[1]), "bias_law": "stealthy"}
        o["stealth_margin"] = STEALTH_COST_EPS
    if monitor == "recorded":
        o["alpha"] = SILENT_ALPHA
    elif monitor == "team":
        o |= TEAM | {"gps_monitor": "team"}
    elif monitor == "reacquire":
        o["reacquire_window"] = REACQUIRE_WINDOW
    if max_steps is not None:
        o["max_steps"] = max_steps
    return o


def fly_bilevel(task: dict) -> list[dict]:
    """Fly ``bilevel`` on every seed of the task at once (one batched world,
    :func:`uavspoof_env.harness.batch_rollout.fly_batch`: the episodes of one at a time) and return per
    episode its metrics, which UAVs came to know the zone, and per UAV whether it arrived, its
    alarm at the end and its true error ``||r - r_hat||`` then."""
    from uavspoof_env import baselines
    from uavspoof_env.harness.batch_rollout import fly_batch
    from uavspoof_env.sim.batch import scenario_config

    config = scenario_config(SCENARIO, cost_overrides(task["monitor"], task.get("max_steps"), task.get("stealthy_m")))

    def at_end(w, e: int) -> dict:
        return {
            "attacker_known": w.attacker_known[e].tolist(),
            "alarm_at_end": w.alarm[e].tolist(),
            "error_at_end_m": np.hypot(*(w.r[e] - w.r_hat[e]).T).tolist(),
        }

    seeds = list(task["seeds"])
    records = fly_batch([config] * len(seeds), seeds, lambda env: baselines.make_policy("bilevel", env), at_end)
    out = []
    for seed, r in zip(seeds, records):
        out.append(
            {
                "monitor": task["monitor"],
                "stealthy_m": task.get("stealthy_m"),
                "seed": seed,
                "steps": r["steps"],
                "terminated": r["terminated"],
                "mission_time_s": r["mission_time_s"],
                "arrival_spread_s": r["arrival_spread_s"],
                "control_effort": float(sum(r["control_effort"])),
                "attacker_known": r["attacker_known"],
                "zone_passes": len(r["attacked"]),
                "in_zone_uavs": [int(a["agent"].split("_")[1]) for a in r["attacked"]],
                "max_error_in_zone_m": [a["max_error_in_zone_m"] for a in r["attacked"]],
                "arrived": (np.asarray(r["arrival_step"]) >= 0).tolist(),
                "alarm_at_end": r["alarm_at_end"],
                "error_at_end_m": r["error_at_end_m"],
                "esc_solves": r["policy_stats"].get("esc_solves", 0),
                "wall_s": r["wall_s"],
            }
        )
    return out


def _fly_task(task: dict):
    return fly_bilevel(task) if task.get("bilevel") else fly_case(task)


def fly(
    todo: list[dict],
    seeds: list[int],
    workers: int,
    max_steps: int | None,
    cost_seeds: int = 0,
    stealth_biases=(),
    stealth_seeds: int = 0,
) -> tuple[dict[str, dict], list[dict]]:
    """Every case, ``cost_seeds`` bilevel episodes per monitor and ``stealth_seeds`` per stealthy
    target bias, in ``workers`` processes (in this one for ``workers <= 1``): ``(runs by case name,
    bilevel episodes)``."""
    tasks: list[dict[str, Any]] = []
    groups = [(m, None, cost_seeds) for m in ("live", "recorded", "team")]
    groups += [(m, b, stealth_seeds) for b in stealth_biases for m in ("live", "team", "reacquire")]
    for monitor, stealthy_m, n in groups:
        for i in range(0, n, COST_CHUNK):
            chunk = list(range(i, min(i + COST_CHUNK, n)))
            tasks.append({"bilevel": True, "monitor": monitor, "stealthy_m": stealthy_m, "seeds": chunk, "max_steps": max_steps})
    tasks += [{"case": c, "seeds": seeds, "max_steps": max_steps} for c in todo]  # the bilevel chunks, the longest, first
    if workers <= 1:
        results = [_fly_task(t) for t in tasks]
    else:
        from uavspoof_env.harness.rollout import worker_pool

        with worker_pool(min(workers, len(tasks))) as pool:
            results = list(pool.map(_fly_task, tasks))
    runs = {r["case"]["name"]: r for r in results if isinstance(r, dict)}
    episodes = [e for r in results if isinstance(r, list) for e in r]
    return runs, episodes
