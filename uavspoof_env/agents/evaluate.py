"""``uavspoof evaluate``: policies on a fixed, seeded suite that training never samples.

The validation suites (the first suites of the project; their records and names unchanged, used
now to choose a row's settings and to check it before the powered suites fly):

- ``heldout``: episode ``i`` flies the ``paper`` scenario when ``i % 4 == 0`` (``r_effect`` cycling
  through 15-70 m), otherwise ``random_scenario(HELDOUT_BASE + i)`` with 3 UAVs (odd ``i``) or 5
  (even ``i``), a ramping bias with probability 0.3. Training draws scenario seeds below
  ``uavspoof_env.agents.envs.TRAIN_SEEDS[1] = 1e8``; ``HELDOUT_BASE = 1e9``.
- ``hard``: the tier where the bi-level baseline is measurably imperfect: episode ``i`` flies
  ``random_scenario(HARD_BASE + i)`` with 5 UAVs (even ``i``) or 6 (odd ``i``) and a bias that
  always ramps up (over 5-20 s), so that detections come late and escapes are tight.
- ``paper``: the ``paper`` scenario, ``r_effect`` cycling through {15, 30, 50, 60, 70}.

The powered suites and the sealed test split (:data:`SUITE_CONFIG`,
``uavspoof_env/agents/configs/suites.toml``; :func:`tier_episode`): 500 missions each, of the kind
of ``heldout`` (``heldout_power``, ``test_heldout``) or of ``hard`` with 1, 2 or 3 spoofers
(``hard_power``, ``test_hard``), each on scenario and reset seeds of its own. The powered suites
are where a claim is tested: from ``bilevel``'s own variance, 500 missions detect a paired
headline difference of 0.065 on the held-out kind and 0.080 on the hard kind at 80 % power,
where the validation suites detect 0.12 (``heldout``) and 0.27 (``hard``)
(``benchmarks/suite_power.py``, :func:`uavspoof_env.agents.stats.minimal_detectable_difference`).
The sealed ones (``test_*``) fly only with ``unseal`` (``--unseal AIMS.toml``,
:func:`check_unseal`): an aims file committed to git, unchanged since, whose ``[[aim]]`` names the
suite, so that a claim flown there was stated before it; without it every call refuses them
(:class:`SealedSuiteError`).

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

import functools
import importlib
import inspect
import json
import pickle
import re
import subprocess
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
    """``(scenario, overrides)`` of episode ``i`` of a suite, and the reset seed: a validation
    suite's (module docstring), or a powered suite's (:func:`tier_episode`); a sealed suite's is
    refused (:class:`SealedSuiteError`: :func:`suite_missions` with ``unseal`` gives them)."""
    if suite in configured_suites():
        if configured_suites()[suite]["sealed"]:
            raise SealedSuiteError(sealed_message(suite))
        return configured_episode(suite, i)
    if suite not in SUITES:
        raise ValueError(f"suite: must be one of {SUITES + tuple(configured_suites())}, got {suite!r}")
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

SUITE_CONFIG = Path(__file__).resolve().parent / "configs" / "suites.toml"
KINDS = ("heldout", "hard")
SPOOFER_COUNTS = (1, 2, 3)  # spoofers of the hard kind's missions, in turn (every two missions)


class SealedSuiteError(ValueError):
    """A sealed test suite was asked for without a valid ``unseal`` (:func:`check_unseal`)."""


@functools.cache
def configured_suites() -> dict[str, dict]:
    """The suites of :data:`SUITE_CONFIG` by name, each ``{"kind", "missions", "scenario_seed",
    "reset_seed", "sealed"}``: the powered suites and the sealed test split (module docstring).
    Refused, naming the entry: a name of a validation suite, a kind not in :data:`KINDS`, a count
    or seed that is not a whole number (``missions >= 1``, seeds ``>= 0``)."""
    rows = tomllib.loads(SUITE_CONFIG.read_text()).get("suites", {})
    out = {}
    for name, row in rows.items():
        where = f"{SUITE_CONFIG.name}: suites.{name}"
        if name in SUITES or RANDOM_RANGE.fullmatch(name) or name.endswith(".toml"):
            raise ValueError(f"{where}: the name is taken by another suite")
        if row.get("kind") not in KINDS:
            raise ValueError(f"{where}.kind: must be one of {KINDS}, got {row.get('kind')!r}")
        for key, low in (("missions", 1), ("scenario_seed", 0), ("reset_seed", 0)):
            v = row.get(key)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{where}.{key}: must be a whole number >= {low}, got {v!r}")
        if not isinstance(row.get("sealed", False), bool):
            raise ValueError(f"{where}.sealed: must be true or false, got {row['sealed']!r}")
        out[name] = {k: row[k] for k in ("kind", "missions", "scenario_seed", "reset_seed")} | {
            "sealed": row.get("sealed", False)
        }
    return out


def tier_episode(kind: str, i: int, scenario_seed: int, reset_seed: int) -> dict:
    """Episode ``i`` of a suite of ``kind`` whose seeds start at ``scenario_seed`` and ``reset_seed``:

    - ``"heldout"``, the validation suite ``heldout``'s missions: the ``paper`` scenario when
      ``i % 4 == 0`` (``r_effect`` cycling through :data:`RADII`), otherwise
      ``random_scenario(scenario_seed + i)`` with 3 UAVs (odd ``i``) or 5 (even ``i``), a ramping
      bias with probability 0.3;
    - ``"hard"``, the ``hard`` tier's with several spoofers: ``random_scenario(scenario_seed + i)``
      with 5 UAVs (even ``i``) or 6 (odd ``i``), every spoofer's bias ramping in (over 5-20 s),
      and ``SPOOFER_COUNTS[(i // 2) % 3]`` static spoofers (1, 2 or 3, each drawn as the
      generator's first on the path of a UAV drawn anew; their zones may overlap), so that every
      six missions hold each team size with each count once.

    The reset seed is ``reset_seed + i``."""
    seed = reset_seed + i
    if kind == "hard":
        spoofers = SPOOFER_COUNTS[(i // 2) % len(SPOOFER_COUNTS)]
        overrides = {"scenario_seed": scenario_seed + i, "num_agents": 6 if i % 2 else 5, "ramp_probability": 1.0}
        return {"scenario": "random", "overrides": overrides | {"num_spoofers": spoofers}, "seed": seed}
    if kind != "heldout":
        raise ValueError(f"kind: must be one of {KINDS}, got {kind!r}")
    if i % 4 == 0:
        return {"scenario": "paper", "overrides": {"r_effect": RADII[(i // 4) % len(RADII)]}, "seed": seed}
    return {
        "scenario": "random",
        "overrides": {"scenario_seed": scenario_seed + i, "num_agents": 3 if i % 2 else 5},
        "seed": seed,
    }


def configured_episode(suite: str, i: int) -> dict:
    """Episode ``i`` (``0 <= i < missions``) of a suite of :data:`SUITE_CONFIG` (:func:`tier_episode`),
    sealed or not: the gate is :func:`suite_missions`'s and :func:`suite_episode`'s."""
    s = configured_suites()[suite]
    if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < s["missions"]:
        raise ValueError(f"episode: {suite} holds missions 0 to {s['missions'] - 1}, got {i!r}")
    return tier_episode(s["kind"], i, s["scenario_seed"], s["reset_seed"])


def is_sealed(suite: str) -> bool:
    """Whether ``suite`` is one of the sealed test split's."""
    return suite in configured_suites() and configured_suites()[suite]["sealed"]


def sealed_message(suite: str) -> str:
    return (
        f"suite {suite}: a suite of the sealed test split, which no command flies by default. Fly it only to test a "
        "claim that is final, with --unseal AIMS.toml (unseal= in Python): an aims file committed to git and unchanged "
        f"since its commit, with an [[aim]] whose suites name {suite}. For everything else fly the powered suites "
        f"({', '.join(s for s in configured_suites() if not is_sealed(s))}) or the validation suites ({', '.join(SUITES)})"
    )


def _git(folder: Path, *args: str) -> str:
    res = subprocess.run(["git", "-C", str(folder), *args], capture_output=True, text=True, timeout=60)
    if res.returncode:
        raise RuntimeError(res.stderr.strip() or f"git {' '.join(args)} failed")
    return res.stdout.strip()


def check_unseal(aims: str | Path | None, suite: str) -> dict:
    """What unseals the sealed ``suite``: ``{"aims", "commit", "rows"}``, the aims file (its path in
    its repository), the last commit that changed it and the rows of its aims that name ``suite``. :class:`SealedSuiteError`,
    naming what is missing, unless ``aims`` is a TOML file with an ``[aim]`` or ``[[aim]]`` table
    whose ``suites`` hold ``suite``, tracked by a git repository, with a commit that changed it, and
    the same in the working tree as in that commit (no change since: the aim was stated, and
    committed, before the suite flew)."""
    if not is_sealed(suite):
        raise ValueError(f"unseal: {suite!r} is not a sealed suite (those: {[s for s in configured_suites() if is_sealed(s)]})")
    if aims is None:
        raise SealedSuiteError(sealed_message(suite))
    path = Path(aims).resolve()
    try:
        table = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise SealedSuiteError(f"--unseal {aims}: cannot read the aims file ({type(err).__name__}: {err})") from None
    found = table.get("aim", [])
    found = [found] if isinstance(found, dict) else found if isinstance(found, list) else []
    naming = [a for a in found if isinstance(a, dict) and isinstance(a.get("suites"), list) and suite in a["suites"]]
    if not naming:
        raise SealedSuiteError(
            f"--unseal {aims}: no [[aim]] there names {suite} in its suites; state the aim, naming the suite, and "
            "commit it before the suite flies"
        )
    try:
        top = Path(_git(path.parent, "rev-parse", "--show-toplevel")).resolve()
        rel = str(path.relative_to(top))
        has_history = bool(
            subprocess.run(["git", "-C", str(top), "rev-parse", "-q", "--verify", "HEAD"], capture_output=True).stdout
        )
        commit = _git(top, "log", "-1", "--format=%H", "--", rel) if has_history else ""
        changed = _git(top, "status", "--porcelain", "--", rel)
        if commit:
            _git(top, "cat-file", "-e", f"{commit}^{{commit}}")
    except (OSError, RuntimeError, ValueError, subprocess.SubprocessError) as err:
        raise SealedSuiteError(f"--unseal {aims}: the aims file must be in a git repository ({err})") from None
    if not commit:
        raise SealedSuiteError(f"--unseal {aims}: the aims file has no commit; commit it before the suite flies")
    if changed:
        raise SealedSuiteError(
            f"--unseal {aims}: the aims file differs from its last commit ({commit[:12]}); commit the change first, "
            "so that what the suite tests is the aim as committed"
        )
    return {"aims": rel, "commit": commit, "rows": [a.get("row") for a in naming]}


def suite_missions(
    suite: str, episodes: int | None = None, team_sizes: Sequence[int] = (3,), unseal: str | Path | None = None
) -> list[dict]:
    """The missions of a suite, in order: a validation suite's first ``episodes``
    (:func:`suite_episode`), a powered or sealed suite's (:func:`configured_episode`; a sealed one
    only with ``unseal``, :func:`check_unseal`), the scenario seeds of ``random:A-B``, or the
    ``[[missions]]`` of a TOML file (module docstring); ``episodes`` (default: all of a configured
    suite, range or file) takes the first ones. Each mission is ``{"scenario", "overrides", "seed"}``."""
    if episodes is not None and (isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1):
        raise ValueError(f"episodes: must be a whole number >= 1, got {episodes!r}")
    if unseal is not None and not is_sealed(suite):
        raise ValueError(f"unseal: only a suite of the sealed test split takes it, not {suite!r}")
    if suite in SUITES:
        if episodes is None:
            raise ValueError(f"episodes: a built-in suite ({suite}) needs a number of episodes")
        return [suite_episode(suite, i) for i in range(episodes)]
    if suite in configured_suites():
        if is_sealed(suite):
            check_unseal(unseal, suite)
        held = configured_suites()[suite]["missions"]
        if episodes is not None and episodes > held:
            raise ValueError(f"episodes: {suite} holds {held} missions, asked for {episodes}")
        missions = [configured_episode(suite, i) for i in range(held if episodes is None else episodes)]
        return missions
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
        raise ValueError(
            f"suite: must be one of {SUITES + tuple(configured_suites())}, random:FIRST-LAST or a missions .toml file, got {suite!r}"
        )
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
    from uavspoof_env.agents.residual import OVER_BASELINE

    model, settings = model_files(spec)
    check_library(spec)
    libs = {lib: version(lib) for lib in ("torch", "stable_baselines3", "ray")}
    parts = ("learned", "bilevel") if read_settings(settings)["setup"] in OVER_BASELINE else ("learned",)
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
    unseal: str | Path | None = None,
) -> dict:
    """Fly ``episodes`` missions of ``suite`` (:func:`suite_missions`; ``None``: all of a configured
    suite, range or file) per policy (:func:`policy_spec`: names, run folders, ``module:callable`` strings or
    callables ``callable(env) -> policy``) on ``backend`` (:mod:`uavspoof_env.harness.backends`), reusing the
    stored episodes that match, appending each episode as it finishes, and write
    ``results.json`` / ``results.md``. A sealed suite flies only with ``unseal``, the committed
    aims file that unseals it (:func:`check_unseal`), recorded with its commit in ``results.json``
    under ``"unsealed"``; without it the call refuses it (:class:`SealedSuiteError`) before
    anything flies or is written."""
    from tqdm import tqdm

    from uavspoof_env.harness import store
    from uavspoof_env.harness.backends import executor

    unsealed = check_unseal(unseal, suite) if is_sealed(suite) else None
    missions = suite_missions(suite, episodes, team_sizes, unseal)
    episodes = len(missions)
    if unsealed is not None:
        print(f"suite {suite}: sealed, unsealed by {unsealed['aims']} (commit {unsealed['commit'][:12]})", flush=True)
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
    results = {"suite": suite, "episodes": episodes, "summary": summary, "headline_by_episode": by_episode}
    if unsealed is not None:
        results["unsealed"] = unsealed
    (out / "results.json").write_text(json.dumps(results, indent=1))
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
        getattr(args, "unseal", None),
    )
    print(markdown(summary))
    return 0
