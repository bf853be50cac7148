"""ESC solve time per solver and formulation, on the same recorded closed-loop problems.

1. Fly the ``paper`` scenario (``r_effect`` 50, seed 0) with the bi-level policy and record every
   ESC problem it solves (estimate, goal trajectory, deadline mask, attacker, radius), in order.
2. Replay them, in one process, through every configuration below, in alternating order (forward
   on even problems, backward on odd ones), twice: **cold** (every problem from the coasting guess,
   as the first solve of an escape) and **warm** (the sequence, each solve warm-started from the
   configuration's own previous plan; the first solve of each escape is cold and left out).
3. Fly the episode itself with the default ESC and with the reference (closed loop).
4. Time every ``act()`` of ``bilevel`` over that episode in a fresh process, the first detection
   included (what a user's first mission meets): with the escape program built when the policy is
   made (the default), and built at the first escape instead (the program cache emptied after
   construction). The control period is ``dt`` = 100 ms; the aim is every ``act()`` within 50 ms.

Configurations: the earlier controller (``uavspoof_env/baselines/esc.py`` at commit 16883fa, read from
git: Ipopt on Program III.1 at every step, a hard speed bound; it times the solver call only);
Ipopt on the same program in the current code (``stages = N``, the reference: same options, a
speed bound that equals ``v_max`` unless the estimate is faster); FATROP on it; and both on ``M``
move-blocked stages (default 40). Reports median / p95 / max wall time of
``EscapeController.solve`` (everything it does per step), iterations, and the difference of the
first control from the reference's and from Ipopt's on the same stages.

Writes ``results/esc_speed.json`` and ``results/esc_speed.md``.
``python benchmarks/esc_speed.py [--r-effect 50] [--seed 0] [--stages 20 40 80]``
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
from _results import section, table

from uavspoof_env import baselines, uav_spoof_v0
from uavspoof_env.baselines import esc as esc_mod
from uavspoof_env.baselines.esc import EscapeController
from uavspoof_env.core import model
from uavspoof_env.harness.rollout import run_episode

OUT = Path(__file__).parent / "results"
REFERENCE = "ipopt, every step"
BEFORE = "earlier controller: ipopt, every step"
BEFORE_COMMIT = "16883fa"


@functools.cache
def controller_before():
    """``EscapeController`` as it was at ``BEFORE_COMMIT``, from git; None where git has no history."""
    try:
        src = subprocess.run(
            ["git", "show", f"{BEFORE_COMMIT}:baselines/esc.py"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    mod = sys.modules.setdefault("esc_before", types.ModuleType("esc_before"))  # dataclasses look it up
    exec(compile(src, "esc_before.py", "exec"), mod.__dict__)
    return mod.EscapeController


def record(r_effect: float, seed: int) -> tuple[object, list[dict]]:
    """The ESC problems of one closed-loop episode, in order; ``start`` marks an escape's first."""
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=r_effect)
    pol = baselines.make_policy("bilevel", env)
    problems: list[dict] = []
    original = esc_mod.EscapeController.solve

    def spy(self, x0, goal, mask, x_a, r):
        start = self._prev is None
        res = original(self, x0, goal, mask, x_a, r)
        problems.append(
            {
                "x0": np.array(x0),
                "goal": np.array(goal),
                "mask": np.array(mask),
                "x_a": np.array(x_a),
                "r": float(r),
                "start": start,
            }
        )
        return res

    esc_mod.EscapeController.solve = spy
    try:
        run_episode(env, pol, seed=seed)
    finally:
        esc_mod.EscapeController.solve = original
    return env, problems


def summary(ms: np.ndarray) -> dict:
    return {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "max": float(ms.max())}


def replay(configs: dict[str, dict], problems: list[dict], A, B, N, v_max, u_max) -> dict:
    def make(kw):
        if kw.get("before"):
            return controller_before()(A, B, N, v_max, u_max)
        return EscapeController(A, B, N, v_max, u_max, **kw)

    ctrl = {k: (make(kw), make(kw)) for k, kw in configs.items()}
    names = list(configs)
    rec = {
        k: {"cold_ms": [], "cold_it": [], "warm_ms": [], "warm_it": [], "u_cold": [], "u_warm": [], "fail": 0, "fallback": 0}
        for k in names
    }
    for i, p in enumerate(problems):
        args = (p["x0"], p["goal"], p["mask"], p["x_a"], p["r"])
        for k in names if i % 2 == 0 else names[::-1]:
            cold, warm = ctrl[k]
            cold.reset()
            res = cold.solve(*args)
            rec[k]["cold_ms"].append(res.solve_time * 1e3)
            rec[k]["cold_it"].append(res.iterations)
            rec[k]["u_cold"].append(res.u)
            rec[k]["fail"] += not res.success
            rec[k]["fallback"] += getattr(res, "fallback", False)
            if p["start"]:
                warm.reset()
            res = warm.solve(*args)
            rec[k]["fail"] += not res.success
            rec[k]["fallback"] += getattr(res, "fallback", False)
            rec[k]["u_warm"].append(res.u)
            if not p["start"]:
                rec[k]["warm_ms"].append(res.solve_time * 1e3)
                rec[k]["warm_it"].append(res.iterations)
    out = {}
    u_warm = {k: np.array(rec[k]["u_warm"]) for k in names}
    same = {kw["stages"]: k for k, kw in configs.items() if kw.get("solver") == "ipopt"}  # Ipopt per program
    for k in names:
        r = rec[k]
        du = np.linalg.norm(u_warm[k] - u_warm[REFERENCE], axis=1)
        twin = same.get(configs[k].get("stages"))
        du_same = np.linalg.norm(u_warm[k] - u_warm[twin], axis=1) if twin and twin != k else None
        out[k] = {
            "settings": configs[k],
            "cold_ms": summary(np.array(r["cold_ms"])),
            "warm_ms": summary(np.array(r["warm_ms"])),
            "iterations_cold_median": float(np.median(r["cold_it"])),
            "iterations_warm_median": float(np.median(r["warm_it"])),
            "failures": r["fail"],
            "ipopt_finished": r["fallback"],
            "du_vs_reference_m_s2": {"median": float(np.median(du)), "max": float(du.max())},
            "du_vs_ipopt_same_program_m_s2": None
            if du_same is None
            else {"median": float(np.median(du_same)), "max": float(du_same.max())},
        }
    return out


def closed_loop(r_effect: float, seed: int, configs: dict[str, dict]) -> dict:
    out = {}
    for k, kw in configs.items():
        env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=r_effect)
        pol = baselines.make_policy("bilevel", env, **kw)
        res = run_episode(env, pol, seed=seed)
        st, att = res["policy_stats"], res["attacked"][0]
        out[k] = {
            "settings": kw,
            "solves": st["esc_solves"],
            "failures": st["esc_failures"],
            "ipopt_finished": st["esc_fallbacks"],
            "first_ms": st["esc_solve_ms"][0],
            "ms": summary(np.array(st["esc_solve_ms"])),
            "episode_wall_s": res["wall_s"],
            "escaped_in_time": att["escaped_in_time"],
            "reentered": att["reentered"],
            "exit_step": att["exit_step"],
            "deadline_step": att["deadline_step"],
        }
    return out


def fresh_act(r_effect: float, seed: int, build: str) -> dict:
    """``act()`` times of one closed-loop episode in a new Python process (``build``: ``"at
    construction"`` or ``"at the first escape"``)."""
    code = (
        "import json, sys; sys.path.insert(0, {root!r}); import esc_speed as m; "
        "print(json.dumps(m._fresh_act_here({r!r}, {s!r}, {b!r})))"
    ).format(root=str(Path(__file__).parent), r=r_effect, s=seed, b=build)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _fresh_act_here(r_effect: float, seed: int, build: str) -> dict:
    t0 = time.perf_counter()
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=r_effect)
    obs, _ = env.reset(seed=seed)
    t1 = time.perf_counter()
    pol = baselines.make_policy("bilevel", env)
    pol.reset(seed)
    made_ms = (time.perf_counter() - t1) * 1e3
    if build == "at the first escape":
        esc_mod._PROGRAMS.clear()
        pol._esc.clear()
    times, first_escape = [], None
    while env.agents:
        solves = pol.solves
        t = time.perf_counter()
        a = pol.act(obs)
        times.append((time.perf_counter() - t) * 1e3)
        if first_escape is None and pol.solves > solves:
            first_escape = len(times) - 1
        obs, *_ = env.step(a)
    ms = np.array(times)
    return {
        "build": build,
        "startup_s": t1 - t0,
        "policy_made_ms": made_ms,
        "first_act_ms": float(ms[0]),
        "first_escape_step": first_escape,
        "first_escape_act_ms": None if first_escape is None else float(ms[first_escape]),
        "act_ms": summary(ms),
        "acts_over_50_ms": int((ms > 50).sum()),
        "acts": int(ms.size),
        "control_period_ms": env.config.dt * 1e3,
    }


def render(res: dict) -> str:
    """``esc_speed.md`` from ``esc_speed.json``: the replayed problems, the closed loop, and every
    ``act()`` in a fresh process (older result files lack it)."""
    f = lambda s: f"{s['median']:.2f} / {s['p95']:.2f} / {s['max']:.2f}"  # noqa: E731
    g = lambda d: "-" if d is None else f"{d['median']:.1e} / {d['max']:.1e}"  # noqa: E731
    ref = res["replay"][REFERENCE]["warm_ms"]["median"]
    replay = table(
        ["solver, stages", "cold median / p95 / max (ms)", "warm median / p95 / max (ms)", "iterations cold / warm",
         "warm median vs reference", "failed / finished by Ipopt", "first control vs reference, median / max (m/s²)",
         "vs Ipopt on the same stages (m/s²)"],
        [[k, f(r["cold_ms"]), f(r["warm_ms"]), f"{r['iterations_cold_median']:.0f} / {r['iterations_warm_median']:.0f}",
          f"{ref / r['warm_ms']['median']:.1f}x", f"{r['failures']} / {r['ipopt_finished']}", g(r["du_vs_reference_m_s2"]),
          g(r["du_vs_ipopt_same_program_m_s2"])]
         for k, r in res["replay"].items()],
    )  # fmt: skip
    loop = table(
        ["solver, stages", "solves", "first (cold) solve (ms)", "all solves median / p95 / max (ms)",
         "failed / finished by Ipopt", "exit / deadline step", "in time, no re-entry"],
        [[k, r["solves"], f"{r['first_ms']:.2f}", f(r["ms"]), f"{r['failures']} / {r['ipopt_finished']}",
          f"{r['exit_step']} / {r['deadline_step']}", "yes" if r["escaped_in_time"] and not r["reentered"] else "no"]
         for k, r in res["closed_loop"].items()],
    )  # fmt: skip
    blocks = [replay, f"The closed loop, the episode flown by each ({res['scenario']}):", loop]
    runs = res.get("fresh_act")
    if runs:
        blocks += [
            "Every `act()` of `bilevel` over the same episode in a fresh Python process, the first detection included "
            f"(control period {runs[0]['control_period_ms']:.0f} ms; aim: every `act()` within 50 ms): with the escape "
            "program built when the policy is made (the default), and built at the first escape instead:",
            table(
                ["escape program built", "making the policy (ms)", "first act (ms)", "act at the first detection (ms)",
                 "all acts median / p95 / max (ms)", "acts over 50 ms"],
                [[r["build"], f"{r['policy_made_ms']:.0f}", f"{r['first_act_ms']:.2f}",
                  f"{r['first_escape_act_ms']:.2f} (step {r['first_escape_step']})", f(r["act_ms"]),
                  f"{r['acts_over_50_ms']} of {r['acts']}"]
                 for r in runs],
            ),
        ]  # fmt: skip
    escapes = res.get("escapes", 1)
    return section(
        "esc_speed",
        f"The {res['problems']} problems (in {escapes} escape{'s' if escapes > 1 else ''}) that `bilevel` solves in "
        f"closed loop ({res['scenario']}, horizon `N = k_esc + 50 = {res['horizon_N']}`), one process, alternating "
        "order. Times are whole `EscapeController.solve` calls. Cold: every problem from the coasting guess; warm: the "
        "sequence, each solve from the previous plan (the first of each escape left out). Reference: Ipopt on Program "
        f"III.1 at every step; the earlier controller is the controller at commit {BEFORE_COMMIT} (it times its solver "
        "call only).",
        res["command"],
        res.get("machine"),
        *blocks,
        wall_s=res.get("wall_s"),
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--r-effect", type=float, default=50.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stages", type=int, nargs="+", default=[20, 40, 80], help="blocked horizons to time (FATROP)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    env, problems = record(args.r_effect, args.seed)
    c = env.config
    N = problems[0]["goal"].shape[1] - 1
    m = model.system_matrices(c.dt)
    configs = {
        **({BEFORE: {"before": True}} if controller_before() else {}),
        REFERENCE: {"solver": "ipopt", "stages": N},
        "fatrop, every step": {"solver": "fatrop", "stages": N},
        "ipopt, 40 stages": {"solver": "ipopt", "stages": 40},
    }
    for M in args.stages:
        configs[f"fatrop, {M} stages" + (" (default)" if M == 40 else "")] = {"solver": "fatrop", "stages": M}
    res = {
        "scenario": f"paper, r_effect={args.r_effect:g}, seed={args.seed}",
        "horizon_N": N,
        "problems": len(problems),
        "escapes": int(sum(p["start"] for p in problems)),
        "replay": replay(configs, problems, m["A"], m["B"], N, c.v_max, c.u_max),
        "closed_loop": closed_loop(
            args.r_effect, args.seed, {"fatrop, 40 stages (default)": {}, REFERENCE: {"solver": "ipopt", "stages": N}}
        ),
        "fresh_act": [fresh_act(args.r_effect, args.seed, b) for b in ("at construction", "at the first escape")],
        "command": "python benchmarks/esc_speed.py "
        + " ".join(
            f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}" for k, v in vars(args).items()
        ),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "wall_s": None,
    }
    res["wall_s"] = time.perf_counter() - t0
    OUT.mkdir(exist_ok=True)
    text = json.dumps(res, indent=2)
    (OUT / "esc_speed.json").write_text(text)
    md = render(json.loads(text))  # from the file's text, as a re-render reads it
    (OUT / "esc_speed.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
