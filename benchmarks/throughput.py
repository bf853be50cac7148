"""Throughput of the environment against its peers, all measured in one process, in rounds.

- PettingZoo env (paper scenario, 3 agents, default settings and full infos, random actions)
  against mpe2 ``simple_spread`` (``simple_spread_v4``, or ``_v3`` before mpe2 1.2; 3 agents,
  continuous actions), both through the parallel API.
- The PettingZoo env on a ring graph (``scenario="random"``) at ``--team-sizes`` agents, from
  pre-built action dicts (the same small cost at every size): env-steps/s, agent-steps/s and
  microseconds per agent-step; no peer, the ratio is the per-agent-step cost against N = 30 (or the
  smallest size) in the same round. A size the env refuses is recorded and skipped.
- The project's vector envs over one batched world (the Gymnasium ``VectorEnv`` and the SB3
  ``VecEnv``, which must build a list of per-UAV info dicts) at ``--counts`` worlds against VMAS
  ``simple_spread`` (3 agents) on the CPU with the same numbers of environments; at
  ``--threaded-counts`` also the Gymnasium ``VectorEnv`` built with ``num_threads=t`` for each
  ``t > 1`` of ``--threads`` (recorded as not supported where the constructor refuses it).

Rounds alternate the contestants so that machine noise hits both; medians are reported, and each
ratio is the median of the per-round ratios. Each env is built (and warmed up) once, at its first
measurement, and reset before every later one. Writes ``throughput.json`` and ``.md`` to ``--out``
after every case of every round, so an interruption keeps the finished ones; the Markdown ends
with a table of the speed goals.

    python benchmarks/throughput.py [--seconds 1.0] [--rounds 5] [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shlex
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import numpy as np
from _results import section, table

OUT = Path(__file__).parent / "results"
WARMUP_STEPS = 3  # untimed steps after building (a JIT compiles here, not in the first round)
POOL = 16  # pre-made actions cycled through

Build = Callable[[], tuple[Callable[[], bool], Callable[[], object], int]]  # -> (step, reset, worlds per step)


def _timed(step, reset, seconds: float) -> float:
    """Steps per second of ``step`` over about ``seconds`` (calls ``reset`` when it returns True)."""
    reset()
    n, t0 = 0, time.perf_counter()
    while True:
        if step():
            reset()
        n += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


def mpe2_name() -> str:
    """``simple_spread_v4`` (mpe2 >= 1.2) where it exists, else ``simple_spread_v3``."""
    import importlib

    for name in ("simple_spread_v4", "simple_spread_v3"):
        try:
            importlib.import_module(f"mpe2.{name}")
            return name
        except ImportError:
            continue
    raise ImportError("mpe2 has neither simple_spread_v4 nor simple_spread_v3")


def ours_parallel() -> tuple:
    from uavspoof_env import uav_spoof_v0

    env = uav_spoof_v0.parallel_env()
    acts = np.random.default_rng(0).uniform(-1, 1, (4096, 3, 3)).astype(np.float32)
    i = [0]

    def step():
        a = acts[i[0] % 4096]
        i[0] += 1
        env.step({ag: a[j] for j, ag in enumerate(env.possible_agents)})
        return not env.agents

    return step, lambda: env.reset(seed=0), 1


def mpe2_parallel(name: str) -> tuple:
    import importlib

    mod = importlib.import_module(f"mpe2.{name}")
    env = mod.parallel_env(N=3, continuous_actions=True, max_cycles=10**9)
    acts = np.random.default_rng(0).uniform(0, 1, (4096, 3, 5)).astype(np.float32)
    i = [0]

    def step():
        a = acts[i[0] % 4096]
        i[0] += 1
        env.step({ag: a[j] for j, ag in enumerate(env.possible_agents)})
        return not env.agents

    return step, lambda: env.reset(seed=0), 1


def ours_ring(n_agents: int) -> tuple:
    from uavspoof_env import uav_spoof_v0

    env = uav_spoof_v0.parallel_env(scenario="random", scenario_seed=0, num_agents=n_agents, graph="ring")
    acts = np.random.default_rng(0).uniform(-1, 1, (POOL, n_agents, 3)).astype(np.float32)
    dicts = [dict(zip(env.possible_agents, a)) for a in acts]  # built once: a step only picks one
    i = [0]

    def step():
        env.step(dicts[i[0] % POOL])
        i[0] += 1
        return not env.agents

    return step, lambda: env.reset(seed=0), 1


def ours_vector(n_worlds: int, kind: str = "gym", num_threads: int | None = None) -> tuple:
    threads = {} if num_threads is None else {"num_threads": num_threads}
    if kind == "gym":
        from uavspoof_env.views.gymnasium_vector import UAVSpoofVectorEnv

        vec = UAVSpoofVectorEnv(n_worlds=n_worlds, seed=0, **threads)
        reset = lambda: vec.reset(seed=0)  # noqa: E731
    else:
        from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

        vec = UAVSpoofVecEnv(n_worlds=n_worlds, seed=0, **threads)
        reset = vec.reset
    acts = np.random.default_rng(0).uniform(-1, 1, (POOL, vec.num_envs, 3)).astype(np.float32)
    i = [0]

    def step():
        vec.step(acts[i[0] % POOL])
        i[0] += 1
        return False  # auto-resets inside

    return step, reset, n_worlds


def vmas_vector(n_envs: int) -> tuple:
    import torch
    import vmas

    torch.set_num_threads(1)
    env = vmas.make_env("simple_spread", num_envs=n_envs, device="cpu", continuous_actions=True, n_agents=3, seed=0)
    acts = [[torch.rand(n_envs, 2) * 2 - 1 for _ in range(3)] for _ in range(POOL)]
    i = [0]

    def step():
        env.step(acts[i[0] % POOL])
        i[0] += 1
        return False

    return step, env.reset, n_envs


class Contestant:
    """One env, built and warmed up at its first measurement and reused (reset) in later rounds."""

    def __init__(self, build: Build, agents: int, label: str):
        self.build, self.agents, self.label = build, agents, label
        self.env: tuple | None = None

    def measure(self, seconds: float) -> float:
        """Env-steps per second (one world stepping once is one env-step)."""
        if self.env is None:
            step, reset, worlds = self.build()
            reset()
            for _ in range(WARMUP_STEPS):
                if step():
                    reset()
            self.env = step, reset, worlds
        step, reset, worlds = self.env
        return _timed(step, reset, seconds) * worlds


def _cases(args, spread: str) -> dict[str, dict[str, Contestant]]:
    """Each case: contestants measured in turn (order reversed every other round); ``peer`` last."""
    meta = {"mpe2_env": spread}
    cases = {
        "parallel": {
            "ours": Contestant(ours_parallel, 3, _label("parallel", "ours", meta)),
            "peer": Contestant(lambda: mpe2_parallel(spread), 3, _label("parallel", "peer", meta)),
        }
    }
    cases["ring"] = {f"N{n}": Contestant(lambda n=n: ours_ring(n), n, _label("ring", f"N{n}", meta)) for n in args.team_sizes}
    for n in args.counts:
        key = f"vector_{n}"
        c = {
            "ours": Contestant(lambda n=n: ours_vector(n, "gym"), 3, _label(key, "ours", meta)),
            "ours_sb3": Contestant(lambda n=n: ours_vector(n, "sb3"), 3, _label(key, "ours_sb3", meta)),
        }
        if n in args.threaded_counts:
            for t in (t for t in args.threads if t > 1):
                c[f"ours_t{t}"] = Contestant(lambda n=n, t=t: ours_vector(n, "gym", t), 3, _label(key, f"ours_t{t}", meta))
        c["peer"] = Contestant(lambda n=n: vmas_vector(n), 3, _label(key, "peer", meta))
        cases[key] = c
    return cases


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="per measurement")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 32, 1024, 8192], help="worlds of the vector envs")
    ap.add_argument("--team-sizes", type=int, nargs="+", default=[3, 30, 100, 300, 1000], help="agents of the ring rows")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="num_threads of the vector env (1: serial)")
    ap.add_argument("--threaded-counts", type=int, nargs="+", default=[1024, 8192], help="worlds with threaded rows")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for throughput.json and .md")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    torch.set_num_threads(1)  # both contestants single-threaded numpy/torch on this 2-core machine (threads: ours_t*)
    spread = mpe2_name()
    cases = _cases(args, spread)
    meta = _meta(args, spread)
    print(f"mpe2 env: {spread}; {meta['machine']}; python {meta['python']}", flush=True)
    # runs[case][name]: one value per round (None where the contestant was not measured)
    runs: dict[str, dict[str, list[float | None]]] = {k: {name: [] for name in c} for k, c in cases.items()}
    skipped: dict[str, dict[str, str]] = {}
    for r in range(args.rounds):
        for key, contestants in cases.items():
            names = list(contestants) if r % 2 == 0 else list(contestants)[::-1]
            for name in names:
                value = None
                if name not in skipped.get(key, {}):
                    try:
                        value = contestants[name].measure(args.seconds)
                    except Exception as e:  # a refused size or keyword: record it, skip the row
                        why = f"{type(e).__name__}: {e}"
                        if isinstance(e, TypeError) and name.startswith("ours_t") and "num_threads" in str(e):
                            why = f"not supported ({why})"
                        skipped.setdefault(key, {})[name] = why
                        contestants[name].env = None
                        print(f"round {r} {key} {name}: skipped: {why}", flush=True)
                runs[key][name].append(value)
            line = ", ".join(
                f"{name} {v:,.0f}" + (f" ({1e6 / (v * contestants[name].agents):.2f} us/agent-step)" if key == "ring" else "")
                for name in contestants
                if (v := runs[key][name][-1]) is not None
            )
            unit = "env-steps/s" if key != "ring" else "env-steps/s, us per agent-step"
            print(f"round {r} {key} ({unit}): {line or 'nothing measured'}", flush=True)
            meta["rounds"] = r + 1 if key == list(cases)[-1] else r
            _write(runs, cases, skipped, meta, args.out)  # an interruption keeps the finished cases
    print((args.out / "throughput.md").read_text(), flush=True)


def _meta(args, spread: str) -> dict:
    def version(pkg: str) -> str:
        try:
            return metadata.version(pkg)
        except metadata.PackageNotFoundError:
            return "not installed"

    cpu = ""
    try:
        cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "")
    except OSError:
        pass
    try:  # read-only
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent
        ).stdout.strip()
    except OSError:
        commit = ""
    return {
        "command": shlex.join(["python", *sys.argv]),
        "machine": platform.platform(),
        "processor": platform.processor() or cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "versions": {
            p: version(p) for p in ("numpy", "numba", "torch", "vmas", "mpe2", "pettingzoo", "gymnasium", "stable-baselines3")
        },
        "git_commit": commit,
        "mpe2_env": spread,
        "seconds_per_measurement": args.seconds,
        "rounds": 0,
        "rounds_requested": args.rounds,
        "counts": args.counts,
        "team_sizes": args.team_sizes,
        "threads": args.threads,
        "threaded_counts": args.threaded_counts,
        "agents": "3 (ring rows: their team size)",
        "actions": "uniform random, pre-generated (ring rows: pre-built action dicts)",
        "torch_threads": 1,
    }


def _paired(a: list, b: list) -> tuple[np.ndarray, np.ndarray]:
    """The rounds where both were measured."""
    keep = [(x, y) for x, y in zip(a, b) if x is not None and y is not None]
    return np.array([x for x, _ in keep], dtype=float), np.array([y for _, y in keep], dtype=float)


def _median(values: list) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def _ratio(a: list, b: list) -> float | None:
    """Median of the per-round ratios a / b."""
    x, y = _paired(a, b)
    return float(np.median(x / y)) if len(x) else None


def _cost_ratio(runs_ring: dict, n: int, ref: int) -> float | None:
    """Median over rounds of (per-agent-step cost at n agents) / (the same at ref agents)."""
    x, y = _paired(runs_ring.get(f"N{n}", []), runs_ring.get(f"N{ref}", []))
    return float(np.median((y * ref) / (x * n))) if len(x) else None


def _short(why: str, n: int = 120) -> str:
    """An error for the Markdown (the JSON keeps it whole)."""
    return why if len(why) <= n else why[: n - 3] + "..."


def _fmt(x: float | None, spec: str = ",.0f", suffix: str = "") -> str:
    return "—" if x is None else f"{x:{spec}}{suffix}"


def _write(runs, cases, skipped, meta, out: Path) -> None:
    rows: dict[str, dict] = {}
    ring = runs.get("ring", {})
    sizes = [int(name[1:]) for name in ring]
    measured = [n for n in sizes if _median(ring[f"N{n}"]) is not None]
    ref = 30 if 30 in measured else (min(measured) if measured else None)
    for key, r in runs.items():
        if key == "ring":
            for name, values in r.items():
                o = _median(values)
                if o is None:
                    continue
                n = cases[key][name].agents
                rows[f"ring_{n}"] = {
                    "agents": n,
                    "ours": values,
                    "ours_median": o,
                    "agent_steps_median": _median([None if v is None else v * n for v in values]),
                    "us_per_agent_step_median": _median([None if v is None else 1e6 / (v * n) for v in values]),
                    f"cost_per_agent_step_vs_N{ref}_median": _cost_ratio(r, n, ref) if ref is not None else None,
                }
            continue
        peer = r["peer"]
        rows[key] = {"peer": peer, "peer_median": _median(peer)}
        for name in (k for k in r if k != "peer"):
            o = _median(r[name])
            if o is None:
                continue
            rows[key][name] = r[name]
            rows[key][f"{name}_median"] = o
            rows[key][f"{name}_ratio_median"] = _ratio(r[name], peer)
            if name.startswith("ours_t"):
                rows[key][f"{name}_vs_serial_ratio_median"] = _ratio(r[name], r["ours"])
    payload = {"meta": meta, "results": rows, "skipped": skipped, "goals": _goals(rows, runs, skipped, ref)}
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(payload, indent=2)
    (out / "throughput.json").write_text(text)
    (out / "throughput.md").write_text(render(json.loads(text)))  # from the file's text, as a re-render reads it


def _label(key: str, name: str, meta: dict) -> str:
    """The table's name of contestant ``name`` of case ``key`` (``ring``'s are ``N<agents>``)."""
    if key == "parallel":
        return "PettingZoo parallel env, paper, 3 agents" if name == "ours" else f"mpe2 {meta['mpe2_env']} (3 agents)"
    if key == "ring":
        return f"PettingZoo parallel env, ring, {name[1:]} agents"
    n = key.removeprefix("vector_")
    if name == "peer":
        return f"VMAS simple_spread ({n} envs)"
    if name == "ours_sb3":
        return f"SB3 VecEnv, {n} worlds"
    if name.startswith("ours_t"):
        return f"Gymnasium VectorEnv, {n} worlds, {name[6:]} threads"
    return f"Gymnasium VectorEnv, {n} worlds"


def render(data: dict) -> str:
    """``throughput.md`` from ``throughput.json``: the docs section, its table of every case and
    the goals."""
    meta, res = data["meta"], data["results"]
    v = meta["versions"]
    ref = next(
        (m.group(1) for q in res.values() for k in q if (m := re.match(r"cost_per_agent_step_vs_N(\d+)_median$", k))), "30"
    )
    rows = []
    for key, q in res.items():
        if key.startswith("ring_"):
            n, o = q["agents"], q["ours_median"]
            cost = q[f"cost_per_agent_step_vs_N{ref}_median"]
            rows.append([_label("ring", f"N{n}", meta), f"{o:,.0f}", f"{o * n:,.0f}", f"{q['us_per_agent_step_median']:.3f}",
                         "none", "—", "—", f"cost per agent-step / N={ref}: {_fmt(cost, '.2f', 'x')}"])  # fmt: skip
            continue
        peer, p = _label(key, "peer", meta), q["peer_median"]
        for name in (k for k, x in q.items() if k != "peer" and isinstance(x, list)):
            o = q[f"{name}_median"]
            other = ""
            if name.startswith("ours_t"):
                other = f"{name[6:]} threads / serial: {_fmt(q[f'{name}_vs_serial_ratio_median'], '.2f', 'x')}"
            rows.append([_label(key, name, meta), f"{o:,.0f}", f"{o * 3:,.0f}", f"{1e6 / (o * 3):.3f}", peer, _fmt(p),
                         _fmt(q[f"{name}_ratio_median"], ".2f", "x"), other])  # fmt: skip
    cases = table(
        ["case", "ours env-steps/s", "ours agent-steps/s", "µs per agent-step", "peer", "peer env-steps/s",
         "ratio to peer (median of rounds)", "other ratio (median of rounds)"],
        rows,
    )  # fmt: skip
    skipped = [f"- {_label(k, n, meta)}: {_short(why)}" for k, s in data["skipped"].items() for n, why in s.items()]
    goals = table(
        ["goal", "measured", "must", "met?", "aim", "aim reached?"],
        [[g["goal"], g["measured"], g["must"], g["met"], g["aim"], g["aim_reached"]] for g in data["goals"]],
    )
    commit = f"; commit `{meta['git_commit'][:7]}`" if meta.get("git_commit") else ""
    machine = (
        f"{meta['machine']}, {meta['processor']}, {meta['cpu_count']} CPUs, Python {meta['python']}, numpy {v['numpy']}, "
        f"numba {v['numba']}, torch {v['torch']} ({meta['torch_threads']} thread), vmas {v['vmas']}, mpe2 {v['mpe2']}{commit}"
    )
    return section(
        "throughput",
        f"Random actions, pre-generated; the peers in the same process, contestants alternating, order reversed every "
        f"other round; medians of {meta['rounds']} rounds of {meta['seconds_per_measurement']:g} s per measurement, and each "
        "ratio the median of the per-round ratios. An env-step steps every agent of every world once. The ring rows fly "
        f"random missions of `N` UAVs on a ring and have no peer: their other ratio is the cost per agent-step against "
        f"`N = {ref}`. mpe2 env: `{meta['mpe2_env']}`.",
        meta["command"],
        machine,
        cases,
        "\n".join(["Skipped:", "", *skipped]) if skipped else "",
        "Goals set for the step, judged on this run (the musts of the vector-env goals on the serial env, their aims on "
        "the best of serial and threaded):",
        goals,
    )


def _goals(rows, runs, skipped, ref) -> list[dict]:
    def judge(goal, value, must, aim, higher=True, measured=None, best=None, missing="not measured"):
        ok = (lambda x, lim: x >= lim) if higher else (lambda x, lim: x <= lim)
        sign = ">=" if higher else "<="
        best = value if best is None else best
        return {
            "goal": goal,
            "value": value,
            "measured": measured or (missing if value is None else f"{value:.2f}x"),
            "must": f"{sign} {must}x",
            "met": "not measured" if value is None else ("met" if ok(value, must) else "missed"),
            "aim": f"{sign} {aim}x",
            "aim_reached": "not measured" if best is None else ("reached" if ok(best, aim) else "not yet"),
        }

    goals = [
        judge(
            "PettingZoo parallel env, 3 agents, vs mpe2 simple_spread", rows.get("parallel", {}).get("ours_ratio_median"), 8, 15
        )
    ]
    for n, must, aim in ((1024, 4, 10), (8192, 2.5, 5)):
        row = rows.get(f"vector_{n}", {})
        serial = row.get("ours_ratio_median")
        threaded = {
            k[6:-13]: v for k, v in row.items() if k.startswith("ours_t") and k.endswith("_ratio_median") and "_vs_" not in k
        }
        parts = [f"serial {_fmt(serial, '.2f', 'x')}"] + [f"{t} threads {_fmt(v, '.2f', 'x')}" for t, v in threaded.items()]
        parts += [
            f"{name[6:]} threads: {'not supported' if why.startswith('not supported') else 'error'}"
            for name, why in skipped.get(f"vector_{n}", {}).items()
            if name.startswith("ours_t")
        ]
        candidates = [v for v in (serial, *threaded.values()) if v is not None]
        goals.append(
            judge(
                f"Gymnasium VectorEnv, {n} worlds, vs VMAS simple_spread (CPU)",
                serial,
                must,
                aim,
                measured=None if serial is None else "; ".join(parts),
                best=max(candidates) if candidates else None,
            )
        )
    ring = runs.get("ring", {})
    cost = _cost_ratio(ring, 1000, 30) if "N1000" in ring and "N30" in ring else None
    why = "; ".join(f"N={name[1:]}: {w}" for name, w in skipped.get("ring", {}).items() if name in ("N30", "N1000"))
    goals.append(
        judge(
            "per-agent-step cost, ring N=1000 / N=30",
            cost,
            1.5,
            1.0,
            higher=False,
            missing="not measured" + (f" ({why})" if why else ""),
        )
    )
    return goals


if __name__ == "__main__":
    main()
