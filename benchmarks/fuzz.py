"""The action fuzz of ``tests/test_fuzz_actions.py`` at scale: every env form, tens of thousands
of bad actions (seeded), each of which must be refused with a ``ValueError``/``TypeError`` naming
the agent or the input, leave the state bit-identical, and leave the trajectory that of a clean
run. Also runs the per-world vector views (``CentralizedVectorEnv``, ``SingleAgentVectorEnv``)
where :mod:`uavspoof_env.gym_vector` has them. Writes ``fuzz.json`` and ``fuzz.md`` to ``--out``.

    python benchmarks/fuzz.py [--steps 1000] [--bad-per-step 10] [--seed 0] [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the harness is the test's, so both check the same things

import _results  # noqa: E402
import test_fuzz_actions as harness  # noqa: E402


class CentralizedVector(harness.GymVector):
    name = "gym_vector.CentralizedVectorEnv"
    shape = (2, 9)

    def make(self):
        from uavspoof_env.gym_vector import CentralizedVectorEnv

        return CentralizedVectorEnv(num_envs=2, max_steps=harness.MAX_STEPS)


class SingleAgentVector(harness.GymVector):
    name = "gym_vector.SingleAgentVectorEnv"
    agents = ["uav_1"]
    shape = (2, 3)

    def make(self):
        from uavspoof_env.gym_vector import SingleAgentVectorEnv

        return SingleAgentVectorEnv(num_envs=2, max_steps=harness.MAX_STEPS)


def forms() -> list[type]:
    from uavspoof_env import gym_vector

    extra = [f for f in (CentralizedVector, SingleAgentVector) if hasattr(gym_vector, f.name.split(".")[1])]
    return harness.FORMS + extra


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1000, help="good steps per form")
    p.add_argument("--bad-per-step", type=int, default=10, help="bad actions tried before each good step")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=_results.OUT)
    args = p.parse_args()
    _results.OUT = args.out
    command = "python benchmarks/fuzz.py " + " ".join(sys.argv[1:])
    columns = ["form", "bad actions", "refused as promised", *harness.FAILURES, "s"]
    results, rows = {}, ["| " + " | ".join(columns) + " |", "|---" * len(columns) + "|"]
    for form in forms():
        t0 = time.perf_counter()
        r = harness.fuzz(form, args.seed, args.steps, args.bad_per_step)
        r["seconds"] = round(time.perf_counter() - t0, 1)
        r["tried"] = sum(r["kinds"].values())
        results[form.name] = r
        cells = [form.name, r["tried"], *(r["counts"].get(k, 0) for k in ("refused", *harness.FAILURES)), r["seconds"]]
        rows.append("| " + " | ".join(map(str, cells)) + " |")
        print(rows[-1], file=sys.stderr, flush=True)  # progress; the table comes at the end
    total = sum(r["tried"] for r in results.values())
    failures = sum(r["counts"].get(k, 0) for r in results.values() for k in harness.FAILURES)
    rows += [
        "",
        f"{total} bad actions over {len(results)} env forms, {failures} failures (`{command.strip()}`, numpy {np.__version__}).",
    ]
    meta = {"command": command.strip(), "seed": args.seed, "steps": args.steps, "bad_per_step": args.bad_per_step}
    _results.write("fuzz", {"meta": meta, "total_bad_actions": total, "failures": failures, "forms": results}, rows)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
