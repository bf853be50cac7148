"""The headline row's aim, stated in the reference config before its evaluation, and its test.

``[aim]`` of ``uavspoof_env/agents/configs/reference.toml`` names a row, the suites, how many of the row's seeds
must pass, and bounds on the 95 % bootstrap interval of paired differences (the row's seed minus
``bilevel`` on the same missions, ``paired_vs_bilevel`` of each suite's ``results.json``): each
bound takes one end of the interval (``end = "low"`` or ``"high"``) and one of ``at_least``,
``at_most`` or ``below`` (strictly). A seed passes a suite when every bound holds there; the aim
is reached when at least ``seeds_needed`` seeds pass every suite. :func:`check` reads the results
and writes nothing; ``uavspoof reference-runs`` writes its verdict to ``OUT/aim.md`` and ``aim.json``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from uavspoof_env.agents.report import METRICS

TESTS = ("at_least", "at_most", "below")


def check_config(aim: dict[str, Any], rows: dict[str, dict]) -> dict[str, Any]:
    """``aim`` checked against the config's rows; bad entries are refused naming the field."""
    for key in ("row", "suites", "seeds_needed", "bounds"):
        if key not in aim:
            raise ValueError(f"aim: missing {key!r}")
    if aim["row"] not in rows:
        raise ValueError(f"aim.row: {aim['row']!r} is not a row of the config ({sorted(rows)})")
    n_seeds = len(rows[aim["row"]]["seeds"])
    if not isinstance(aim["seeds_needed"], int) or not 1 <= aim["seeds_needed"] <= n_seeds:
        raise ValueError(f"aim.seeds_needed: must be an int in [1, {n_seeds}], got {aim['seeds_needed']!r}")
    for j, b in enumerate(aim["bounds"]):
        if b.get("metric") not in METRICS:
            raise ValueError(f"aim.bounds[{j}].metric: must be one of {sorted(METRICS)}, got {b.get('metric')!r}")
        if b.get("end") not in ("low", "high"):
            raise ValueError(f"aim.bounds[{j}].end: must be 'low' or 'high', got {b.get('end')!r}")
        tests = [t for t in TESTS if t in b]
        if len(tests) != 1 or not isinstance(b[tests[0]], (int, float)):
            raise ValueError(f"aim.bounds[{j}]: needs exactly one number among {TESTS}, got {b!r}")
    return aim


def holds(bound: dict[str, Any], interval: list[float | None]) -> bool:
    """Whether the chosen end of ``interval`` (``[low, high]``) meets the bound; a missing end fails."""
    value = interval[0 if bound["end"] == "low" else 1]
    if value is None:
        return False
    if "at_least" in bound:
        return value >= bound["at_least"]
    if "at_most" in bound:
        return value <= bound["at_most"]
    return value < bound["below"]


def describe(bound: dict[str, Any]) -> str:
    test = next(t for t in TESTS if t in bound)
    sign = {"at_least": ">=", "at_most": "<=", "below": "<"}[test]
    return f"{bound['metric']}: {bound['end']} end {sign} {bound[test]:g}"


def check(aim: dict[str, Any], out: str | Path, row_seeds: list[int]) -> dict[str, Any]:
    """The verdict per seed and suite, from ``OUT/<suite>/results.json``."""
    from uavspoof_env.agents.reference import run_folder

    out = Path(out)
    seeds: dict[str, Any] = {}
    for s in row_seeds:
        spec = str(run_folder(out, aim["row"], s))
        by_suite = {}
        for suite in aim["suites"]:
            summary = json.loads((out / suite / "results.json").read_text())["summary"]
            paired = summary.get(spec, {}).get("paired_vs_bilevel")
            if paired is None:
                by_suite[suite] = {"evaluated": False, "passes": False, "bounds": []}
                continue
            checks = [
                {"bound": describe(b), "interval": paired[b["metric"]]["ci95"], "holds": holds(b, paired[b["metric"]]["ci95"])}
                for b in aim["bounds"]
            ]
            by_suite[suite] = {"evaluated": True, "passes": all(c["holds"] for c in checks), "bounds": checks}
        seeds[f"seed_{s}"] = {"suites": by_suite, "passes": all(v["passes"] for v in by_suite.values())}
    passing = sum(v["passes"] for v in seeds.values())
    return {"aim": aim, "seeds": seeds, "seeds_passing": passing, "reached": passing >= aim["seeds_needed"]}


def markdown(verdict: dict[str, Any]) -> str:
    aim = verdict["aim"]
    lines = [
        f"Aim of `{aim['row']}`: at least {aim['seeds_needed']} of its seeds pass every bound on "
        + ", ".join(f"`{s}`" for s in aim["suites"])
        + " (95 % interval of the paired difference, seed minus `bilevel`).",
        "",
        "| seed | suite | " + " | ".join(describe(b) for b in aim["bounds"]) + " | passes |",
        "|---|---|" + "---|" * len(aim["bounds"]) + "---|",
    ]
    for seed, v in verdict["seeds"].items():
        for suite, r in v["suites"].items():
            if not r["evaluated"]:
                lines.append(f"| {seed} | {suite} | " + " | ".join("-" for _ in aim["bounds"]) + " | not evaluated |")
                continue
            cells = [
                f"[{c['interval'][0]:.2f}, {c['interval'][1]:.2f}] {'yes' if c['holds'] else 'no'}"
                if None not in c["interval"]
                else "- no"
                for c in r["bounds"]
            ]
            lines.append(f"| {seed} | {suite} | " + " | ".join(cells) + f" | {'yes' if r['passes'] else 'no'} |")
    lines += [
        "",
        f"Seeds passing every suite: {verdict['seeds_passing']} of {len(verdict['seeds'])}; aim reached: "
        f"{'yes' if verdict['reached'] else 'no'}.",
    ]
    return "\n".join(lines) + "\n"
