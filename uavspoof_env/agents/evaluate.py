"""``uavspoof evaluate``: policies on a fixed, seeded suite that training never samples.

Suites:

- ``heldout``: episode ``i`` flies the ``paper`` scenario when ``i % 4 == 0`` (``r_effect`` cycling
  through 15-70 m), otherwise ``random_scenario(HELDOUT_BASE + i)`` with 3 UAVs (odd ``i``) or 5
  (even ``i``), a ramping bias with probability 0.3. Training draws scenario seeds below
  ``uavspoof_env.agents.envs.TRAIN_SEEDS[1] = 1e8``; ``HELDOUT_BASE = 1e9``.
- ``hard``: the tier where the bi-level baseline is measurably imperfect: episode ``i`` flies
  ``random_scenario(HARD_BASE + i)`` with 5 UAVs (even ``i``) or 6 (odd ``i``) and a bias that
  always ramps up (over 5-20 s), so that detections come late and escapes are tight.
- ``paper``: the ``paper`` scenario, ``r_effect`` cycling through {15, 30, 50, 60, 70}.

A user's own missions (:func:`suite_missions`):

- ``random:A-B``: ``random_scenario(seed)`` for the scenario seeds ``A`` to ``B`` (both included),
  the team sizes of ``team_sizes`` in turn, reset seed = the episode's index;
- ``FILE.toml``: an array of ``[[missions]]`` tables, each with ``scenario`` (a preset name or a
  scenario TOML file, relative to the suite file), an optional reset ``seed`` (default: the
  index) and any setting overrides (``r_effect = 30.0``, ``num_agents = 5``, ...).

Policies (:func:`policy_spec`): a scripted name (``bilevel``, ``pd_only``, ``pd_detect``), a run
folder of ``uavspoof train``, ``module:callable`` (``callable(env)`` returns an object with the
project's policy interface, :class:`uavspoof_env.policy.Policy`; the module is imported with the
working directory on ``sys.path``), or, through the Python API, such a callable itself. A
``module:callable`` policy is keyed in the store by its module's source file: edit the module and
its episodes fly again.

A policy's missions fly as batched worlds (:func:`batches`, :mod:`uavspoof_env.harness.batch_rollout`: one
world per mission, grouped by what one world compiles for, at most :data:`BATCH_WORLDS` a batch;
the records of one episode at a time), the batches in parallel processes. Each batch's episodes
are appended to ``DIR/episodes.jsonl`` as it finishes (:mod:`uavspoof_env.harness.store`: a rerun reuses the
stored episodes whose policy, model file, suite episode and behaviour versions are unchanged);
``DIR/results.json`` and ``DIR/results.md`` hold the tables of :mod:`uavspoof_env.agents.report`: per policy,
each metric with a 95 % interval, and the paired differences against ``bilevel``.
"""

from __future__ import annotations

import importlib
import inspect
import json
import pickle
import re
import sys
import tomllib
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import as_completed
from pathlib import Path
from typing import Any

from uavspoof_env.agents.report import markdown, summarise

HELDOUT_BASE = 10**9
HARD_BASE = 2 * 10**9
SUITES = ("heldout", "hard", "paper")
RADII = (15.0, 30.0, 50.0, 60.0, 70.0)
SCRIPTED = ("bilevel", "pd_only", "pd_detect")
BATCH_WORLDS = 64  # worlds of one batched flight at most: what an interruption can lose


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


RANDOM_RANGE = re.compile(r"random:(\d+)-(\d+)")


def suite_missions(suite: str, episodes: int | None = None, team_sizes: Sequence[int] = (3,)) -> list[dict]:
    """The missions of a suite, in order: a built-in suite's first ``episodes``
    (:func:`suite_episode`), the scenario seeds of ``random:A-B``, or the ``[[missions]]`` of a
    TOML file (module docstring); ``episodes`` (default: all of a range or file) takes the first
    ones. Each mission is ``{"scenario", "overrides", "seed"}``."""
    if episodes is not None and (isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1):
        raise ValueError(f"episodes: must be a whole number >= 1, got {episodes!r}")
    if suite in SUITES:
        if episodes is None:
            raise ValueError(f"episodes: a built-in suite ({suite}) needs a number of episodes")
        return [suite_episode(suite, i) for i in range(episodes)]
    if m := RANDOM_RANGE.fullmatch(suite):
        first, last = int(m[1]), int(m[2])
        sizes = [int(n) for n in team_sizes]
        if last < first:
            raise ValueError(f"suite: the seed range {suite!r} is empty (write random:FIRST-LAST with FIRST <= LAST)")
        if not sizes or any(n < 2 for n in sizes):
            raise ValueError(f"team_sizes: need team sizes of 2 UAVs or more, got {list(team_sizes)!r}")
        missions = [
            {"scenario": "random", "overrides": {"scenario_seed": seed, "num_agents": sizes[i % len(sizes)]}, "seed": i}
            for i, seed in enumerate(range(first, last + 1))
        ]
    elif suite.endswith(".toml"):
        missions = _toml_missions(Path(suite))
    else:
        raise ValueError(f"suite: must be one of {SUITES}, random:FIRST-LAST or a missions .toml file, got {suite!r}")
    if episodes is not None:
        if episodes > len(missions):
            raise ValueError(f"episodes: {suite} holds {len(missions)} missions, asked for {episodes}")
        missions = missions[:episodes]
    return missions


def _toml_missions(path: Path) -> list[dict]:
    try:
        table = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError) as err:
        raise ValueError(f"suite: cannot read missions from {str(path)!r} ({type(err).__name__}: {err})") from None
    rows = table.get("missions")
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise ValueError(f"{path}: needs an array of [[missions]] tables, each with a scenario")
    missions = []
    for i, row in enumerate(rows):
        row = dict(row)
        scenario = row.pop("scenario", None)
        seed = row.pop("seed", i)
        if not isinstance(scenario, str):
            raise ValueError(f"{path}: missions[{i}].scenario must be a preset name or a TOML file, got {scenario!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"{path}: missions[{i}].seed must be an integer >= 0, got {seed!r}")
        if scenario.endswith(".toml"):
            scenario = str((path.parent / scenario).resolve())
        missions.append({"scenario": scenario, "overrides": row, "seed": seed})
    return missions


def _import_callable(spec: str) -> Callable:
    module, _, name = spec.partition(":")
    if "" not in sys.path and "." not in sys.path:
        sys.path.insert(0, "")  # a user's module next to where the command runs, as `python -m` finds it
    try:
        obj: Any = importlib.import_module(module)
        for part in name.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"policy: cannot import {spec!r} ({type(err).__name__}: {err})") from None
    if not callable(obj):
        raise TypeError(f"policy: {spec!r} is not callable (need callable(env) -> a policy)")
    return obj


def _is_callable_spec(spec: str) -> bool:
    return ":" in spec and not Path(spec).exists() and bool(re.fullmatch(r"[\w.]+:[\w.]+", spec))


def _make(spec, env):
    from uavspoof_env import baselines

    if callable(spec) or _is_callable_spec(spec):
        factory = spec if callable(spec) else _import_callable(spec)
        policy = factory(env)
        if not callable(getattr(policy, "act", None)) or not callable(getattr(policy, "reset", None)):
            raise TypeError(
                f"policy {policy_name(spec)}: callable(env) must return a policy with act() and reset(), got {policy!r}"
            )
        return policy
    if spec in SCRIPTED:
        return baselines.make_policy(spec, env)
    from uavspoof_env.agents.policy import load_policy

    return load_policy(spec, env)


def policy_name(spec) -> str:
    """A policy's name in the tables: its name, path or ``module:callable``; a callable object's
    ``module:qualname``, the module of one defined in the running script named by the script's file
    (``my_script:Straight``, what ``--policy`` would take from the script's folder, not ``__main__``)."""
    if isinstance(spec, str):
        return spec
    module = spec.__module__
    if module == "__main__":
        script = getattr(sys.modules.get("__main__"), "__file__", None)
        module = Path(script).stem if script else module
    return f"{module}:{spec.__qualname__}"


def _run(spec, suite: str, index: int, mission: dict) -> dict:
    from uavspoof_env import uav_spoof_v0
    from uavspoof_env.harness.rollout import run_episode

    if isinstance(spec, str) and spec not in SCRIPTED:  # maybe a learned policy: torch, one thread per worker
        import torch

        torch.set_num_threads(1)
    env = uav_spoof_v0.parallel_env(scenario=mission["scenario"], **mission["overrides"])
    res = run_episode(env, _make(spec, env), mission["seed"])
    res.pop("policy_stats", None)
    name = policy_name(spec)
    res.update({"policy": name, "suite": suite, "index": index, "scenario": env.config.name, "num_agents": env.config.num_agents})
    return res


def _run_batch(spec, suite: str, items: list[tuple[int, dict]]) -> list[dict]:
    """Fly the missions ``items`` (``(index, mission)``) of a suite as one batched world
    (:func:`uavspoof_env.harness.batch_rollout.fly_batch`: the records of :func:`_run`, one at a time)."""
    from uavspoof_env.harness.batch_rollout import fly_batch
    from uavspoof_env.sim.batch import scenario_config

    if isinstance(spec, str) and spec not in SCRIPTED:  # maybe a learned policy: torch, one thread per worker
        import torch

        torch.set_num_threads(1)
    configs = [scenario_config(m["scenario"], m["overrides"]) for _, m in items]
    records = fly_batch(configs, [m["seed"] for _, m in items], lambda env: _make(spec, env))
    name = policy_name(spec)
    for rec, (index, _), c in zip(records, items, configs):
        rec.pop("policy_stats", None)
        rec.update({"policy": name, "suite": suite, "index": index, "scenario": c.name, "num_agents": c.num_agents})
    return records


def batches(missions: list[dict], indices: list[int], workers: int, most: int = BATCH_WORLDS) -> list[list[int]]:
    """The suite indices ``indices`` in batches: grouped by what one world compiles for
    (:func:`uavspoof_env.harness.batch_rollout.mission_groups`), each group cut into at most ``most`` worlds
    and into at least ``workers`` pieces where it is large enough, so every worker has some."""
    from uavspoof_env.harness.batch_rollout import mission_groups
    from uavspoof_env.sim.batch import scenario_config

    configs = [scenario_config(missions[i]["scenario"], missions[i]["overrides"]) for i in indices]
    out = []
    for group in mission_groups(configs):
        size = max(1, min(most, -(-len(group) // max(1, workers))))
        out += [[indices[j] for j in group[k : k + size]] for k in range(0, len(group), size)]
    return out


def policy_spec(spec) -> dict:
    """The policy part of a stored episode's spec: a scripted policy by name, a learned one by the
    hashes of its model and settings files (so a retrained model in the same folder runs again) and
    how this machine's torch rounds (:func:`uavspoof_env.agents.policy.torch_numerics`), a
    ``module:callable`` or a callable object by its module's source file. Its ``code`` is the code
    part of the policy's episodes (:func:`uavspoof_env.harness.store.code_version`): the behaviour version of a
    scripted policy, of ``learned`` for a learned one (and of ``bilevel`` for one flown over the
    baseline), of neither for a user's policy, whose source file keys it already."""
    from uavspoof_env.harness.store import code_version, file_hash, version

    if isinstance(spec, str) and spec in SCRIPTED:
        return {"policy": spec, "policy_options": {}, "code": code_version((spec,))}
    if callable(spec) or _is_callable_spec(spec):
        obj = spec if callable(spec) else _import_callable(spec)
        if callable(spec):
            try:
                pickle.dumps(spec)
            except Exception as err:
                raise TypeError(
                    f"policy {policy_name(spec)}: cannot be sent to the worker processes ({err}); define it at the top level of a module"
                ) from None
        return {"policy": policy_name(spec), "source_sha256": _source_hash(obj), "code": code_version(())}
    from uavspoof_env.agents.policy import check_library, model_files, read_settings, torch_numerics
    from uavspoof_env.agents.residual import BASED

    model, settings = model_files(spec)
    check_library(spec)
    libs = {lib: version(lib) for lib in ("torch", "stable_baselines3", "ray")}
    parts = ("learned", "bilevel") if read_settings(settings)["setup"] in BASED else ("learned",)
    hashes = {"policy": spec, "model_sha256": file_hash(model), "settings_sha256": file_hash(settings)}
    return hashes | libs | {"torch_numerics": torch_numerics(), "code": code_version(parts)}


def _source_hash(obj) -> str:
    """The hash of the file that defines ``obj``; of its own source where there is no file (a
    notebook); where neither can be read (code given on standard input), a fresh value, so its
    episodes are flown again at every run rather than reused by mistake."""
    import hashlib
    import uuid

    from uavspoof_env.harness.store import file_hash

    try:
        source = inspect.getsourcefile(obj)
    except (TypeError, OSError):  # built in, or defined in code given with -c
        source = None
    if source is not None and Path(source).is_file():
        return file_hash(source)
    try:
        return hashlib.sha256(inspect.getsource(obj).encode()).hexdigest()
    except (OSError, TypeError):
        print(f"policy {policy_name(obj)}: no source to key its episodes by, so they are flown again at every run")
        return f"unkeyed-{uuid.uuid4().hex}"


def episode_spec(policy: dict, suite: str, i: int, mission: dict | None = None) -> dict:
    """What determines stored episode ``i`` of a suite for a policy (:func:`policy_spec`; its
    ``code`` goes last); a mission's scenario file enters by its content."""
    from uavspoof_env.harness.store import file_hash

    mission = suite_episode(suite, i) if mission is None else mission
    policy = dict(policy)
    code = policy.pop("code")
    spec = {"command": "evaluate", **policy, "suite": suite, "index": i, **mission, "code": code}
    if mission["scenario"].endswith(".toml"):
        spec["scenario_sha256"] = file_hash(mission["scenario"])
    return spec


def describe(missions: list[dict]) -> str:
    """One line on a suite's missions: how many, their team sizes and the paper interface's
    observation sizes (a policy trained on raw observations flies one size only)."""
    from uavspoof_env import make_scenario
    from uavspoof_env.sim.observation import config_layout

    sizes: Counter = Counter()
    widths: set[int] = set()
    for m in missions:
        c = make_scenario(m["scenario"], **m["overrides"])
        sizes[c.num_agents] += 1
        widths.add(max(s.stop for s in config_layout(c).values()))
    teams = ", ".join(f"{n} UAVs: {k}" for n, k in sorted(sizes.items()))
    return f"{len(missions)} missions ({teams}); observation sizes of the paper interface: {sorted(widths)}"


def evaluate(
    policies: Sequence[str | Callable],
    suite: str,
    episodes: int | None,
    out: str | Path,
    workers: int = 2,
    backend: str = "process",
    address: str | None = None,
    team_sizes: Sequence[int] = (3,),
) -> dict:
    """Fly ``episodes`` missions of ``suite`` (:func:`suite_missions`; ``None``: all of a range or
    file) per policy (:func:`policy_spec`: names, run folders, ``module:callable`` strings or
    callables ``callable(env) -> policy``) on ``backend`` (:mod:`uavspoof_env.harness.backends`), reusing the
    stored episodes that match, appending each episode as it finishes, and write
    ``results.json`` / ``results.md``."""
    from tqdm import tqdm

    from uavspoof_env.harness import store
    from uavspoof_env.harness.backends import executor

    missions = suite_missions(suite, episodes, team_sizes)
    episodes = len(missions)
    print(f"suite {suite}: {describe(missions)}", flush=True)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "episodes.jsonl"
    by_name = {policy_name(p): p for p in policies}  # the first of each name
    names = list(by_name)
    specs: dict[tuple[str, int], dict] = {}  # (policy, index) -> what determines that episode
    for name, p in by_name.items():
        pol = policy_spec(p)
        specs |= {(name, i): episode_spec(pol, suite, i, m) for i, m in enumerate(missions)}
    found, _ = store.reuse(log, specs.values())
    done = {k: found[h] for k, s in specs.items() if (h := store.spec_hash(s)) in found}
    todo = {name: [i for i in range(episodes) if (name, i) not in done] for name in names}
    jobs = [(name, batch) for name in names for batch in batches(missions, todo[name], workers) if batch]
    n_todo = sum(len(b) for _, b in jobs)
    if jobs:
        print(
            f"flying {n_todo} episodes as {len(jobs)} batched worlds on {workers} worker{'s' if workers != 1 else ''} "
            "(a worker's first batch includes its start-up)",
            flush=True,
        )
    with executor(backend, workers, address) as pool, store.EpisodeLog(log) as fh:
        futs = [pool.submit(_run_batch, by_name[name], suite, [(i, missions[i]) for i in batch]) for name, batch in jobs]
        with tqdm(total=n_todo, desc="episodes", unit="ep", disable=not jobs) as bar:
            for fut in as_completed(futs):  # each batch's episodes stored as it finishes
                for e in fut.result():
                    done[e["policy"], e["index"]] = fh.append(specs[e["policy"], e["index"]], e)
                    bar.update(1)
    eps = [done[s, i] for s in names for i in range(episodes)]
    summary = summarise(eps)
    from uavspoof_env.agents.report import headline_success

    by_episode = {p: [float(headline_success(done[p, i])) for i in range(episodes)] for p in names}
    (out / "results.json").write_text(
        json.dumps({"suite": suite, "episodes": episodes, "summary": summary, "headline_by_episode": by_episode}, indent=1)
    )
    (out / "results.md").write_text(markdown(summary))
    return summary


def main(args) -> int:
    episodes = args.episodes if args.episodes is not None or args.suite not in SUITES else 20
    summary = evaluate(
        args.policy,
        args.suite,
        episodes,
        args.out,
        args.workers,
        getattr(args, "backend", "process"),
        getattr(args, "address", None),
        getattr(args, "team_sizes", None) or (3,),
    )
    print(markdown(summary))
    return 0
