"""ESC solve time inside the closed loop, against the same problem as a plain ``casadi.Opti``
model solved cold.

1. Fly the ``paper`` scenario (``r_effect`` 50, seed 0) with the bi-level policy and record every
   ESC problem it solves (estimate, goal trajectory, deadline mask, attacker, radius) with its wall
   time: warm-started SX/Ipopt, horizon ``N = k_esc + 50``.
2. Solve the same recorded problems, in the same process, with a plain ``casadi.Opti`` (MX)
   formulation of Program mpc04, built once, Ipopt defaults, no warm start.

Writes ``results/esc_speed.json``. ``python benchmarks/esc_speed.py [--opti-solves 60]``
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import casadi as ca
import numpy as np

import baselines
from baselines import esc as esc_mod
from uavspoof_env import uav_spoof_v0
from uavspoof_env.core import model

OUT = Path(__file__).parent / "results"


def record(r_effect: float, seed: int):
    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=r_effect)
    pol = baselines.make_policy("bilevel", env)
    problems = []
    original = esc_mod.EscapeController.solve

    def spy(self, x0, goal, mask, x_a, r):
        res = original(self, x0, goal, mask, x_a, r)
        problems.append(
            {
                "x0": np.array(x0),
                "goal": np.array(goal),
                "mask": np.array(mask),
                "x_a": np.array(x_a),
                "r": float(r),
                "N": self.N,
                "time": res.solve_time,
                "success": res.success,
            }
        )
        return res

    esc_mod.EscapeController.solve = spy
    try:
        obs, _ = env.reset(seed=seed)
        pol.reset(seed)
        while env.agents:
            obs, *_ = env.step(pol.act(obs))
    finally:
        esc_mod.EscapeController.solve = original
    return env, problems


def opti_model(A, B, N, v_max, u_max, w: esc_mod.ESCWeights):
    opti = ca.Opti()
    X, U = opti.variable(4, N + 1), opti.variable(2, N)
    x0, G, mask = opti.parameter(4), opti.parameter(4, N + 1), opti.parameter(N + 1)
    xa, r = opti.parameter(2), opti.parameter()
    Q = ca.diag(ca.vertcat(w.q_r, w.q_r, w.q_v, w.q_v))
    J = 0
    for i in range(N):
        e = X[:, i + 1] - G[:, i + 1]
        D = ca.sqrt(ca.sumsqr(X[:2, i + 1] - xa) + 1e-6)
        J += ca.bilin(Q, e, e) + w.r_u * ca.sumsqr(U[:, i]) + mask[i + 1] * esc_mod.repulsive_potential(D, r, w.beta)
        opti.subject_to(X[:, i + 1] == ca.DM(A) @ X[:, i] + ca.DM(B) @ U[:, i])
        opti.subject_to(ca.sumsqr(X[2:, i + 1]) <= v_max**2)
        opti.subject_to(ca.sumsqr(U[:, i]) <= u_max**2)
    opti.subject_to(X[:, 0] == x0)
    opti.minimize(J * w.obj_scale)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    return opti, (x0, G, mask, xa, r)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--opti-solves", type=int, default=60, help="recorded problems replayed cold through Opti")
    ap.add_argument("--r-effect", type=float, default=50.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    env, problems = record(args.r_effect, args.seed)
    N = problems[0]["N"]
    warm = np.array([p["time"] for p in problems]) * 1e3
    m = model.system_matrices(env.config.dt)
    opti, (x0, G, mask, xa, r) = opti_model(m["A"], m["B"], N, env.config.v_max, env.config.u_max, esc_mod.ESCWeights())
    idx = np.linspace(0, len(problems) - 1, min(args.opti_solves, len(problems))).astype(int)
    cold, cold_ok = [], 0
    for i in idx:
        p = problems[i]
        opti.set_value(x0, p["x0"])
        opti.set_value(G, p["goal"])
        opti.set_value(mask, p["mask"])
        opti.set_value(xa, p["x_a"])
        opti.set_value(r, p["r"] + esc_mod.ESCWeights().margin)
        t0 = time.perf_counter()
        try:
            opti.solve()
            cold_ok += 1
        except RuntimeError:
            pass
        cold.append((time.perf_counter() - t0) * 1e3)
    cold = np.array(cold)
    warm_same = warm[idx]
    res = {
        "horizon_N": N,
        "closed_loop_solves": len(problems),
        "closed_loop_failures": int(sum(not p["success"] for p in problems)),
        "warm_ms": {"median": float(np.median(warm)), "p95": float(np.percentile(warm, 95)), "max": float(warm.max())},
        "warm_ms_excluding_first_cold_solve": {"median": float(np.median(warm[1:])), "p95": float(np.percentile(warm[1:], 95))},
        "opti_cold_ms": {
            "median": float(np.median(cold)),
            "p95": float(np.percentile(cold, 95)),
            "max": float(cold.max()),
            "solves": len(cold),
            "successes": cold_ok,
        },
        "speedup_median_same_problems": float(np.median(cold) / np.median(warm_same)),
        "speedup_median_of_ratios": float(np.median(cold / warm_same)),
        "scenario": f"paper, r_effect={args.r_effect}, seed={args.seed}",
    }
    OUT.mkdir(exist_ok=True)
    (OUT / "esc_speed.json").write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
