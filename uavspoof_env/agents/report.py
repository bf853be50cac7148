"""The tables of ``uavspoof evaluate``: per-policy metrics with intervals, and paired differences
against the reference policy (``bilevel``) on the same missions.

- **Headline success**: every UAV arrived, the arrival spread is at most
  :data:`HEADLINE_SPREAD_S`, and no UAV spent a step inside a known zone after its escape deadline
  ``k_a + k_esc``: only a safe, coordinated flight passes. **Arrival** (every UAV arrived) is kept
  beside it.
- Rates get Wilson intervals (``scipy.stats.binomtest``); the other metrics, skewed counts and
  times, percentile bootstrap intervals over episodes (:func:`uavspoof_env.agents.stats.bootstrap_interval`).
- Paired differences (policy minus reference, mission by mission, :func:`uavspoof_env.agents.stats.paired_difference`):
  every policy flies the same suite episodes with the same seeds, so mission difficulty cancels.
  Spread and mission time exist only for episodes where every UAV arrived; their pairs need both.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy import stats

from uavspoof_env.agents.stats import bootstrap_interval, paired_difference

HEADLINE_SPREAD_S = 1.0
REFERENCE = "bilevel"


def headline_success(e: dict) -> bool:
    """Every UAV arrived, spread <= :data:`HEADLINE_SPREAD_S`, no zone step after the deadline."""
    spread = e["arrival_spread_s"]
    return bool(e["terminated"]) and spread is not None and spread <= HEADLINE_SPREAD_S and sum(e["cost_zone_steps"]) == 0


def _value(x) -> float:
    return float("nan") if x is None else float(x)


# metric: (per-episode value, decimals in the table, column title)
METRICS: dict[str, tuple[Callable[[dict], float], int, str]] = {
    "headline_success": (
        lambda e: float(headline_success(e)),
        2,
        f"headline success (all arrive, spread <= {HEADLINE_SPREAD_S:g} s, no late zone step)",
    ),
    "success_rate": (lambda e: float(bool(e["terminated"])), 2, "all arrived"),
    "arrival_spread_s": (lambda e: _value(e["arrival_spread_s"]), 2, "arrival spread (s)"),
    "mission_time_s": (lambda e: _value(e["mission_time_s"]), 1, "mission time (s)"),
    "zone_cost_steps": (lambda e: float(sum(e["cost_zone_steps"])), 1, "steps in zone after k_a+k_esc"),
    "estimation_cost_steps": (lambda e: float(sum(e["cost_estimation_steps"])), 1, "steps with error > zeta"),
    "control_effort": (lambda e: float(np.mean(e["control_effort"])), 1, "control effort (m^2/s^3 per UAV)"),
}
RATES = ("headline_success", "success_rate")


def _wilson(values: np.ndarray) -> dict:
    k, n = int(values.sum()), int(values.size)
    ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    return {"mean": k / n, "ci95": [float(ci.low), float(ci.high)], "n": n}


def _interval(values: np.ndarray) -> dict:
    b = bootstrap_interval(values)
    if b["n"] == 0:
        return {"mean": None, "ci95": [None, None], "n": 0}
    return {"mean": b["mean"], "ci95": [b["low"], b["high"]], "n": b["n"]}


def summarise(episodes: list[dict]) -> dict:
    """Per policy: episode count, each metric's mean and 95 % interval; and, for every policy but
    the reference, ``paired_vs_<reference>``: each metric's paired difference with its interval and
    permutation p-value."""
    by_policy: dict[str, dict[int, dict]] = {}
    for e in episodes:
        by_policy.setdefault(e["policy"], {})[e["index"]] = e
    out: dict[str, dict] = {}
    for spec, eps in by_policy.items():
        row: dict = {"episodes": len(eps)}
        for name, (value, _, _) in METRICS.items():
            v = np.array([value(e) for e in eps.values()])
            row[name] = _wilson(v) if name in RATES else _interval(v)
        out[spec] = row
    ref = by_policy.get(REFERENCE)
    if ref is not None:
        for spec, eps in by_policy.items():
            if spec == REFERENCE:
                continue
            common = sorted(set(eps) & set(ref))
            paired = {}
            for name, (value, _, _) in METRICS.items():
                d = paired_difference([value(eps[i]) for i in common], [value(ref[i]) for i in common])
                paired[name] = {"mean": d["mean"], "ci95": [d["low"], d["high"]], "n": d["n"], "p_value": d["p_value"]}
            out[spec][f"paired_vs_{REFERENCE}"] = paired
    return out


def _cell(m: dict, p: int) -> str:
    if m["mean"] is None or not np.isfinite(m["mean"]):
        return "-"
    lo, hi = m["ci95"]
    if lo is None or not np.isfinite(lo):
        return f"{m['mean']:.{p}f}"
    return f"{m['mean']:.{p}f} [{lo:.{p}f}, {hi:.{p}f}]"


def _name(spec: str) -> str:
    """A policy's name in the tables: its folder's name (``row/seed_S`` for the seeds of a row)."""
    if "/" not in spec:
        return spec
    p = Path(spec)
    return f"{p.parent.name}/{p.name}" if p.name.startswith("seed_") else p.name


def markdown(summary: dict) -> str:
    """The per-policy table, then the paired differences against the reference."""
    cols = list(METRICS)
    lines = [
        "| policy | episodes | " + " | ".join(METRICS[c][2] for c in cols) + " |",
        "|---|---|" + "---|" * len(cols),
    ]
    for spec, m in summary.items():
        lines.append(f"| {_name(spec)} | {m['episodes']} | " + " | ".join(_cell(m[c], METRICS[c][1]) for c in cols) + " |")
    text = "\n".join(lines) + (
        "\n\nMean [95 % CI] over episodes. Rates: Wilson intervals; the other metrics: percentile bootstrap "
        "(spread and mission time over the episodes where every UAV arrived).\n"
    )
    key = f"paired_vs_{REFERENCE}"
    paired = [(spec, m[key]) for spec, m in summary.items() if key in m]
    if paired:
        text += (
            f"\nPaired differences, policy minus `{REFERENCE}` on the same missions: mean [95 % bootstrap CI] "
            "(sign-flip permutation p-value).\n\n"
        )
        rows = ["| policy | " + " | ".join(METRICS[c][2] for c in cols) + " |", "|---|" + "---|" * len(cols)]
        for spec, d in paired:
            cells = []
            for c in cols:
                cell = _cell(d[c], METRICS[c][1])
                cells.append(cell if cell == "-" else f"{cell} (p {d[c]['p_value']:.3f})")
            rows.append(f"| {_name(spec)} | " + " | ".join(cells) + " |")
        text += "\n".join(rows) + "\n"
    return text
