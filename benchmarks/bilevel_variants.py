"""Variants of ``bilevel`` flown on the evaluation suites beside it: what its paired intervals do
when a policy differs from the baseline by almost nothing, and by a wider escape margin.

- ``eps_0_01``, ``eps_0_05``, ``eps_0_2``: ``bilevel`` plus a random *shielded* correction. A
  shielded residual (docs/learned-policies.md#learners-and-set-ups) adds ``RESIDUAL_SCALE a`` to the
  baseline's acceleration where ``BiLevel.guard`` is down, ``a`` held for the learning interface's
  decision interval (5 control periods). Here ``a`` is drawn from ``N(0, eps^2)`` per UAV and
  decision, seeded by the episode's reset seed: an untrained residual with exploration noise
  ``eps`` (0.2: the residual rows' start), or a trained one whose correction is that small. Its
  paired intervals are the floor of what any such residual can show, whatever it learned:
  trajectories that part by centimetres meet a zone at another point and time.
- ``margin_20``: ``bilevel`` with the escape controller's potential acting 20 m beyond
  ``r_effect`` instead of 10 m (docs/decisions.md#esc-weights), the margin that gets every
  one-spoofer visit of ``benchmarks/multi_spoofer.py`` out in time.
- ``held``: ``BiLevel(escape="held")``, the escape ``bilevel`` flies with several zones (a dash
  held until the estimate is out; docs/decisions.md#spoofer-list) used with the suites' one zone
  too.

``python benchmarks/bilevel_variants.py [--workers 2]`` (from the repository root) flies
``bilevel`` and the five variants on the first 100 missions of ``heldout`` and 50 of ``hard`` with
``uavspoof evaluate`` (the episodes under ``--out``, default ``runs/bilevel_variants``; finished
ones are reused) and writes ``results/bilevel_variants.json`` and ``.md``: per suite and variant the
paired difference against ``bilevel`` (mean and 95 % bootstrap interval). One variant by hand:
``uavspoof evaluate --policy bilevel --policy benchmarks.bilevel_variants:eps_0_05 --suite heldout
--episodes 100 --out DIR``.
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

import numpy as np

from uavspoof_env.agents.train import DECISION_INTERVAL  # control periods per decision, as the reference rows train
from uavspoof_env.baselines.bilevel import BiLevel
from uavspoof_env.baselines.esc import ESCWeights
from uavspoof_env.learning.batch import residual_action

EPSILONS = (0.01, 0.05, 0.2)
SUITES = (("heldout", 100), ("hard", 50))
METRICS = (
    ("headline_success", "headline success", "{:+.2f}"),
    ("arrival_spread_s", "arrival spread (s)", "{:+.2f}"),
    ("mission_time_s", "mission time (s)", "{:+.1f}"),
    ("zone_cost_steps", "steps in zone after k_a+k_esc", "{:+.1f}"),
    ("estimation_cost_steps", "steps with error > zeta", "{:+.1f}"),
    ("control_effort", "control effort (m^2/s^3 per UAV)", "{:+.1f}"),
)


class PerturbedBiLevel(BiLevel):
    """``bilevel`` plus a random shielded correction of standard deviation ``eps`` (module docstring)."""

    def __init__(self, env, eps: float = 0.05, **kw):
        super().__init__(env, **kw)
        if not np.isfinite(eps) or eps < 0:
            raise ValueError(f"eps: must be a finite number >= 0, got {eps!r}")
        self.eps = float(eps)
        self._rng = np.random.default_rng(0)
        self._period = 0
        self._a = np.zeros((len(self.agents), 2))

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._rng = np.random.default_rng([0 if seed is None else int(seed), 7])
        self._period = 0

    def act_array(self, obs: np.ndarray) -> np.ndarray:
        base = super().act_array(obs)
        if self._period % DECISION_INTERVAL == 0:
            self._a = self.eps * self._rng.standard_normal(self._a.shape)
        self._period += 1
        return residual_action(base, self._a, self.guard)


def eps_0_01(env):
    return PerturbedBiLevel(env, eps=0.01)


def eps_0_05(env):
    return PerturbedBiLevel(env, eps=0.05)


def eps_0_2(env):
    return PerturbedBiLevel(env, eps=0.2)


def margin_20(env):
    return BiLevel(env, weights=ESCWeights(margin=20.0))


def held(env):
    return BiLevel(env, escape="held")


VARIANTS = ("eps_0_01", "eps_0_05", "eps_0_2", "margin_20", "held")


def _cell(entry: dict | None, fmt: str) -> str:
    if not entry or entry.get("mean") is None:
        return "-"
    lo, hi = entry["ci95"]
    return f"{fmt.format(entry['mean'])} [{fmt.format(lo)}, {fmt.format(hi)}]"


def main() -> None:
    from _results import write  # (here: the evaluation workers import this module as benchmarks.bilevel_variants)

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--out", default="runs/bilevel_variants", help="evaluation folders (default runs/bilevel_variants)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    names = [f"benchmarks.bilevel_variants:{v}" for v in VARIANTS]
    rows = []
    for suite, n in SUITES:
        out = Path(args.out) / suite
        cmd = [sys.executable, "-m", "uavspoof_env", "evaluate", "--policy", "bilevel"]
        cmd += [a for name in names for a in ("--policy", name)]
        cmd += ["--suite", suite, "--episodes", str(n), "--out", str(out), "--workers", str(args.workers)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        summary = json.loads((out / "results.json").read_text())["summary"]
        for v, name in zip(VARIANTS, names):
            paired = summary[name]["paired_vs_bilevel"]
            rows.append({"suite": suite, "episodes": n, "variant": v, "paired_vs_bilevel": paired})
    wall = time.perf_counter() - t0
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    data = {"rows": rows, "wall_s": wall, "machine": machine, "workers": args.workers}
    write("bilevel_variants", data, render)


def render(data: dict) -> str:
    """``bilevel_variants.md`` from ``bilevel_variants.json``."""
    from _results import table

    episodes = {r["suite"]: r["episodes"] for r in data["rows"]}
    rows = [[r["suite"], r["variant"], *(_cell(r["paired_vs_bilevel"].get(m), f) for m, _, f in METRICS)] for r in data["rows"]]
    return (
        "\n\n".join(
            [
                "Variants of `bilevel` against `bilevel` on the same missions "
                f"({', '.join(f'{n} of `{s}`' for s, n in episodes.items())}): paired difference, variant minus `bilevel`, "
                "mean [95 % bootstrap interval]. `eps_*`: a random shielded correction of that standard deviation (the floor "
                "of a shielded residual); `margin_20`: the escape controller's margin at 20 m instead of 10 m; `held`: the "
                "held escape of several zones with the one zone.",
                table(["suite", "variant", *(label for _, label, _ in METRICS)], rows),
                f"`python benchmarks/bilevel_variants.py --workers {data.get('workers', 2)}` ({data['wall_s']:.0f} s), "
                f"{data['machine']}.",
            ]
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
