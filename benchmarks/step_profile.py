"""Where a world step spends its time: each stage timed alone, at 1 and 1024 worlds (3 UAVs,
``paper``, random actions, after 400 warm-up steps), minimum over repeats. Writes
``results/step_profile.json`` and ``.md``.

    python benchmarks/step_profile.py [--counts 1 1024]
"""

from __future__ import annotations

import argparse
import json
import timeit
from pathlib import Path

import numpy as np

from uavspoof_env import actions as act
from uavspoof_env.config import make_scenario
from uavspoof_env.core import model
from uavspoof_env.world import World

OUT = Path(__file__).parent / "results"


def warm_world(E: int) -> tuple[World, np.ndarray, np.ndarray]:
    """A ``paper`` world of ``E`` envs after 400 random-action steps, and one step's ``(u, z)``."""
    w = World(make_scenario("paper"), E)
    w.seed(0)
    w.reset()
    A = np.random.default_rng(0).uniform(-1, 1, (16, E, 3, 3))
    for i in range(400):
        w.step(*act.to_physical(A[i % 16], w))
    u, z = act.to_physical(A[0], w)
    return w, u, z


def profile(E: int) -> dict[str, float]:
    w, u, z = warm_world(E)
    A = np.random.default_rng(0).uniform(-1, 1, (E, 3, 3))
    onset = np.zeros((E, 3), bool)
    onset[::70, 0] = True  # about the false-alarm rate of 1024 worlds (0.5 % per UAV-step)
    n = 100 if E > 100 else 1000

    def t(fn) -> float:  # microseconds per call
        return min(timeit.repeat(fn, number=n, repeat=7)) / n * 1e6

    return {
        "whole step (World.step)": t(lambda: w.step(u, z)),
        "observations": t(w.observations),
        "action mapping (to_physical)": t(lambda: act.to_physical(A, w)),
        "noise draw (8 normals per UAV)": t(lambda: w.rng.standard_normal((E, 3, 8))),
        "velocity governor": t(lambda: model.velocity_governor(w.v, np.moveaxis(u, -1, 0), 0.1, 5.0, 2.0, axis=0)),
        "reward, costs, flags": t(lambda: w._outcome(w.s * 0.0)),
        "Est. 1 update": t(lambda: w._step_gps_filter(w.u, w.r, w.v)),
        f"escape times for {int(onset.sum())} detections": t(lambda: w._detect(onset)),
        "one numpy multiply, (E, N) by (E, N)": t(lambda: w.s * w.S),
        "one numpy multiply, (2, E, N) by (E, N), broadcast": t(lambda: w.r * w.s),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 1024])
    args = ap.parse_args()
    res = {str(E): profile(E) for E in args.counts}
    OUT.mkdir(exist_ok=True)
    (OUT / "step_profile.json").write_text(json.dumps(res, indent=2))
    head = "| stage | " + " | ".join(f"{E} worlds (µs)" for E in res) + " |"
    lines = [head, "|---" * (len(res) + 1) + "|"]
    for stage in res[str(args.counts[0])]:
        key = stage if not stage.startswith("escape") else None
        vals = [r.get(stage) if key else next(v for k, v in r.items() if k.startswith("escape")) for r in res.values()]
        label = stage if key else "escape times at detection (1 world: 1 detection; 1024 worlds: 15, the false-alarm rate)"
        lines.append(f"| {label} | " + " | ".join(f"{v:.1f}" for v in vals) + " |")
    (OUT / "step_profile.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
