"""Where a vector-env step spends its time: the Gymnasium ``VectorEnv`` step, ``World.step``, the
compiled kernel with its inline noise draw (physics, noise, reward, observations), the kernel
reading noise drawn beforehand, the observation writer alone, and the noise drawn on its own
(compiled and numpy), at each ``--worlds`` count. Minimum over repeats of the mean of a block of
steps (the machine is shared). Writes ``results/kernel_profile.json`` and ``.md``.

    python benchmarks/kernel_profile.py [--worlds 1 1024 8192]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _results import section, table, write


def _best(fn, steps: int, repeats: int = 7) -> float:
    """Microseconds per call: the best of ``repeats`` blocks of ``steps`` calls."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(steps):
            fn(i)
        best = min(best, (time.perf_counter() - t0) / steps * 1e6)
    return best


def profile(n_worlds: int) -> dict[str, float]:
    from uavspoof_env.sim import kernel, normals
    from uavspoof_env.sim.world import _NO_RANGING, _NO_STATE
    from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv

    vec = UAVSpoofVectorEnv(n_worlds=n_worlds, seed=0)
    vec.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (8, vec.num_envs, 3)).astype(np.float32)
    for i in range(3):
        vec.step(acts[i])
    w = vec.batch.world
    a = acts[0].reshape(n_worlds, w.N, 3)
    E, N = w.E, w.N
    out, truncated = np.empty((len(kernel.OUTCOME_KEYS), E, N)), np.empty(E, dtype=bool)
    obs = np.empty((E, N, w.obs_dim), dtype=np.float32)
    state = (w.fields, w.flags, w.counters, w.k, w.terminated, w.paths, w.mission, w.zones, w.zone_uav, w.history)
    state += (w.max_steps, w.params)
    state += (w.K_gps, w.neighbours, w.gps, w.reverse, _NO_RANGING, w.team_state, w.team_h, *w._team_work)
    st = normals.get_state(np.random.default_rng(1))
    steps = max(5, 20_000 // (n_worlds * N))
    rows = {
        "Gymnasium VectorEnv.step": _best(lambda i: vec.step(acts[i % 8]), steps),
        "World.step": _best(lambda i: w.step(a), steps),
        "kernel: step_worlds, noise drawn inline": _best(
            lambda i: kernel.step_worlds(0, E, st, a, w._noise, *state, out, truncated, obs), steps
        ),
        "kernel: step_worlds, noise read from a buffer": _best(
            lambda i: kernel.step_worlds(0, E, _NO_STATE, a, w._noise, *state, out, truncated, obs), steps
        ),
        "kernel: write_observations alone": _best(
            lambda i: kernel.write_observations(
                0, E, w.fields, w.flags, w.counters, w.k, w.paths, w.zones, w.zone_uav, w.params, w.neighbours, obs
            ),
            steps,
        ),
        "noise alone, compiled (8 normals per UAV)": _best(lambda i: kernel.standard_normals(st, w._noise), steps),
        "noise alone, numpy": _best(lambda i: w.rng.standard_normal(out=w._noise), steps),
    }
    return {k: round(v, 2) for k, v in rows.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, nargs="+", default=[1, 1024, 8192])
    args = ap.parse_args()
    res = {str(n): profile(n) for n in args.worlds}
    meta = {"command": "python benchmarks/kernel_profile.py --worlds " + " ".join(map(str, args.worlds)), "agents": 3}
    data = {"meta": meta, "results": res}
    write("kernel_profile", data, render)


def render(data: dict) -> str:
    """``kernel_profile.md`` from ``kernel_profile.json``."""
    res = data["results"]
    worlds = list(res)
    stages = list(res[worlds[0]])
    return section(
        "kernel_profile",
        f"Stage timings of one vector step ({data['meta']['agents']} UAVs per world), in microseconds: the best of "
        "repeated blocks of steps (the machine is shared).",
        data["meta"]["command"],
        data["meta"].get("machine"),
        table(["stage"] + [f"{w} worlds (µs)" for w in worlds], [[s] + [f"{res[w][s]:,.1f}" for w in worlds] for s in stages]),
    )


if __name__ == "__main__":
    main()
