"""The settings fuzz of ``tests/test_settings.py`` at scale: random keyword settings on the presets,
random-generator arguments and TOML files (every kind of ``base``, a byte-order mark or not), drawn
good or bad by construction. A bad case must raise ``ValueError``/``TypeError`` naming its field
(and, for a file, the file); a good one must build an env whose observations, rewards and
``pd_detect`` actions stay finite for ``--steps`` steps. Failures are counted, not stopped at, and
the first few are kept. Writes ``results/fuzz_settings.json`` and ``.md``.

    python benchmarks/fuzz_settings.py --cases 30000 --seed 0
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from collections import Counter
from pathlib import Path

from hypothesis import HealthCheck, given, seed, settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import test_settings as harness  # noqa: E402
from _results import section, table, write  # noqa: E402

KINDS = {  # kind: (strategy, check, share of the cases)
    "keyword settings": (harness.setting_cases(), harness.check, 0.5),
    "random generator": (harness.random_cases(), harness.check, 0.2),
    "TOML files": (harness.toml_cases(), harness.check_toml, 0.3),
}


def run(kind: str, n: int, rng_seed: int, steps: int) -> dict:
    strategy, check, _ = KINDS[kind]
    counts, failures = Counter(), []

    @seed(rng_seed)
    @settings(max_examples=n, database=None, deadline=None, suppress_health_check=list(HealthCheck), phases=["generate"])
    @given(strategy)
    def one(case):
        try:
            outcome = check(*case, steps=steps)
            counts[outcome] += 1
            counts["refused"] += outcome != "flown"
        except Exception as err:  # noqa: BLE001  (an assertion of the harness, or anything the settings raised)
            counts["failed"] += 1
            if len(failures) < 5:
                failures.append(f"{type(err).__name__}: {str(err)[:300]}")

    t0 = time.perf_counter()
    one()
    return {
        "cases": counts["flown"] + counts["refused"] + counts["failed"],
        **counts,
        "seconds": round(time.perf_counter() - t0, 1),
        "failures": failures,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=30_000, help="cases in all, shared between the kinds")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=3, help="steps flown by each valid case")
    args = ap.parse_args()
    results = {kind: run(kind, max(1, round(args.cases * share)), args.seed, args.steps) for kind, (_, _, share) in KINDS.items()}
    meta = {
        "command": " ".join(["python", "benchmarks/fuzz_settings.py", *sys.argv[1:]]),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    data = {"meta": meta, "results": results}
    write("fuzz_settings", data, render)
    for kind, r in results.items():
        for f in r["failures"]:
            print(f"{kind}: {f}")
    return 1 if any(r.get("failed") for r in results.values()) else 0


def render(data: dict) -> str:
    """``fuzz_settings.md`` from ``fuzz_settings.json``."""
    m = data["meta"]
    rows = [
        [kind, f"{r['cases']:,}", f"{r.get('refused', 0):,} ({r.get('ValueError', 0):,} / {r.get('TypeError', 0):,})",
         f"{r.get('flown', 0):,}", r.get("failed", 0), r["seconds"]]
        for kind, r in data["results"].items()
    ]  # fmt: skip
    return section(
        "fuzz_settings",
        "Random keyword settings, random-generator arguments and TOML files, drawn good or bad by construction: each bad "
        "one must be refused naming the field and the value (and, for a file, the file), each good one must build an "
        "env that flies with finite observations, rewards and `pd_detect` actions.",
        m["command"],
        ", ".join(x for x in (m.get("machine"), m.get("python") and f"Python {m['python']}") if x),
        table(
            ["cases", "drawn", "refused (ValueError / TypeError, naming the field)", "flown (finite)", "failed", "seconds"], rows
        ),
    )


if __name__ == "__main__":
    raise SystemExit(main())
