"""The replay check: committed episode records flown again and compared bit for bit.

A stored record is keyed by behaviour versions (:mod:`uavspoof_env.behaviour`), not by the source,
so an edit that changes no behaviour re-flies nothing. A change of behaviour must bump a version;
one that does not is caught here: :func:`sample` takes, per policy and suite of a store, the
records that exercise the most (a zone met, the shortest such episode), :func:`replay` flies them
again with the code as it is (batched, :func:`uavspoof_env.harness.batch_rollout.fly_batch`) and returns every
field that differs (``wall_s`` and solve times aside). ``tests/test_replay.py`` runs it on every
committed store; ``python -m uavspoof_env.agents.replay STORE...`` does the same by hand.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

from uavspoof_env.harness import store

ROOT = Path(__file__).resolve().parents[2]  # the repository (uavspoof_env/agents/replay.py)
# how each committed store is made again, by its folder (relative to the repository)
REGENERATE = {
    "reference/reproduce": "uavspoof reproduce --out reference/reproduce --seeds 20",
    "reference/learning/validation": "uavspoof evaluate --suite agents/configs/validation/SUITE.toml --policy ... "
    "--out reference/learning/validation/SUITE (docs/learned-policies.md gives the policies)",
    "reference/learning_rllib": "uavspoof reference-runs --config uavspoof_env/agents/configs/reference_rllib.toml "
    "--out reference/learning_rllib --skip-training (in the ray venv)",
    "reference/learning": "uavspoof reference-runs --out reference/learning --skip-training --workers 2",
}
IGNORED = ("wall_s", "spec", "spec_hash", "policy_stats")  # timing, and the key compared on its own


def regenerate_command(path: str | Path) -> str:
    rel = Path(path).resolve().relative_to(ROOT).as_posix() if Path(path).is_absolute() else Path(path).as_posix()
    for prefix, command in REGENERATE.items():
        if rel.startswith(prefix):
            return command
    return "the command that wrote it"


def sample(records: dict[str, dict], per_pair: int = 1) -> list[dict]:
    """Per (policy, suite) of a store's records: the ``per_pair`` shortest episodes in which a UAV
    met a zone (the shortest episodes where none did if no episode met one)."""
    pairs: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for rec in records.values():
        spec = rec["spec"]
        pairs[spec["policy"], str(spec.get("suite", spec.get("scenario")))].append(rec)
    out = []
    for recs in pairs.values():
        recs.sort(key=lambda r: (not r["attacked"], r["steps"], r["spec_hash"]))
        out += recs[:per_pair]
    return out


def _policy_factory(name: str):
    from uavspoof_env.agents.evaluate import SCRIPTED, _make

    spec = name if name in SCRIPTED or Path(name).is_absolute() else str(ROOT / name)  # a run folder, from the root
    return lambda env: _make(spec, env)


def _mission(spec: dict) -> dict:
    return {"scenario": spec["scenario"], "overrides": spec.get("overrides", {}), "seed": spec["seed"]}


def replay(records: list[dict]) -> list[str]:
    """Fly ``records`` again (one batched flight per policy) and return one line per record that
    differs, naming it and its fields."""
    from uavspoof_env.agents.evaluate import SCRIPTED
    from uavspoof_env.harness.batch_rollout import fly_batch
    from uavspoof_env.sim.batch import scenario_config

    by_policy: dict[str, list[dict]] = defaultdict(list)
    if any(rec["spec"]["policy"] not in SCRIPTED for rec in records):
        import torch

        torch.set_num_threads(1)  # as evaluate's workers run a learned model (BLAS rounds by thread count)
    for rec in records:
        by_policy[rec["spec"]["policy"]].append(rec)
    problems = []
    for policy, recs in by_policy.items():
        missions = [_mission(r["spec"]) for r in recs]
        configs = [scenario_config(m["scenario"], m["overrides"]) for m in missions]
        flown = fly_batch(configs, [m["seed"] for m in missions], _policy_factory(policy))
        for old, new in zip(recs, flown):
            fields = [k for k in old if k not in IGNORED and k in new and old[k] != new[k]]
            stats = {k: v for k, v in old.get("policy_stats", {}).items() if "_ms" not in k}
            if stats and {k: new["policy_stats"].get(k) for k in stats} != stats:
                fields.append("policy_stats")
            if fields:
                spec = old["spec"]
                where = f"suite {spec['suite']} index {spec['index']}" if "suite" in spec else f"seed {spec['seed']}"
                problems.append(f"{policy}, {where} (spec_hash {old['spec_hash']}): {', '.join(fields)} differ")
    return problems


def comparable_here(spec: dict) -> str | None:
    """Why a record cannot be flown to the bit on this machine (``None``: it can): a learned
    policy's library is not installed, or this machine's torch rounds differently from the one
    that flew it (:func:`uavspoof_env.agents.policy.torch_numerics`)."""
    from uavspoof_env.agents.policy import check_library, torch_numerics

    if "model_sha256" not in spec:
        return None
    try:
        check_library(ROOT / spec["policy"])
    except ModuleNotFoundError as err:
        return f"needs {err.name}"

    if spec.get("torch_numerics") != torch_numerics():
        return f"flown where torch rounds as {spec.get('torch_numerics')}, here {torch_numerics()}"
    return None


def check_store(path: str | Path, per_pair: int = 1) -> tuple[list[str], list[str]]:
    """:func:`replay` on the :func:`sample` of the store at ``path``: ``(differences, skipped)``,
    the records left out with the reason (:func:`comparable_here`)."""
    picked, skipped = [], []
    for rec in sample(store.load(path, lambda _: None), per_pair):
        why = comparable_here(rec["spec"])
        if why is None:
            picked.append(rec)
        else:
            skipped.append(f"{rec['spec']['policy']}: {why}")
    return replay(picked), skipped


def explain(path: str | Path, problems: list[str]) -> str:
    """The failure message: the records, and how to make the store again once a version is bumped."""
    lines = "\n  ".join(problems)
    return (
        f"{path}: {len(problems)} committed record(s) fly differently with this code:\n  {lines}\n"
        "A change of behaviour: bump its version in uavspoof_env/behaviour.py (ENV, or the policy's "
        f"entry of BEHAVIOUR_VERSIONS) and regenerate the store with: {regenerate_command(path)}"
    )


def main(argv: list[str]) -> int:
    failed = 0
    for path in argv or [str(p) for p in sorted((ROOT / "reference").rglob("episodes.jsonl"))]:
        problems, skipped = check_store(path)
        print(explain(path, problems) if problems else f"{path}: the sample flies as stored")
        for line in skipped:
            print(f"  not compared here: {line}")
        failed += bool(problems)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
