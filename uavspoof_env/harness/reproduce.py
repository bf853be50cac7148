"""``uavspoof reproduce``: the paper's simulation section with the bi-level baseline.

Runs ``bilevel``, ``pd_only`` and ``pd_detect`` on the ``paper`` preset for ``r_effect`` in
{15, 30, 50, 60, 70} and ``--seeds`` seeds, in parallel processes, appending each finished episode
to ``DIR/episodes.jsonl`` (:mod:`uavspoof_env.harness.store`: a rerun reuses the stored episodes whose
settings, policy, seed and code are unchanged, so an interruption loses nothing). Each
policy flies all seeds of a case at once in one batched world with a generator per world
(:func:`uavspoof_env.harness.batch_rollout.fly_batch`: the same episodes as one at a time). Then
writes the figures (PNG), ``metrics.json`` and ``metrics.md``. The traced episodes behind the
figures are cached in ``DIR/traces/`` (one pickle per spec hash, not committed), so a rerun that
reuses everything flies nothing.
"""

from __future__ import annotations

import json
import os
import pickle
import time
from concurrent.futures import as_completed
from pathlib import Path

import numpy as np

RADII = (15, 30, 50, 60, 70)
POLICIES = ("bilevel", "pd_only", "pd_detect")


def _episode(task: dict) -> dict:
    from uavspoof_env import baselines, uav_spoof_v0
    from uavspoof_env.harness.rollout import run_episode

    env = uav_spoof_v0.parallel_env(scenario=task["scenario"], **task.get("overrides", {}))
    policy = baselines.make_policy(task["policy"], env)
    res = run_episode(env, policy, task["seed"], trace=task.get("trace", False))
    res.update({k: task[k] for k in ("key", "policy", "scenario")})
    res["r_effect"] = env.config.r_effect
    return res


BATCHED = POLICIES  # all seeds of a case in one batched world


def _batch(task: dict) -> list[dict]:
    from uavspoof_env import baselines
    from uavspoof_env.harness.batch_rollout import fly_batch
    from uavspoof_env.sim.batch import scenario_config

    config = scenario_config(task["scenario"], task.get("overrides", {}))
    episodes = task["episodes"]
    records = fly_batch(
        [config] * len(episodes), [t["seed"] for t in episodes], lambda env: baselines.make_policy(task["policy"], env)
    )
    for rec, t in zip(records, episodes):
        rec.update({k: t[k] for k in ("key", "policy", "scenario")})
        rec["r_effect"] = config.r_effect
    return records


def _batched_tasks(tasks: list[dict]) -> list[dict]:
    """Group the scripted policies' episodes by case (policy, scenario, settings)."""
    groups: dict[str, dict] = {}
    for t in tasks:
        key = json.dumps([t["policy"], t["scenario"], t.get("overrides", {})], sort_keys=True)
        g = groups.setdefault(
            key, {k: t[k] for k in ("policy", "scenario")} | {"overrides": t.get("overrides", {}), "episodes": []}
        )
        g["episodes"].append(t)
    return list(groups.values())


def _tasks(seeds: int) -> list[dict]:
    tasks = []
    for policy in POLICIES:
        for r in RADII:
            for seed in range(seeds):
                tasks.append(
                    {
                        "key": f"{policy}/r{r}/s{seed}",
                        "policy": policy,
                        "scenario": "paper",
                        "seed": seed,
                        "overrides": {"r_effect": float(r)},
                    }
                )
    return tasks


def _figure_tasks() -> list[dict]:
    t = [
        {
            "key": f"trace/bilevel/r{r}",
            "policy": "bilevel",
            "scenario": "paper",
            "seed": 0,
            "trace": True,
            "overrides": {"r_effect": float(r)},
        }
        for r in RADII
    ]
    t.append(
        {
            "key": "trace/bilevel/no_attack",
            "policy": "bilevel",
            "scenario": "paper",
            "seed": 0,
            "trace": True,
            "overrides": {"r_effect": 0.0},
        }
    )
    for p in ("pd_only", "pd_detect"):
        t.append(
            {"key": f"trace/{p}/r30", "policy": p, "scenario": "paper", "seed": 0, "trace": True, "overrides": {"r_effect": 30.0}}
        )
    t.append({"key": "trace/bilevel/paper_literal", "policy": "bilevel", "scenario": "paper_literal", "seed": 0, "trace": True})
    return t


def episode_spec(task: dict) -> dict:
    """What determines a stored episode of this command (:mod:`uavspoof_env.harness.store`)."""
    from uavspoof_env.harness.store import code_version

    return {
        "command": "reproduce",
        "policy": task["policy"],
        "policy_options": {},
        "scenario": task["scenario"],
        "overrides": task.get("overrides", {}),
        "seed": task["seed"],
        "code": code_version((task["policy"],)),
    }


def fly(
    tasks: list[dict], fig_tasks: list[dict], log: Path, workers: int, backend: str = "process", address: str | None = None
) -> tuple[list[dict], dict]:
    """The record of each task, in order (stored ones reused when their spec matches, the others
    flown by ``backend`` with ``workers`` processes or CPUs (:mod:`uavspoof_env.harness.backends`) and appended
    to ``log`` as they finish), and the traced episodes of ``fig_tasks`` by key (flown every time,
    not stored)."""
    from tqdm import tqdm

    from uavspoof_env.harness import store
    from uavspoof_env.harness.backends import executor

    specs = [episode_spec(t) for t in tasks]
    done, _ = store.reuse(log, specs)
    run = [t | {"spec": s} for t, s in zip(tasks, specs) if store.spec_hash(s) not in done]
    cache = log.parent / "traces"
    traces, fig_run = {}, []
    for t in fig_tasks:  # the figures' traced episodes: from the cache where their spec is unchanged
        t = t | {"trace_file": cache / f"{store.spec_hash(episode_spec(t) | {'trace': True})}.pkl"}
        try:
            traces[t["key"]] = pickle.loads(t["trace_file"].read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError):
            fig_run.append(t)
    fig_tasks = fig_run
    single = [t for t in run if t["policy"] not in BATCHED]
    batches = _batched_tasks([t for t in run if t["policy"] in BATCHED])
    n = len(run) + len(fig_tasks)
    if n:
        print(
            f"flying {n} episodes ({len(run)} to store, {len(fig_tasks)} traced for the figures) on {workers} "
            f"worker{'s' if workers != 1 else ''}; the batched scripted cases come first and finish together, and "
            "after an install or an edit the step kernel compiles in each worker first (up to a minute before the bar moves)",
            flush=True,
        )
    with executor(backend, workers, address) as pool, store.EpisodeLog(log) as fh:
        futures = {pool.submit(_batch, b): b["episodes"] for b in batches}  # the long bilevel tasks after these
        futures |= {pool.submit(_episode, t): [t] for t in fig_tasks + single}
        with tqdm(total=sum(map(len, futures.values())), desc="episodes", unit="ep") as bar:
            for fut in as_completed(futures):
                res = fut.result()
                for rec, t in zip(res if isinstance(res, list) else [res], futures[fut]):
                    if "trace" in rec:
                        traces[rec["key"]] = rec
                        _write_trace(t["trace_file"], rec)
                    else:
                        rec = fh.append(t["spec"], rec)
                        done[rec["spec_hash"]] = rec
                bar.update(len(futures[fut]))
    return [done[store.spec_hash(s)] for s in specs], traces


def _write_trace(path: Path, rec: dict) -> None:
    """Cache a traced episode (written whole, then renamed: a kill leaves no half file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(rec, protocol=pickle.HIGHEST_PROTOCOL))
    os.replace(tmp, path)


def main(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = 1 if args.quick else args.seeds
    t0 = time.perf_counter()
    backend, address = getattr(args, "backend", "process"), getattr(args, "address", None)
    records, traces = fly(_tasks(seeds), _figure_tasks(), out / "episodes.jsonl", args.workers, backend, address)
    wall = time.perf_counter() - t0
    from uavspoof_env.harness import figures

    figures.write_all(traces, out)
    summary = summarise(records)
    literal = traces["trace/bilevel/paper_literal"]
    summary["paper_literal"] = {
        "steps": literal["steps"],
        "final_s": literal["trace"]["s"][-1].tolist(),
        "arrived": literal["terminated"],
        "note": "rho / k_e = 0.167 m is below the estimate noise: z = 0 almost always, the targets stall",
    }
    summary["wall_s"] = wall
    summary["seeds"] = seeds
    (out / "metrics.json").write_text(json.dumps({"summary": summary, "episodes": records}, indent=1))
    (out / "metrics.md").write_text(markdown(summary))
    print(markdown(summary))
    print(f"wrote {out}/ (figures, metrics.json, metrics.md) in {wall:.0f} s")
    return 0


def summarise(records: list[dict]) -> dict:
    rows = []
    for policy in POLICIES:
        for r in RADII:
            eps = [e for e in records if e["policy"] == policy and e["r_effect"] == r]
            if not eps:
                continue
            att = [a for e in eps for a in e["attacked"]]
            spreads = [e["arrival_spread_s"] for e in eps if e["arrival_spread_s"] is not None]
            solve = [t for e in eps for t in e["policy_stats"].get("esc_solve_ms", [])]
            rows.append(
                {
                    "policy": policy,
                    "r_effect": r,
                    "episodes": len(eps),
                    "all_arrived": sum(e["terminated"] for e in eps),
                    "attacked_uavs": len(att),
                    "escaped_in_time": sum(a["escaped_in_time"] for a in att),
                    "in_time_no_reentry": sum(a["escaped_in_time"] and not a["reentered"] for a in att),
                    "reentered": sum(a["reentered"] for a in att),
                    "spread_s_median": float(np.median(spreads)) if spreads else None,
                    "spread_s_max": float(np.max(spreads)) if spreads else None,
                    "spread_le_1s": sum(s <= 1.0 + 1e-9 for s in spreads),
                    "max_error_in_zone_m_median": float(np.median([a["max_error_in_zone_m"] for a in att])) if att else None,
                    "max_error_gps_denied_m_median": float(np.median([a["max_error_gps_denied_m"] for a in att]))
                    if att
                    else None,
                    "k_esc": sorted({a["k_esc"] for a in att}),
                    "mission_time_s_median": float(np.median([e["mission_time_s"] for e in eps if e["mission_time_s"]]))
                    if any(e["mission_time_s"] for e in eps)
                    else None,
                    "esc_solves": len(solve),
                    "esc_failures": sum(e["policy_stats"].get("esc_failures", 0) for e in eps),
                    "esc_solve_ms_median": float(np.median(solve)) if solve else None,
                    "esc_solve_ms_p95": float(np.percentile(solve, 95)) if solve else None,
                    "esc_solve_ms_max": float(np.max(solve)) if solve else None,
                }
            )
    return {"rows": rows}


def markdown(summary: dict) -> str:
    f = lambda v, p=1: "-" if v is None else (f"{v:.{p}f}" if isinstance(v, float) else str(v))  # noqa: E731
    lines = [
        "| policy | r_effect | episodes | all arrived | escaped by k_a+k_esc, no re-entry | re-entered | spread median / max (s) | spread <= 1 s | max error in zone, median (m) | ESC solve ms median / p95 / max | ESC failures |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary["rows"]:
        esc = (
            "-"
            if r["esc_solves"] == 0
            else f"{f(r['esc_solve_ms_median'])} / {f(r['esc_solve_ms_p95'])} / {f(r['esc_solve_ms_max'])}"
        )
        lines.append(
            f"| {r['policy']} | {r['r_effect']} | {r['episodes']} | {r['all_arrived']} | {r['in_time_no_reentry']}/{r['attacked_uavs']} | "
            f"{r['reentered']} | {f(r['spread_s_median'])} / {f(r['spread_s_max'])} | {r['spread_le_1s']} | "
            f"{f(r['max_error_in_zone_m_median'])} | {esc} | {r['esc_failures'] if r['esc_solves'] else '-'} |"
        )
    lit = summary.get("paper_literal")
    if lit:
        lines.append("")
        lines.append(
            f"`paper_literal` with `bilevel`: {lit['steps']} steps, final s = {[round(s, 4) for s in lit['final_s']]}, "
            f"all arrived: {lit['arrived']} ({lit['note']})."
        )
    return "\n".join(lines) + "\n"
