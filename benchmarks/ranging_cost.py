"""What inter-UAV ranging costs the vector step: the Gymnasium ``VectorEnv`` with ``ranging`` off
and on, same missions and actions, in alternating rounds in one process (the order reversed every
other round). Reports world-steps/s, medians of rounds, and on/off per world count. With ranging
off the kernel skips one branch per UAV; the cost against a tree without the sensor is what
``compare_trees.py`` measures. Writes ``results/ranging_cost.json`` and ``.md``.

    python benchmarks/ranging_cost.py [--worlds 1024 8192] [--seconds 1] [--rounds 5]
"""

from __future__ import annotations

import argparse
import platform
import sys

import numpy as np
from _results import section, table, write
from threads import rate  # world-steps per second over about `seconds`


def main() -> None:
    from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv

    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, nargs="+", default=[1024, 8192])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    envs = {}
    for n in args.worlds:
        for on in (False, True):
            vec = UAVSpoofVectorEnv(n_worlds=n, seed=0, ranging=on)
            vec.reset(seed=0)
            acts = np.random.default_rng(0).uniform(-1, 1, (8, vec.num_envs, 3)).astype(np.float32)
            for i in range(3):
                vec.step(acts[i])
            envs[(n, on)] = (vec, acts)
    runs: dict[str, list[float]] = {}
    for r in range(args.rounds):
        keys = list(envs) if r % 2 == 0 else list(envs)[::-1]
        for n, on in keys:
            vec, acts = envs[(n, on)]
            runs.setdefault(f"{n}/{'on' if on else 'off'}", []).append(rate(vec, acts, args.seconds))
        print(f"round {r} done", flush=True)
    res = {}
    for n in args.worlds:
        off, on = np.array(runs[f"{n}/off"]), np.array(runs[f"{n}/on"])
        res[str(n)] = {"off": off.tolist(), "on": on.tolist(), "on_over_off_median": float(np.median(on / off))}
    machine = f"{platform.machine()}, {platform.processor() or 'unknown processor'}, Python {platform.python_version()}"
    meta = {"command": "python benchmarks/ranging_cost.py " + " ".join(sys.argv[1:]), "rounds": args.rounds, "machine": machine}
    write("ranging_cost", {"meta": meta, "results": res}, render)


def render(data: dict) -> str:
    """``ranging_cost.md`` from ``ranging_cost.json``."""
    m = data["meta"]
    rows = []
    for n, q in data["results"].items():
        cost = 1.0 / q["on_over_off_median"] - 1.0
        rows.append([n, f"{np.median(q['off']):,.0f}", f"{np.median(q['on']):,.0f}", f"{q['on_over_off_median']:.2f}x",
                     f"{100 * cost:+.0f} %"])  # fmt: skip
    return section(
        "ranging_cost",
        f"The Gymnasium vector env of the `paper` mission, `ranging` off and on, medians of {m['rounds']} alternating rounds "
        "in one process; the step time added by ranging is 1 / (on / off) - 1.",
        m["command"],
        m.get("machine"),
        table(["worlds", "off (world-steps/s)", "on (world-steps/s)", "on / off", "step time added"], rows),
    )  # fmt: skip


if __name__ == "__main__":
    main()
