"""Run one episode of a policy and measure it, and the process pool that runs many (shared by
``reproduce`` and ``evaluate``)."""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

import numpy as np

TRACE_KEYS = ("x", "x_hat", "x_hat_gps", "S", "alarm", "in_zone", "s", "d", "gps_trusted", "k_a", "k_esc")


def run_episode(env, policy, seed: int, trace: bool = False) -> dict:
    """Fly one episode; return the metrics (and, with ``trace``, per-step arrays per agent)."""
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    agents = list(env.possible_agents)
    n = len(agents)
    rec: dict[str, list] = {k: [] for k in TRACE_KEYS}
    rec["d_hat"] = []
    cost_zone = np.zeros(n)
    cost_est = np.zeros(n)
    effort = np.zeros(n)
    steps = 0
    t0 = time.perf_counter()
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step(policy.act(obs))
        steps += 1
        for i, a in enumerate(agents):
            cost_zone[i] += infos[a]["cost_zone"]
            cost_est[i] += infos[a]["cost_estimation"]
            u = infos[a]["u"]
            effort[i] += (u[0] * u[0] + u[1] * u[1]) * env.config.dt
        for k in TRACE_KEYS:
            rec[k].append([infos[a][k] for a in agents])
        rec["d_hat"].append(env.world.d_hat[0].copy())  # (N, 2)
    wall = time.perf_counter() - t0
    arr = {k: np.asarray(v) for k, v in rec.items()}
    arrival = np.array([infos[a]["arrival_step"] for a in agents])
    out = _record(
        seed, steps, arrival, cost_zone, cost_est, effort, wall, arr, env.config.dt, getattr(policy, "estimate", "x_hat")
    )
    out["policy_stats"] = policy.stats()
    if trace:
        out["trace"] = arr
    return out


def _record(seed, steps, arrival, cost_zone, cost_est, effort, wall, trace, dt, estimate) -> dict:
    """One episode's metrics from its per-step trace (``trace[key]`` shaped ``(steps, N, ...)``)."""
    all_arrived = bool((arrival >= 0).all())
    return {
        "seed": seed,
        "steps": steps,
        "terminated": all_arrived,
        "arrival_step": arrival.tolist(),
        "arrival_spread_s": float((arrival.max() - arrival.min()) * dt) if all_arrived else None,
        "mission_time_s": float(arrival.max() * dt) if all_arrived else None,
        "cost_zone_steps": cost_zone.tolist(),
        "cost_estimation_steps": cost_est.tolist(),
        "control_effort": effort.tolist(),
        "wall_s": wall,
        "attacked": [attack_metrics(trace, i, estimate) for i in range(len(arrival)) if trace["in_zone"][:, i].any()],
    }


def attack_metrics(tr: dict, i: int, estimate: str = "x_hat") -> dict:
    """Per attacked UAV: detection, escape time, exit, deadline, re-entry, and the true error of
    the estimate the policy flies on (``x_hat``, or ``x_hat_gps`` for a GPS-trusting policy).

    Step ``k`` of the episode is row ``k - 1`` of the trace.
    """
    inside = tr["in_zone"][:, i]
    alarm = tr["alarm"][:, i]
    enter = int(np.argmax(inside))
    detected = np.flatnonzero(alarm[enter:] & inside[enter:])
    row = int(enter + detected[0]) if detected.size else -1
    k_a = int(tr["k_a"][row, i]) if row >= 0 else -1
    k_esc = int(tr["k_esc"][row, i]) if row >= 0 else -1
    after = np.flatnonzero(~inside[enter:])
    exit_row = int(enter + after[0]) if after.size else -1
    err = np.linalg.norm(tr["x"][:, i, :2] - tr[estimate][:, i, :2], axis=1)
    denied = ~tr["gps_trusted"][:, i]
    return {
        "agent": f"uav_{i}",
        "estimate": estimate,
        "enter_step": enter + 1,
        "k_a": k_a,
        "k_esc": k_esc,
        "deadline_step": k_a + k_esc if k_a >= 0 else -1,
        "exit_step": exit_row + 1 if exit_row >= 0 else -1,
        "escaped_in_time": bool(k_a >= 0 and exit_row >= 0 and exit_row + 1 <= k_a + k_esc),
        "reentered": bool(exit_row >= 0 and inside[exit_row:].any()),
        "max_error_gps_denied_m": float(err[denied].max()) if denied.any() else 0.0,
        "max_error_in_zone_m": float(err[inside].max()),
    }


@contextmanager
def worker_pool(workers: int):
    """A process pool whose workers die with this process. Leaving the block normally waits for
    the pool; leaving it by an exception (Ctrl-C, SIGTERM turned into ``KeyboardInterrupt`` by the
    command line) cancels what is queued and stops the workers at once, mid-episode."""
    pool = ProcessPoolExecutor(max_workers=max(1, workers), initializer=_die_with_parent)
    try:
        yield pool
    except BaseException:
        procs = list((pool._processes or {}).values())  # no public API before Python 3.14 (terminate_workers)
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            p.terminate()
        for p in procs:
            p.join()
        raise
    pool.shutdown()


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _die_with_parent() -> None:
    """Pool worker start-up. Ctrl-C is the parent's to handle (it stops the workers), and SIGTERM
    ends the worker (a handler inherited from the parent would turn it into an exception the pool
    reports and carries on after). If the parent dies without stopping them (SIGKILL), the workers
    go too: on Linux the kernel sends them SIGKILL (even in the middle of a solver call);
    elsewhere, and if the parent died before that was set, a thread waiting on the parent's
    sentinel exits the process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    parent = multiprocessing.parent_process()
    if parent is not None:

        def die_with_parent(parent: multiprocessing.process.BaseProcess = parent) -> None:
            parent.join()
            os._exit(1)

        threading.Thread(target=die_with_parent, name="die-with-parent", daemon=True).start()
