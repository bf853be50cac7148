"""``uavspoof evaluate``: policies on a fixed, seeded suite that training never samples.

Suites:

- ``heldout``: episode ``i`` flies the ``paper`` scenario when ``i % 4 == 0`` (``r_effect`` cycling
  through 15-70 m), otherwise ``random_scenario(HELDOUT_BASE + i)`` with 3 UAVs (odd ``i``) or 5
  (even ``i``), a ramping bias with probability 0.3. Training draws scenario seeds below
  ``agents.envs.TRAIN_SEEDS[1] = 1e8``; ``HELDOUT_BASE = 1e9``.
- ``hard``: the tier where the bi-level baseline is measurably imperfect: episode ``i`` flies
  ``random_scenario(HARD_BASE + i)`` with 5 UAVs (even ``i``) or 6 (odd ``i``) and a bias that
  always ramps up (over 5-20 s), so that detections come late and escapes are tight.
- ``paper``: the ``paper`` scenario, ``r_effect`` cycling through {15, 30, 50, 60, 70}.

Each episode is appended to ``DIR/episodes.jsonl`` as it finishes (:mod:`baselines.store`: a rerun
reuses the stored episodes whose policy, model file, suite episode and code are unchanged);
``DIR/results.json`` and ``DIR/results.md`` hold the tables of :mod:`agents.report`: per policy,
each metric with a 95 % interval, and the paired differences against ``bilevel``. Policies run in
parallel processes.
"""

from __future__ import annotations

import json
from concurrent.futures import as_completed
from pathlib import Path

from agents.report import markdown, summarise

HELDOUT_BASE = 10**9
HARD_BASE = 2 * 10**9
SUITES = ("heldout", "hard", "paper")
RADII = (15.0, 30.0, 50.0, 60.0, 70.0)
SCRIPTED = ("bilevel", "pd_only", "pd_detect")


def suite_episode(suite: str, i: int) -> dict:
    """``(scenario, overrides)`` of episode ``i`` of a suite, and the reset seed."""
    if suite not in SUITES:
        raise ValueError(f"suite: must be one of {SUITES}, got {suite!r}")
    if suite == "hard":
        return {
            "scenario": "random",
            "overrides": {"scenario_seed": HARD_BASE + i, "num_agents": 6 if i % 2 else 5, "ramp_probability": 1.0},
            "seed": i,
        }
    if suite == "paper" or i % 4 == 0:
        return {
            "scenario": "paper",
            "overrides": {"r_effect": RADII[(i // (4 if suite == "heldout" else 1)) % len(RADII)]},
            "seed": i,
        }
    return {"scenario": "random", "overrides": {"scenario_seed": HELDOUT_BASE + i, "num_agents": 3 if i % 2 else 5}, "seed": i}


def _make(spec: str, env):
    import baselines

    if spec in SCRIPTED:
        return baselines.make_policy(spec, env)
    from agents.policy import load_policy

    return load_policy(spec, env)


def _run(spec: str, suite: str, indices: list[int]) -> list[dict]:
    from baselines.rollout import run_episode
    from uavspoof_env import uav_spoof_v0

    if spec not in SCRIPTED:  # a learned policy: torch, one thread per worker process
        import torch

        torch.set_num_threads(1)
    out = []
    for i in indices:
        ep = suite_episode(suite, i)
        env = uav_spoof_v0.parallel_env(scenario=ep["scenario"], **ep["overrides"])
        res = run_episode(env, _make(spec, env), ep["seed"])
        res.pop("policy_stats", None)
        res.update({"policy": spec, "suite": suite, "index": i, "scenario": env.config.name, "num_agents": env.config.num_agents})
        out.append(res)
    return out


def policy_spec(spec: str) -> dict:
    """The policy part of a stored episode's spec: a scripted policy by name, a learned one by the
    hashes of its model and settings files (so a retrained model in the same folder runs again)."""
    from baselines.store import file_hash, version

    if spec in SCRIPTED:
        return {"policy": spec, "policy_options": {}}
    from agents.policy import model_files

    model, settings = model_files(spec)
    libs = {lib: version(lib) for lib in ("torch", "stable_baselines3", "ray")}
    return {"policy": spec, "model_sha256": file_hash(model), "settings_sha256": file_hash(settings)} | libs


def episode_spec(policy: dict, suite: str, i: int) -> dict:
    """What determines stored episode ``i`` of a suite for a policy (:func:`policy_spec`)."""
    from baselines.store import code_version

    return {"command": "evaluate", **policy, "suite": suite, "index": i, **suite_episode(suite, i), "code": code_version()}


def evaluate(
    policies: list[str],
    suite: str,
    episodes: int,
    out: str | Path,
    workers: int = 2,
    backend: str = "process",
    address: str | None = None,
) -> dict:
    """Fly ``episodes`` suite episodes per policy on ``backend`` (:mod:`baselines.backends`),
    reusing the stored ones that match, and write ``results.json`` / ``results.md``."""
    from tqdm import tqdm

    from baselines import store
    from baselines.backends import executor

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "episodes.jsonl"
    policies = list(dict.fromkeys(policies))
    specs: dict[tuple[str, int], dict] = {}  # (policy, index) -> what determines that episode
    for p in policies:
        pol = policy_spec(p)
        specs |= {(p, i): episode_spec(pol, suite, i) for i in range(episodes)}
    found, _ = store.reuse(log, specs.values())
    done = {k: found[h] for k, s in specs.items() if (h := store.spec_hash(s)) in found}
    jobs = []
    chunk = max(1, episodes // (2 * max(workers, 1)) or 1)
    for spec in policies:
        idx = [i for i in range(episodes) if (spec, i) not in done]
        jobs += [(spec, idx[j : j + chunk]) for j in range(0, len(idx), chunk)]
    with executor(backend, workers, address) as pool, store.EpisodeLog(log) as fh:
        futs = [pool.submit(_run, spec, suite, idx) for spec, idx in jobs]
        with tqdm(total=sum(len(i) for _, i in jobs), desc="episodes", unit="ep") as bar:
            for fut in as_completed(futs):
                for e in fut.result():
                    done[e["policy"], e["index"]] = fh.append(specs[e["policy"], e["index"]], e)
                    bar.update(1)
    eps = [done[s, i] for s in policies for i in range(episodes)]
    summary = summarise(eps)
    from agents.report import headline_success

    by_episode = {p: [float(headline_success(done[p, i])) for i in range(episodes)] for p in policies}
    (out / "results.json").write_text(
        json.dumps({"suite": suite, "episodes": episodes, "summary": summary, "headline_by_episode": by_episode}, indent=1)
    )
    (out / "results.md").write_text(markdown(summary))
    return summary


def main(args) -> int:
    summary = evaluate(
        args.policy,
        args.suite,
        args.episodes,
        args.out,
        args.workers,
        getattr(args, "backend", "process"),
        getattr(args, "address", None),
    )
    print(markdown(summary))
    return 0
