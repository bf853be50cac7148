"""Do random missions of large teams complete? The scripted ``bilevel`` policy flies
``scenario="random"`` missions of ``--sizes`` UAVs (``--seeds`` scenario seeds each, on the ``ring``
graph, and on the ``complete`` graph up to ``--complete-max`` UAVs) to the end: every UAV arrived
(terminated) or ``max_steps`` (truncated).

Per mission: steps, ``max_steps``, whether every UAV arrived and how many did, the arrival spread
and mission time (s), how many UAVs entered the spoofer's zone, the escape controller's solves and
failures, the scenario's ``rho / k_e`` and ``k_s``, where the UAVs that did not arrive ended and which arrived last, the wall time of the mission (split into the env's
``step`` and the policy's ``act``), env-steps/s and agent-steps/s, and the time to generate the
scenario. Writes ``large_teams.json`` and ``.md`` to ``--out`` after every mission, so an
interruption keeps the finished ones; ``--resume`` skips the missions already in the JSON.

One process; BLAS and numba thread pools are limited to one thread unless set in the environment.

    python benchmarks/large_teams.py [--sizes 100 300 1000] [--seeds 2] [--graphs ring complete]
        [--complete-max 100] [--out benchmarks/results] [--resume]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shlex  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _results import section, table  # noqa: E402

OUT = Path(__file__).parent / "results"
ESC_KEYS = ("esc_solves", "esc_failures", "esc_solve_ms_median", "esc_solve_ms_p95", "esc_solve_ms_max")


def fly(num_agents: int, scenario_seed: int, graph: str, policy_name: str = "bilevel", seed: int = 0) -> dict:
    """One mission to the end; its metrics."""
    from uavspoof_env import baselines, random_scenario, uav_spoof_v0

    t0 = time.perf_counter()
    random_scenario(scenario_seed, num_agents, graph=graph)  # timed alone (the env builds its own)
    t_gen = time.perf_counter() - t0
    t0 = time.perf_counter()
    env = uav_spoof_v0.parallel_env(scenario="random", scenario_seed=scenario_seed, num_agents=num_agents, graph=graph)
    policy = baselines.make_policy(policy_name, env)
    t_build = time.perf_counter() - t0
    cfg = env.config
    agents = list(env.possible_agents)
    t0 = time.perf_counter()
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    t_reset = time.perf_counter() - t0
    entered = np.zeros(len(agents), dtype=bool)
    steps, t_act, t_step = 0, 0.0, 0.0
    t_mission = time.perf_counter()
    while env.agents:
        t0 = time.perf_counter()
        action = policy.act(obs)
        t1 = time.perf_counter()
        obs, rewards, terms, truncs, infos = env.step(action)
        t2 = time.perf_counter()
        t_act += t1 - t0
        t_step += t2 - t1
        steps += 1
        entered |= np.fromiter((infos[a]["in_zone"] for a in agents), dtype=bool, count=len(agents))
    wall = time.perf_counter() - t_mission
    arrival = np.array([infos[a]["arrival_step"] for a in agents])
    s_final = np.array([infos[a]["s"] for a in agents], dtype=float)
    all_arrived = bool((arrival >= 0).all())
    stats = policy.stats() if hasattr(policy, "stats") else {}
    goals = np.asarray(cfg.control_points)[:, 3]
    missing = [  # the UAVs that did not arrive: where they ended
        {
            "uav": int(i),
            "final_s": float(s_final[i]),
            "distance_to_goal_m": float(np.linalg.norm(np.asarray(infos[agents[i]]["x"])[:2] - goals[i])),
            "entered_zone": bool(entered[i]),
        }
        for i in np.flatnonzero(arrival < 0)
    ]
    order = np.argsort(np.where(arrival >= 0, arrival, np.iinfo(np.int64).max), kind="stable")
    latest = [  # the last three to arrive: how long after the median arrival, and were they spoofed
        {"uav": int(i), "after_median_s": float((arrival[i] - np.median(arrival)) * cfg.dt), "entered_zone": bool(entered[i])}
        for i in order[-3:]
        if arrival[i] >= 0
    ]
    return {
        "num_agents": num_agents,
        "graph": graph,
        "scenario_seed": scenario_seed,
        "seed": seed,
        "policy": policy_name,
        "steps": steps,
        "max_steps": cfg.max_steps,
        "all_arrived": all_arrived,
        "arrived": int((arrival >= 0).sum()),
        "arrival_spread_s": float((arrival.max() - arrival.min()) * cfg.dt) if all_arrived else None,
        "mission_time_s": float(arrival.max() * cfg.dt) if all_arrived else None,
        "final_s_min": float(s_final.min()),
        "uavs_in_zone": int(entered.sum()),
        "not_arrived": missing,
        "latest_arrivals": latest,
        **{k: stats.get(k) for k in ESC_KEYS},
        "rho": cfg.rho,
        "rho_over_k_e_m": cfg.rho / cfg.k_e,
        "k_e": cfg.k_e,
        "k_s": cfg.k_s,
        "r_effect": cfg.r_effect,
        "generate_s": t_gen,
        "build_s": t_build,
        "reset_s": t_reset,
        "wall_s": wall,
        "env_step_s": t_step,
        "policy_act_s": t_act,
        "env_steps_per_s": steps / wall,
        "agent_steps_per_s": steps * num_agents / wall,
    }


def _meta(argv: list[str]) -> dict:
    import uavspoof_env

    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent, timeout=10
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {
        "command": "python benchmarks/large_teams.py " + shlex.join(argv),
        "machine": platform.platform(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "git_commit": commit,
        "uavspoof_env": str(Path(uavspoof_env.__file__).parent),
        "threads": {
            v: os.environ.get(v) for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
        },
    }


def _fmt(v, spec: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return format(v, spec)


def write(runs: list[dict], meta: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"meta": meta, "missions": runs}, indent=1)
    (out / "large_teams.json").write_text(text)
    (out / "large_teams.md").write_text(render(json.loads(text)))  # from the file's text, as a re-render reads it


def render(data: dict) -> str:
    """``large_teams.md`` from ``large_teams.json``."""
    meta, runs = data["meta"], data["missions"]
    rows = [
        [r["num_agents"], r["graph"], r["scenario_seed"], f"{r['steps']:,}", f"{r['max_steps']:,}", _fmt(r["all_arrived"]),
         r["arrived"], _fmt(r["arrival_spread_s"], ".1f"), _fmt(r["mission_time_s"], ".1f"), f"{r['rho_over_k_e_m']:.1f}",
         f"{r['k_s']:.3g}", r["uavs_in_zone"], f"{_fmt(r['esc_solves'])} ({_fmt(r['esc_failures'])})", f"{r['wall_s']:.1f}",
         f"{r['env_step_s']:.1f} / {r['policy_act_s']:.1f}", f"{r['env_steps_per_s']:,.0f}", f"{r['agent_steps_per_s']:,.0f}",
         f"{1e3 * r['generate_s']:.1f}"]
        for r in runs
    ]  # fmt: skip
    missions = table(
        ["N", "graph", "scenario seed", "steps", "max steps", "all arrived", "arrived", "spread (s)", "mission time (s)",
         "rho / k_e (m)", "k_s", "UAVs in zone", "ESC solves (failures)", "wall (s)", "env step / policy (s)", "env-steps/s",
         "agent-steps/s", "generate (ms)"],
        rows,
    )  # fmt: skip
    done = [r for r in runs if r["all_arrived"]]
    after = [f"{len(done)} of {len(runs)} missions: every UAV arrived."]
    missed = [r for r in runs if r.get("not_arrived")]
    if missed:
        lines = []
        for r in missed:
            where = "; ".join(
                f"UAV {m['uav']}: s = {m['final_s']:.3f}, {m['distance_to_goal_m']:.1f} m from its goal, "
                + ("spoofed" if m["entered_zone"] else "never in the zone")
                for m in r["not_arrived"]
            )
            lines.append(f"- N = {r['num_agents']}, {r['graph']}, scenario seed {r['scenario_seed']}: {where}")
        after.append("UAVs that did not arrive (arrival radius 5 m), where they ended:\n\n" + "\n".join(lines))
    sizes = sorted({r["num_agents"] for r in runs})
    policies = sorted({r["policy"] for r in runs})
    what = (
        f"Random missions of {sizes[0]:,} to {sizes[-1]:,} UAVs flown to the end by "
        f"{', '.join(f'`{p}`' for p in policies)}, one process."
        if runs
        else "No mission flown yet."
    )
    if meta.get("note"):
        what += f" {meta['note']}"
    commit = f"; commit `{meta['git_commit'][:7]}`" if meta.get("git_commit") else ""
    return section(
        "large_teams",
        what,
        meta["command"],
        f"{meta['machine']}, {meta['cpu_count']} CPUs, Python {meta['python']}, numpy {meta['numpy']}{commit}",
        missions,
        *after,
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000], help="team sizes")
    ap.add_argument("--seeds", type=int, default=2, help="scenario seeds 0 .. seeds-1 per size and graph")
    ap.add_argument("--graphs", nargs="+", default=["ring", "complete"], help="communication graphs")
    ap.add_argument("--complete-max", type=int, default=100, help="fly the complete graph only up to this size")
    ap.add_argument("--policy", default="bilevel")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for large_teams.json and .md")
    ap.add_argument("--resume", action="store_true", help="keep and skip the missions already in the JSON")
    ap.add_argument("--note", default=None, help="a remark stored with the results (e.g. which tree was measured)")
    args = ap.parse_args(argv)

    meta = {**_meta(argv), "note": args.note}
    runs: list[dict] = []
    path = args.out / "large_teams.json"
    if args.resume and path.exists():
        runs = json.loads(path.read_text())["missions"]
    done = {(r["num_agents"], r["graph"], r["scenario_seed"], r["policy"]) for r in runs}
    for n in args.sizes:
        for graph in args.graphs:
            if graph == "complete" and n > args.complete_max:
                continue
            for scenario_seed in range(args.seeds):
                if (n, graph, scenario_seed, args.policy) in done:
                    continue
                r = fly(n, scenario_seed, graph, args.policy)
                runs.append(r)
                write(runs, meta, args.out)
                print(
                    f"N={n} {graph} seed {scenario_seed}: {r['steps']} steps (max {r['max_steps']}), "
                    f"arrived {r['arrived']}/{n}, spread {_fmt(r['arrival_spread_s'], '.1f')} s, "
                    f"{r['wall_s']:.1f} s wall, {r['env_steps_per_s']:.0f} env-steps/s",
                    flush=True,
                )
    write(runs, meta, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
