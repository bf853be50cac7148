"""The statistical power of the evaluation suites: the smallest paired headline difference each
suite detects at 80 % power, from ``bilevel``'s own variance.

The headline comparison of ``uavspoof evaluate`` (:mod:`uavspoof_env.agents.report`) is the paired
difference of the headline success indicator, a policy minus ``bilevel`` mission by mission, tested
two-sided (sign-flip permutation, :func:`uavspoof_env.agents.stats.paired_difference`). For a
discordant fraction ``psi`` (the share of missions where the two disagree), ``n`` missions detect
a difference ``delta*`` with probability 0.8 at ``alpha = 0.05`` by Connor's sample size for
McNemar's test (Connor 1987, :func:`uavspoof_env.agents.stats.minimal_detectable_difference`)::

    delta* = sqrt(psi) (z_a sqrt(n) + z_b sqrt(n + z_b^2 - z_a^2)) / (n + z_b^2),
    z_a = z_{0.975} = 1.960, z_b = z_{0.8} = 0.842,

about ``2.80 sqrt(psi / n)``. ``psi`` comes from ``bilevel``'s own per-mission variance ``s^2``
of the headline indicator on the suite, ``psi = 2 s^2``
(:func:`uavspoof_env.agents.stats.discordance_from_variance`): a candidate at ``bilevel``'s rate
whose outcomes are independent of ``bilevel``'s; one positively correlated with it (a residual
over ``bilevel``) disagrees on fewer missions and is detected at a smaller difference, so for it
the figure is conservative. Each row also gives the power at ``delta*`` of McNemar's normal test
and of the exact form of the test (the two-sided binomial test of the discordant pairs' signs,
which is what the sign-flip permutation test of 0/+-1 differences computes), simulated with a
seeded generator (:func:`simulated_power`), and ``delta*`` of the exact test
(:func:`uavspoof_env.agents.stats.exact_minimal_detectable_difference`, from its exact power
:func:`uavspoof_env.agents.stats.exact_paired_binary_power`), a little larger.

Rows: ``bilevel`` flown on the powered suites (``heldout_power``, ``hard_power``: 500 missions
each) by ``uavspoof evaluate`` with ``--workers`` processes (the wall time of each command is
recorded, with the episodes it flew: a rerun reuses the stored ones under ``--out``), and the
validation suites ``heldout`` (100) and ``hard`` (50) from their committed records
(``reference/learning/heldout``, ``hard``: nothing flown). The sealed test split is not flown;
its suites have the kinds and counts of the powered ones. A table of ``delta*`` against ``psi``
for the suites' sizes completes it.

Writes ``results/suite_power.json`` and ``results/suite_power.md``.
``python benchmarks/suite_power.py [--workers 1] [--out runs/suite_power]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
POWERED = ("heldout_power", "hard_power")
VALIDATION = (
    ("heldout", ROOT / "reference/learning/heldout/results.json"),
    ("hard", ROOT / "reference/learning/hard/results.json"),
)
ALPHA, POWER = 0.05, 0.8
GRID_N = (50, 100, 500)
GRID_PSI = (0.05, 0.1, 0.2, 0.3, 0.5)
REPLICATES = 20_000


def simulated_power(n: int, delta: float, psi: float, replicates: int = REPLICATES, seed: int = 0) -> dict:
    """The rejection rates at ``alpha = ALPHA`` over ``replicates`` suites of ``n`` paired 0/1
    outcomes with ``p10 = (psi + delta) / 2`` (the candidate passes, ``bilevel`` fails) and ``p01 =
    (psi - delta) / 2``, drawn from ``numpy.random.default_rng(seed)``: ``"exact"``, the two-sided
    binomial test of the ``n10`` of the ``n10 + n01`` discordant pairs (p-value ``min(1, 2
    F(min(n10, n01)))``, ``F`` the Binomial(``n10 + n01``, 1/2) CDF: the exact sign-flip
    permutation test of the differences), and ``"normal"``, McNemar's ``|n10 - n01| /
    sqrt(n10 + n01) > z_{1 - alpha/2}``."""
    import numpy as np
    from scipy import stats

    rng = np.random.default_rng(seed)
    counts = rng.multinomial(n, [(psi + delta) / 2, (psi - delta) / 2, 1 - psi], size=replicates)
    n10, n01 = counts[:, 0], counts[:, 1]
    m = n10 + n01
    p_exact = np.minimum(1.0, 2 * stats.binom.cdf(np.minimum(n10, n01), m, 0.5))
    p_exact[m == 0] = 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(m > 0, np.abs(n10 - n01) / np.sqrt(np.maximum(m, 1)), 0.0)
    return {
        "exact": float(np.mean(p_exact < ALPHA)),
        "normal": float(np.mean(z > stats.norm.ppf(1 - ALPHA / 2))),
        "replicates": replicates,
        "seed": seed,
    }


def power_row(suite: str, indicator: list[float], source: str) -> dict:
    """A suite's row: ``bilevel``'s headline rate (Wilson 95 % interval), its per-mission variance,
    ``psi = 2 s^2``, ``delta*`` (Connor) and the simulated power at it, and ``delta*`` of the exact
    test (:func:`uavspoof_env.agents.stats.exact_minimal_detectable_difference`) with the simulated
    power at that one."""
    import numpy as np
    from scipy import stats

    from uavspoof_env.agents.stats import (
        discordance_from_variance,
        exact_minimal_detectable_difference,
        exact_paired_binary_power,
        minimal_detectable_difference,
        paired_binary_power,
    )

    x = np.asarray(indicator, dtype=float)
    n, k = int(x.size), int(x.sum())
    ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    psi = discordance_from_variance(x)
    delta = minimal_detectable_difference(n, psi, ALPHA, POWER)
    exact = exact_minimal_detectable_difference(n, psi, ALPHA, POWER)
    return {
        "suite": suite,
        "source": source,
        "missions": n,
        "bilevel_headline": k / n,
        "bilevel_headline_ci95": [float(ci.low), float(ci.high)],
        "variance": float(np.var(x, ddof=1)),
        "discordance": psi,
        "mde": delta,
        "mde_large_n": float((stats.norm.ppf(1 - ALPHA / 2) + stats.norm.ppf(POWER)) * np.sqrt(psi / n)),
        "power_formula": paired_binary_power(n, delta, psi, ALPHA),
        "power_simulated": simulated_power(n, delta, psi),
        "mde_exact": exact,
        "power_exact_at_mde": exact_paired_binary_power(n, delta, psi, ALPHA),
        "power_simulated_at_mde_exact": simulated_power(n, exact, psi, seed=1),
    }


def parts(suite: str, indicator: list[float]) -> dict[str, dict]:
    """``bilevel``'s headline rate on each part of a configured suite: the ``paper`` missions and
    the random ones of each team size (the held-out kind), or the missions of each spoofer count
    (the hard kind)."""
    from uavspoof_env.agents.evaluate import configured_episode, configured_suites

    groups: dict[str, list[float]] = {}
    hard = configured_suites()[suite]["kind"] == "hard"
    for i, x in enumerate(indicator):
        m = configured_episode(suite, i)
        if hard:
            k = m["overrides"]["num_spoofers"]
            key = f"{k} spoofer{'s' if k > 1 else ''}"
        else:
            key = "paper" if m["scenario"] == "paper" else f"random, {m['overrides']['num_agents']} UAVs"
        groups.setdefault(key, []).append(x)
    return {k: {"missions": len(v), "bilevel_headline": sum(v) / len(v)} for k, v in sorted(groups.items())}


def _records(path: Path) -> int:
    return sum(1 for _ in path.open()) if path.exists() else 0


def main() -> None:
    from _results import write

    from uavspoof_env.agents.evaluate import configured_suites
    from uavspoof_env.agents.stats import minimal_detectable_difference
    from uavspoof_env.harness.store import code_version

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=1, help="evaluation processes (default 1)")
    ap.add_argument("--out", default="runs/suite_power", help="evaluation folders (default runs/suite_power)")
    args = ap.parse_args()
    load = [os.getloadavg()[0]]
    rows, flights = [], {}
    for suite in POWERED:
        out = Path(args.out) / suite
        before = _records(out / "episodes.jsonl")
        cmd = [sys.executable, "-m", "uavspoof_env", "evaluate", "--policy", "bilevel", "--suite", suite]
        cmd += ["--workers", str(args.workers), "--out", str(out)]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        load.append(os.getloadavg()[0])
        flown = _records(out / "episodes.jsonl") - before
        command = f"uavspoof evaluate --policy bilevel --suite {suite} --workers {args.workers} --out {args.out}/{suite}"
        flights[suite] = {"wall_s": wall, "episodes_flown": flown, "command": command}
        res = json.loads((out / "results.json").read_text())
        row = power_row(suite, res["headline_by_episode"]["bilevel"], f"flown here ({args.out}/{suite})")
        by_part = parts(suite, res["headline_by_episode"]["bilevel"])
        rows.append(row | {"definition": configured_suites()[suite], "parts": by_part} | flights[suite])
        print(suite, {k: row[k] for k in ("missions", "bilevel_headline", "discordance", "mde")}, f"{wall:.0f} s", flush=True)
    for suite, path in VALIDATION:
        res = json.loads(path.read_text())
        rows.append(
            power_row(suite, res["headline_by_episode"]["bilevel"], f"committed records ({path.relative_to(ROOT).parent})")
        )
    sealed = {name: s for name, s in configured_suites().items() if s["sealed"]}
    grid = {str(n): {str(psi): minimal_detectable_difference(n, psi, ALPHA, POWER) for psi in GRID_PSI} for n in GRID_N}
    data = {
        "command": "python benchmarks/suite_power.py " + " ".join(sys.argv[1:]),
        "alpha": ALPHA,
        "power": POWER,
        "rows": rows,
        "sealed": sealed,
        "grid": grid,
        "bilevel_code": code_version(("bilevel",)),
        "workers": args.workers,
        "wall_s": sum(f["wall_s"] for f in flights.values()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "load_average_1min": load,
    }
    write("suite_power", data, render)


def _nan(x: float | None, fmt: str) -> str:
    return "-" if x is None or x != x else fmt.format(x)


def render(data: dict) -> str:
    """``suite_power.md`` from ``suite_power.json``."""
    from _results import table

    rows = []
    for r in data["rows"]:
        lo, hi = r["bilevel_headline_ci95"]
        rows.append(
            [
                f"`{r['suite']}`",
                r["missions"],
                f"{r['bilevel_headline']:.3f} [{lo:.3f}, {hi:.3f}]",
                f"{r['variance']:.4f}",
                f"{r['discordance']:.3f}",
                f"**{r['mde']:.3f}**",
                f"{r['power_simulated']['normal']:.3f} / {r['power_simulated']['exact']:.3f}",
                f"{r['mde_exact']:.3f}",
                f"{r['power_simulated_at_mde_exact']['exact']:.3f}",
                f"{r['wall_s']:.0f} ({r['episodes_flown']} flown)" if "wall_s" in r else "- (committed records)",
            ]
        )
    header = [
        "suite",
        "missions n",
        "`bilevel` headline success p [95 % Wilson]",
        "per-mission variance s^2",
        "discordant fraction psi = 2 s^2",
        "smallest detectable paired difference delta* (Connor)",
        "simulated power at delta*: normal / exact test",
        "delta* of the exact test",
        "simulated power there (exact test)",
        "flight wall time (s)",
    ]
    grid_header = ["missions n", *(f"psi = {psi}" for psi in data["grid"][next(iter(data["grid"]))])]
    grid_rows = [[n, *(_nan(v, "{:.3f}") for v in by_psi.values())] for n, by_psi in data["grid"].items()]
    sealed = ", ".join(
        f"`{name}` ({s['missions']} missions of the {s['kind']} kind, scenario seeds {s['scenario_seed']:,} + i, reset seeds "
        f"{s['reset_seed']:,} + i)"
        for name, s in data["sealed"].items()
    )
    sim = data["rows"][0]["power_simulated"]
    power, alpha = data["power"], data["alpha"]
    flights = "; ".join(
        f"`{r['command']}`: {r['wall_s']:.0f} s for {r['episodes_flown']} episodes" for r in data["rows"] if "command" in r
    )
    return (
        "\n\n".join(
            [
                f"The smallest paired headline difference (a policy minus `bilevel`, mission by mission) that each suite "
                f"detects with {power * 100:.0f} % power in a two-sided test at alpha = {alpha:g}, from `bilevel`'s own per-mission "
                "variance of the headline success indicator: delta* = sqrt(psi) (z_a sqrt(n) + z_b sqrt(n + z_b^2 - "
                "z_a^2)) / (n + z_b^2), z_a = 1.960, z_b = 0.842 (Connor 1987, about 2.80 sqrt(psi / n)), with the "
                "discordant fraction psi = 2 s^2: a candidate at `bilevel`'s rate whose outcomes are independent of "
                "`bilevel`'s. One correlated with `bilevel` (a residual over it) disagrees on fewer missions and is "
                "detected at a smaller difference. The simulated power is that of McNemar's normal test, which the formula "
                "approximates, and of the exact two-sided binomial test of the discordant pairs' signs (the sign-flip "
                "permutation test of the report, all flips enumerated), over "
                f"{sim['replicates']:,} seeded simulated suites; the exact test, being discrete, needs the slightly larger "
                "difference of the next column (solved from its exact power).",
                table(header, rows),
                "delta* against the discordant fraction psi, from the same formula, for the suites' sizes ('-': no "
                "difference of at most psi is detected at that power):",
                table(grid_header, grid_rows),
                "`bilevel`'s headline success by part of the powered suites: "
                + "; ".join(
                    f"`{r['suite']}` "
                    + ", ".join(f"{k} {v['bilevel_headline']:.2f} ({v['missions']})" for k, v in r["parts"].items())
                    for r in data["rows"]
                    if "parts" in r
                )
                + ".",
                f"Not flown: the sealed test split, {sealed}. Flights: {flights}; `bilevel`'s behaviour versions "
                + ", ".join(
                    f"{k} {v}" for k, v in [("env", data["bilevel_code"]["env"]), *data["bilevel_code"]["policies"].items()]
                )
                + " ("
                + ", ".join(f"{k} {v}" for k, v in data["bilevel_code"].items() if k not in ("env", "policies"))
                + ").",
                f"Command: `{data['command'].strip()}` ({data['wall_s']:.0f} s of flights with {data['workers']} worker"
                f"{'s' if data['workers'] != 1 else ''}; results: `benchmarks/results/suite_power.json`). Machine, as the "
                f"file records it: {data['machine']} (1-minute load average {', '.join(f'{x:.1f}' for x in data['load_average_1min'])} "
                "before and after each flight).",
            ]
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
