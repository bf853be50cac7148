r"""Detection benchmark of the on-board monitor: the chi-square CUSUM of Eq. (9)-(12) measured as
detection papers measure a monitor, on the ``paper`` mission flown by ``pd_only`` (which never
reacts, so the flight, and the statistic, do not depend on the alarm).

What it measures, and why each is measured this way:

1. **False alarms** in attack-free flight (bias 0 and the spoofer moved far away, so nothing of
   the monitor ever sees a zone): alarm steps and alarm onsets per UAV-step and per UAV-hour, with
   a Wilson interval (steps taken as independent) and a bootstrap over episodes (which keeps the
   CUSUM's memory within an episode). The attacker's location is revealed only by a detection
   inside the zone, so only a false alarm inside the zone makes the bi-level baseline leave its
   path; the false alarms are counted inside and outside the mission's true zone.
2. **Detection delay**: from a UAV's first step inside the zone to its first alarm inside the zone,
   for each bias magnitude and ramp time, and the share of zone passes never detected.
3. **ROC**: the CUSUM state :math:`S_k` (Eq. (11)) recorded with the in-loop alarm switched off
   (``alpha`` so small that :math:`S_k` never reaches the threshold), so the estimator fuses GPS
   throughout, exactly as a monitor with any threshold :math:`h` does until its first alarm. An
   offline threshold (alarm when :math:`S_k > h`) is therefore exact up to its first alarm. The
   false-alarm axis is the per-step rate :math:`P(S_k > h)` over attack-free steps; the detection
   axis the share of zone passes with :math:`S_k > h` at some step inside the zone within a window
   after entry. The plain chi-square test on the same statistic,
   :math:`\hat d_k^\top (P_k^d)^{-1} \hat d_k > \chi^2_2(\alpha)` (Eq. (10)), is swept the same
   way and both are compared at an equal measured false-alarm rate.
4. **Calibration**: without attack the per-step statistic is :math:`\chi^2_2` only if
   :math:`P_k^d` is the innovation's true covariance, so its measured exceedance of
   :math:`\chi^2_2(\alpha)` is compared with :math:`\alpha`, and that of the CUSUM with the
   closed-form stationary law of :math:`S_k` under i.i.d. :math:`\chi^2_2` statistics
   (:func:`cusum_exceedance`).

Every seed of a case flies at once in one batched world (:class:`uavspoof_env.world.World`, a
generator per world), the cases in ``--workers`` processes.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

BIASES = (2.0, 5.0, 10.0, 20.0)  # m, along the paper's bias direction (1, 1) / sqrt(2)
RAMPS = (0.0, 10.0, 30.0)  # s: 0 the paper's constant bias, otherwise a linear ramp to the full bias
CALIBRATION_ALPHAS = (0.1, 0.05, 0.01, 0.001)
SILENT_ALPHA = 1e-300  # in-loop threshold chi2_2(alpha) / (1 - delta) = 1625, which S_k never reaches here
FAR_AWAY = (1e6, 1e6)  # m: the spoofer of the attack-free runs, 1000 km off
WINDOW_S = 5.0  # s after zone entry within which an ROC detection counts
SEEDS = 500  # a case; every seed of a case flies at once
SCENARIO, POLICY = "paper", "pd_only"
CONFIDENCE = 0.95


# --- the offline detector ------------------------------------------------------------------------


def per_step_statistic(S: np.ndarray, delta: float) -> np.ndarray:
    """The chi-square statistic of Eq. (10) recovered from the CUSUM states of Eq. (11):
    ``statistic_k = S_k - delta S_{k-1}`` with ``S_0 = 0`` (time on axis 0), so recording ``S_k``
    alone gives both detectors on the same data."""
    S = np.asarray(S, dtype=float)
    out = S.copy()
    out[1:] -= delta * S[:-1]
    return out


def cusum(statistic: np.ndarray, delta: float) -> np.ndarray:
    """``S_k = delta S_{k-1} + statistic_k``, ``S_0 = 0`` (Eq. (11)), along axis 0."""
    statistic = np.asarray(statistic, dtype=float)
    S = np.empty_like(statistic)
    prev = np.zeros(statistic.shape[1:])
    for k in range(len(statistic)):
        prev = delta * prev + statistic[k]
        S[k] = prev
    return S


def detection_delays(alarm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Steps from each pass's first step inside the zone to its first alarm inside the zone, at or
    after entry; -1 for a pass never alarmed inside. ``alarm`` and ``inside`` are ``(T, P)``: time
    by pass, every pass inside at least once."""
    alarm, inside = np.asarray(alarm, dtype=bool), np.asarray(inside, dtype=bool)
    if alarm.shape != inside.shape or alarm.ndim != 2:
        raise ValueError(f"alarm and inside: expected two (T, P) arrays of one shape, got {alarm.shape} and {inside.shape}")
    if not inside.any(axis=0).all():
        raise ValueError("inside: every pass (column) must be inside the zone at least once")
    enter = np.argmax(inside, axis=0)
    hit = alarm & inside & (np.arange(len(alarm))[:, None] >= enter)
    return np.where(hit.any(axis=0), np.argmax(hit, axis=0) - enter, -1)


def window_max(score: np.ndarray, inside: np.ndarray, window: int) -> np.ndarray:
    """Per pass, the largest ``score`` at a step inside the zone within ``window`` steps of entry
    (entry included): the pass is detected within the window at threshold ``h`` exactly when this
    exceeds ``h``. ``(T, P)`` arrays as :func:`detection_delays`."""
    score, inside = np.asarray(score, dtype=float), np.asarray(inside, dtype=bool)
    if not inside.any(axis=0).all():
        raise ValueError("inside: every pass (column) must be inside the zone at least once")
    t = np.arange(len(score))[:, None]
    enter = np.argmax(inside, axis=0)
    keep = inside & (t >= enter) & (t < enter + window)
    return np.where(keep, score, -np.inf).max(axis=0)


def roc_curve(negatives: np.ndarray, positives: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exact ROC of "alarm when score > h" over every distinct score: ``(fpr, tpr, h)`` from
    ``(0, 0)`` at ``h = +inf`` to ``(1, 1)`` at ``h = -inf``, false-alarm rate rising."""
    neg, pos = np.sort(np.ravel(negatives)), np.sort(np.ravel(positives))
    if neg.size == 0 or pos.size == 0:
        raise ValueError("negatives and positives: need at least one score each")
    h = np.unique(np.concatenate([neg, pos]))[::-1]
    fpr = (neg.size - np.searchsorted(neg, h, side="right")) / neg.size
    tpr = (pos.size - np.searchsorted(pos, h, side="right")) / pos.size
    return np.r_[0.0, fpr, 1.0], np.r_[0.0, tpr, 1.0], np.r_[np.inf, h, -np.inf]


def auc(fpr: np.ndarray, tpr: np.ndarray) -> float:
    """Area under the ROC by the trapezoid rule (1 for a perfect detector, 0.5 for chance)."""
    from scipy.integrate import trapezoid

    return float(trapezoid(tpr, fpr))


def rate_matched_threshold(negatives: np.ndarray, rate: float) -> float:
    """The threshold ``h`` at which ``mean(negatives > h)`` is the largest rate not above ``rate``
    (one of the negatives, so that a second detector can be set to the first's false-alarm rate)."""
    neg = np.sort(np.ravel(negatives))
    m = int(math.floor(rate * neg.size + 1e-9))  # exceedances allowed
    return -math.inf if m >= neg.size else float(neg[neg.size - 1 - m])


def cusum_exceedance(h: float, delta: float, terms: int = 40) -> float:
    r"""``P(S > h)`` for the stationary CUSUM ``S = sum_i delta^i X_i`` of i.i.d. ``X_i ~ chi^2_2``
    (exponential, mean 2): a sum of independent exponentials of rates ``lambda_i = 1 / (2
    delta^i)``, so ``P(S > h) = sum_i c_i exp(-lambda_i h)`` with ``c_i = prod_{j != i} 1 / (1 -
    delta^(j - i))``. At the threshold of Eq. (12) the leading term is ``alpha^(1 / (1 - delta)) /
    prod_{j >= 1} (1 - delta^j)``: below ``alpha``, the price of the CUSUM's memory."""
    if h <= 0:
        return 1.0
    total = 0.0
    for i in range(terms):
        c = 1.0
        for j in range(terms):
            if j != i:
                c /= 1.0 - delta ** (j - i)
        total += c * math.exp(-h / (2.0 * delta**i))
    return float(min(1.0, max(0.0, total)))


def wilson(k: int, n: int, level: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n``."""
    from scipy.stats import binomtest

    if n == 0:
        return (math.nan, math.nan)
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return float(ci.low), float(ci.high)


def bootstrap_ratio(counts: np.ndarray, steps: np.ndarray, seed: int = 0, level: float = CONFIDENCE) -> tuple[float, float]:
    """Percentile bootstrap interval of ``sum(counts) / sum(steps)`` resampling episodes (pairs),
    which keeps the correlation of the steps within an episode that the Wilson interval ignores."""
    from scipy.stats import bootstrap

    counts, steps = np.asarray(counts, dtype=float), np.asarray(steps, dtype=float)
    if counts.size < 2 or counts.sum() == 0:  # nothing to resample: the Wilson interval
        return wilson(int(counts.sum()), int(steps.sum()), level)

    def ratio(c, s, axis=-1):
        return c.sum(axis=axis) / s.sum(axis=axis)

    res = bootstrap(
        (counts, steps),
        ratio,
        paired=True,
        vectorized=True,
        confidence_level=level,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def delay_summary(delays: np.ndarray, dt: float) -> dict:
    """Passes, the share never detected inside the zone, and the median and quartiles (s) of the
    detected passes' delays."""
    delays = np.asarray(delays)
    det = delays[delays >= 0] * dt
    n = int(delays.size)
    q = np.quantile(det, [0.25, 0.5, 0.75]) if det.size else [None] * 3
    return {
        "passes": n,
        "detected": int(det.size),
        "never_detected_share": (n - int(det.size)) / n if n else None,
        "q1_s": _num(q[0]),
        "median_s": _num(q[1]),
        "q3_s": _num(q[2]),
        "max_s": float(det.max()) if det.size else None,
    }


def _num(v) -> float | None:
    return None if v is None else float(v)


# --- flying --------------------------------------------------------------------------------------


def cases(biases=BIASES, ramps=RAMPS) -> list[dict]:
    """Every flight: attack-free, then each bias and ramp, each with the live monitor (the default
    ``alpha``: its alarms drop GPS) and recorded (the alarm switched off)."""
    out = []
    for monitor in ("live", "recorded"):
        out.append({"name": f"attack-free/{monitor}", "monitor": monitor, "bias_m": 0.0, "ramp_s": 0.0})
        for b in biases:
            for r in ramps:
                out.append({"name": f"bias {b:g} m, ramp {r:g} s/{monitor}", "monitor": monitor, "bias_m": b, "ramp_s": r})
    return out


def overrides(case: dict, max_steps: int | None = None) -> dict:
    """The case's settings on top of the ``paper`` mission."""
    o: dict[str, Any] = {}
    if case["bias_m"] == 0.0:
        o.update(bias=(0.0, 0.0), attacker=FAR_AWAY)
    else:
        b = case["bias_m"] / math.sqrt(2.0)
        o.update(bias=(b, b), bias_ramp_time=case["ramp_s"])
    if case["monitor"] == "recorded":
        o["alpha"] = SILENT_ALPHA
    if max_steps is not None:
        o["max_steps"] = max_steps
    return o


def fly_case(task: dict) -> dict:
    """Fly all seeds of one case with ``pd_only`` in one batched world and return, per UAV
    (column ``e * N + i``; under attack only the UAVs that entered the zone), the CUSUM state,
    alarm and zone flag per step ``(T, columns)``, the steps each episode lasted, and where the
    attack-free alarms began."""
    import baselines
    from uavspoof_env import make_scenario, uav_spoof_v0
    from uavspoof_env.world import World

    case, seeds = task["case"], task["seeds"]
    env = uav_spoof_v0.parallel_env(scenario=SCENARIO, **overrides(case, task.get("max_steps")))
    policy = baselines.make_policy(POLICY, env)
    c = env.config
    zone = make_scenario(SCENARIO)  # the mission's true geometry, for the attack-free runs
    E, N = len(seeds), c.num_agents
    world = World(c, num_envs=E)
    world.seed(list(seeds))
    world.reset()
    policy.reset(None)
    S, alarm, inside, pos = [], [], [], []
    steps = np.zeros(E, dtype=np.int64)
    active = np.ones(E, dtype=bool)
    t0 = time.perf_counter()
    while active.any():
        obs = world.observations().reshape(E * N, -1).astype(float)
        out = world.step(policy.act_array(obs).astype(np.float32).reshape(E, N, -1))
        steps[active] += 1
        S.append(world.S.copy())
        alarm.append(world.alarm.copy())
        if case["bias_m"] == 0.0:
            r = world.r.copy()
            pos.append(r.astype(np.float32))
            inside.append(np.hypot(r[..., 0] - zone.attacker[0], r[..., 1] - zone.attacker[1]) < zone.r_effect)
        else:
            inside.append(world.in_zone.copy())
        active &= ~(out["terminated"] | out["truncated"])
    wall = time.perf_counter() - t0
    T = len(S)
    valid = np.repeat((np.arange(T)[:, None] < steps[None, :]), N, axis=1)  # (T, E * N)
    res = {
        "case": case,
        "dt": c.dt,
        "delta": c.delta,
        "threshold": world.threshold,
        "steps": steps,
        "wall_s": wall,
        "S": np.stack(S).reshape(T, E * N),
        "alarm": np.stack(alarm).reshape(T, E * N) & valid,
        "inside": np.stack(inside).reshape(T, E * N) & valid,
        "valid": valid,
    }
    if pos:
        xy = np.stack(pos).reshape(T, E * N, 2)
        onset = res["alarm"] & ~np.vstack([np.zeros((1, E * N), dtype=bool), res["alarm"][:-1]])
        res["onset_xy"] = xy[onset]
        res["onset_inside"] = res["inside"][onset]
        res["control_points"] = np.asarray(zone.control_points)
    else:  # only the UAVs that met the spoofer are measured: keep their columns
        cols = res["inside"].any(axis=0)
        res.update({k: res[k][:, cols] for k in ("S", "alarm", "inside", "valid")})
    return res


def fly(todo: list[dict], seeds: list[int], workers: int, max_steps: int | None) -> dict[str, dict]:
    """Every case, in ``workers`` processes (in this one for ``workers <= 1``)."""
    tasks: list[dict[str, Any]] = [{"case": c, "seeds": seeds, "max_steps": max_steps} for c in todo]
    if workers <= 1:
        return {t["case"]["name"]: fly_case(t) for t in tasks}
    from baselines.rollout import worker_pool

    with worker_pool(min(workers, len(tasks))) as pool:
        return {r["case"]["name"]: r for r in pool.map(fly_case, tasks)}


# --- the measurements ----------------------------------------------------------------------------


def _onsets(alarm: np.ndarray) -> np.ndarray:
    """Steps at which an alarm rises (``(T, P)``)."""
    return alarm & ~np.vstack([np.zeros((1, alarm.shape[1]), dtype=bool), alarm[:-1]])


def _rate(k: int, n: int, per_hour: float) -> dict:
    lo, hi = wilson(k, n)
    return {
        "count": int(k),
        "uav_steps": int(n),
        "per_uav_step": k / n if n else None,
        "wilson": [lo, hi],
        "per_uav_hour": k / n * per_hour if n else None,
        "per_uav_hour_wilson": [lo * per_hour, hi * per_hour],
    }


def false_alarms(live: dict) -> dict:
    """Part 1: alarm steps and onsets of the live monitor in attack-free flight, overall and
    inside vs outside the mission's zone, and the share of zone passes with a false alarm inside."""
    dt, valid, alarm, inside = live["dt"], live["valid"], live["alarm"], live["inside"]
    per_hour = 3600.0 / dt
    onset = _onsets(alarm)
    n_steps, n_in = int(valid.sum()), int(inside.sum())
    E = len(live["steps"])
    per_episode = onset.reshape(len(onset), E, -1).sum(axis=(0, 2))
    steps_episode = valid.reshape(len(valid), E, -1).sum(axis=(0, 2))
    passes = inside.any(axis=0)
    alarmed_pass = (alarm & inside).any(axis=0)[passes]  # an alarm step inside reveals the zone, wherever it began
    boot = bootstrap_ratio(per_episode, steps_episode, seed=1)
    return {
        "episodes": E,
        "uav_hours": n_steps * dt / 3600.0,
        "alarm_steps": _rate(int(alarm.sum()), n_steps, per_hour),
        "onsets": _rate(int(onset.sum()), n_steps, per_hour)
        | {"bootstrap_episodes": list(boot), "per_uav_hour_bootstrap": [boot[0] * per_hour, boot[1] * per_hour]},
        "onsets_inside": _rate(int((onset & inside).sum()), n_in, per_hour),
        "onsets_outside": _rate(int((onset & ~inside & valid).sum()), n_steps - n_in, per_hour),
        "zone_passes": int(passes.sum()),
        "passes_with_false_alarm_inside": int(alarmed_pass.sum()),
        "passes_with_false_alarm_inside_share": float(alarmed_pass.mean()) if passes.any() else None,
        "passes_with_false_alarm_inside_wilson": list(wilson(int(alarmed_pass.sum()), int(passes.sum()))),
        "mean_steps_inside_per_pass": float(inside.sum(axis=0)[passes].mean()) if passes.any() else None,
    }


def _passes(rec: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The columns of the UAVs that entered the zone: ``(S, alarm, inside)``, each ``(T, P)``."""
    cols = rec["inside"].any(axis=0)
    return rec["S"][:, cols], rec["alarm"][:, cols], rec["inside"][:, cols]


def calibration(recorded: dict, live: dict) -> dict:
    """Part 4: the per-step statistic against ``chi^2_2`` and the CUSUM against its closed-form
    stationary law, in the recorded attack-free run (GPS always fused)."""
    from scipy import stats

    from uavspoof_env.core.detector import chi2_value, cusum_threshold

    delta, valid = recorded["delta"], recorded["valid"]
    S = recorded["S"]
    stat = per_step_statistic(S, delta)[valid]
    S_v = S[valid]
    live_alarm = live["alarm"][live["valid"]]
    rows = []
    for a in CALIBRATION_ALPHAS:
        c, h = chi2_value(a, 2), cusum_threshold(a, delta)
        k = int((stat > c).sum())
        kc = int((S_v > h).sum())
        rows.append(
            {
                "alpha": a,
                "chi2_threshold": c,
                "chi2_rate": k / stat.size,
                "chi2_wilson": list(wilson(k, stat.size)),
                "chi2_rate_over_alpha": k / stat.size / a,
                "cusum_threshold": h,
                "cusum_rate": kc / S_v.size,
                "cusum_wilson": list(wilson(kc, S_v.size)),
                "cusum_closed_form": cusum_exceedance(h, delta),
            }
        )
    return {
        "uav_steps": int(stat.size),
        "mean_statistic": float(stat.mean()),
        "mean_statistic_expected": 2.0,
        "var_statistic": float(stat.var()),
        "var_statistic_expected": 4.0,
        "ks_distance": float(stats.kstest(stat[:: max(1, stat.size // 200_000)], stats.chi2(2).cdf).statistic),
        "rows": rows,
        "live_alarm_rate": float(live_alarm.mean()),
        "live_threshold": live["threshold"],
        "live_closed_form": cusum_exceedance(live["threshold"], delta),
    }


def _case_names(biases, ramps) -> list[tuple[float, float, str]]:
    """``(bias, ramp, name)`` of the attack-free reference (bias 0: its passes are those through the
    mission's true zone) and of every attacked case."""
    return [(0.0, 0.0, "attack-free")] + [(b, r, f"bias {b:g} m, ramp {r:g} s") for b in biases for r in ramps]


def delays(runs: dict[str, dict], biases, ramps) -> list[dict]:
    """Part 2: the live monitor's delay per case, the attack-free reference first (how soon a false
    alarm comes inside the zone: the chance level), and whether the recorded statistic's first
    crossing of the same threshold gives the same alarm (the check of the offline method)."""
    out = []
    for b, r, name in _case_names(biases, ramps):
        live, rec = runs[f"{name}/live"], runs[f"{name}/recorded"]
        row: dict[str, Any] = {"bias_m": b, "ramp_s": r}
        _, alarm, inside = _passes(live)
        d = detection_delays(alarm, inside) if inside.shape[1] else np.zeros(0, dtype=int)
        row |= delay_summary(d, live["dt"])
        row["delays_steps"] = d.tolist()
        S_r, _, inside_r = _passes(rec)
        if inside_r.shape == inside.shape and inside.shape[1]:
            row["offline_agrees"] = int((detection_delays(S_r > live["threshold"], inside_r) == d).sum())
        out.append(row)
    return out


def roc(runs: dict[str, dict], biases, ramps, window_s: float, alpha: float) -> dict:
    """Part 3: ROC of the CUSUM and of the plain chi-square test per case, their AUC, and each
    one's detection at the live threshold's false-alarm rate. The attack-free passes are scored as
    well: with a per-step false-alarm axis and a detection window of many steps, chance alone lies
    above the diagonal (its AUC is about ``W / (W + 1)`` for a window of ``W`` steps)."""
    from uavspoof_env.core.detector import chi2_value

    neg_rec = runs["attack-free/recorded"]
    delta, dt = neg_rec["delta"], neg_rec["dt"]
    live_h = runs["attack-free/live"]["threshold"]
    valid = neg_rec["valid"]
    neg = {"cusum": neg_rec["S"][valid], "chi2": per_step_statistic(neg_rec["S"], delta)[valid]}
    window = max(1, int(round(window_s / dt)))
    p0 = float((neg["cusum"] > live_h).mean())
    chi2_h = rate_matched_threshold(neg["chi2"], p0)
    out: dict[str, Any] = {
        "window_s": window * dt,
        "operating_rate": p0,
        "cusum_threshold": live_h,
        "chi2_matched_threshold": chi2_h,
        "chi2_matched_alpha": _chi2_sf(chi2_h),
        "chi2_matched_rate": float((neg["chi2"] > chi2_h).mean()),
        "chi2_nominal_threshold": chi2_value(alpha, 2),
        "curves": [],
    }
    thresholds = {"cusum": live_h, "chi2": chi2_h}
    for b, r, case in _case_names(biases, ramps):
        S, _, inside = _passes(runs[f"{case}/recorded"])
        if not inside.shape[1]:
            continue
        scores = {"cusum": S, "chi2": per_step_statistic(S, delta)}
        for name in ("cusum", "chi2"):
            pos = window_max(scores[name], inside, window)
            fpr, tpr, _ = roc_curve(neg[name], pos)
            keep = _thin(fpr)
            out["curves"].append(
                {
                    "bias_m": b,
                    "ramp_s": r,
                    "detector": name,
                    "passes": int(pos.size),
                    "auc": auc(fpr, tpr),
                    "detected_at_operating_rate": float((pos > thresholds[name]).mean()),
                    "fpr": fpr[keep].tolist(),
                    "tpr": tpr[keep].tolist(),
                }
            )
    return out


def _chi2_sf(x: float) -> float:
    return math.exp(-x / 2.0) if x > 0 else 1.0  # chi^2_2 survival function


def _thin(fpr: np.ndarray, points: int = 400) -> np.ndarray:
    """Indices of at most ~``points`` ROC points, log-spaced in the false-alarm rate, ends kept."""
    grid = np.unique(np.searchsorted(fpr, np.r_[0.0, np.logspace(-7, 0, points)], side="left").clip(0, len(fpr) - 1))
    return np.unique(np.r_[0, grid, len(fpr) - 1])


def equal_false_alarm(runs: dict[str, dict], biases, ramps, thresholds: dict) -> list[dict]:
    """Part 3: the first alarm inside the zone of the CUSUM at the live threshold and of the
    chi-square test at the threshold with the same measured false-alarm rate, on the recorded runs."""
    out = []
    for b, r, case in _case_names(biases, ramps):
        rec = runs[f"{case}/recorded"]
        S, _, inside = _passes(rec)
        if not inside.shape[1]:
            continue
        row: dict[str, Any] = {"bias_m": b, "ramp_s": r}
        for name, score in (("cusum", S), ("chi2", per_step_statistic(S, rec["delta"]))):
            s = delay_summary(detection_delays(score > thresholds[name], inside), rec["dt"])
            row[name] = {k: s[k] for k in ("passes", "never_detected_share", "q1_s", "median_s", "q3_s")}
        out.append(row)
    return out


# --- output --------------------------------------------------------------------------------------


def _f(v, spec: str = ".3g") -> str:
    return "-" if v is None else format(v, spec)


def _pct(v, digits: int = 1) -> str:
    return "-" if v is None else f"{100 * v:.{digits}f} %"


def _label(row: dict) -> str:
    """The bias and ramp cells of a case's row; bias 0 is the attack-free reference."""
    return "0 (no attack) | -" if row["bias_m"] == 0 else f"{row['bias_m']:g} | {row['ramp_s']:g}"


CHANCE = (
    "The no-attack row is the chance level: the same measurement on attack-free passes through the zone, so "
    "it times the first false alarm inside. An attack whose row is no better than it is not detected, whatever "
    "share its alarms reach."
)


def markdown(res: dict) -> str:
    """The tables of ``detection.md`` (no headings: the docs page includes it under its own)."""
    m, fa, cal, rc = res["meta"], res["false_alarms"], res["calibration"], res["roc"]
    L: list[str] = []
    L.append(
        f"Mission `{m['scenario']}`, policy `{m['policy']}`, {m['seeds']} seeds a case, alpha = {m['alpha']:g}, "
        f"delta = {m['delta']:g}, CUSUM threshold chi2_2(alpha) / (1 - delta) = {m['threshold']:.3f}, "
        f"dt = {m['dt']:g} s. Command: `{m['command']}`.\n"
    )
    on = fa["onsets"]
    L.append(
        f"**False alarms in attack-free flight** ({fa['episodes']} episodes, {fa['uav_hours']:.1f} UAV-hours; bias 0, spoofer 1000 km away)\n"
    )
    L.append("| count | events | UAV-steps | per UAV-step | 95 % Wilson | per UAV-hour | 95 % interval per UAV-hour |")
    L.append("|---|---|---|---|---|---|---|")
    for label, r, ci in (
        ("alarm steps", fa["alarm_steps"], fa["alarm_steps"]["per_uav_hour_wilson"]),
        ("alarm onsets", on, on["per_uav_hour_bootstrap"]),
        ("onsets inside the zone", fa["onsets_inside"], fa["onsets_inside"]["per_uav_hour_wilson"]),
        ("onsets outside the zone", fa["onsets_outside"], fa["onsets_outside"]["per_uav_hour_wilson"]),
    ):
        w = r["wilson"]
        L.append(
            f"| {label} | {r['count']} | {r['uav_steps']} | {_f(r['per_uav_step'], '.2e')} | [{_f(w[0], '.2e')}, {_f(w[1], '.2e')}] "
            f"| {_f(r['per_uav_hour'], '.1f')} | [{_f(ci[0], '.1f')}, {_f(ci[1], '.1f')}] |"
        )
    L.append("")
    share, wl = fa["passes_with_false_alarm_inside_share"], fa["passes_with_false_alarm_inside_wilson"]
    L.append(
        f"The interval per UAV-hour is the bootstrap over episodes for the onsets (the CUSUM's memory correlates an "
        f"episode's steps) and the Wilson interval otherwise. Of {fa['zone_passes']} attack-free passes through the "
        f"zone (r_effect {m['r_effect']:g} m around {tuple(m['attacker'])}, true positions; {_f(fa['mean_steps_inside_per_pass'], '.0f')} "
        f"steps inside a pass on average), {fa['passes_with_false_alarm_inside']} ({_pct(share)}, 95 % Wilson "
        f"[{_pct(wl[0])}, {_pct(wl[1])}]) raise a false alarm inside: the ones that would reveal a zone and make the "
        "bi-level baseline escape and route round it. A false alarm outside the zone reveals nothing, so it does not "
        "change the baseline's path (while it is up, GPS is not fused and Eq. (5) counts the UAV as attacked).\n"
    )
    L.append(
        "**Detection delay of the live monitor** (first step inside the zone to the first alarm inside it; quartiles over the detected passes)\n"
    )
    L.append(
        "| bias (m) | ramp (s) | passes | never detected | q1 (s) | median (s) | q3 (s) | max (s) | offline first crossing agrees |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|")
    for r in res["delays"]:
        agree = f"{r['offline_agrees']} / {r['passes']}" if "offline_agrees" in r else "-"
        L.append(
            f"| {_label(r)} | {r['passes']} | {_pct(r['never_detected_share'])} | {_f(r['q1_s'], '.1f')} "
            f"| {_f(r['median_s'], '.1f')} | {_f(r['q3_s'], '.1f')} | {_f(r['max_s'], '.1f')} | {agree} |"
        )
    L.append("")
    L.append(
        CHANCE + " The last column counts the passes whose first alarm inside the zone the recorded statistic "
        "(alarm off, thresholded offline) puts at the same step as the live monitor.\n"
    )
    L.append(
        f"**ROC** (false-alarm rate: per attack-free step; detection: an alarm inside the zone within {rc['window_s']:g} s "
        "of entry; statistic recorded with the in-loop alarm off, so GPS is fused throughout)\n"
    )
    L.append(
        "| bias (m) | ramp (s) | passes | AUC CUSUM | AUC chi-square | detected, CUSUM at its threshold "
        "| detected, chi-square at the same false-alarm rate |"
    )
    L.append("|---|---|---|---|---|---|---|")
    by = {(c["bias_m"], c["ramp_s"], c["detector"]): c for c in rc["curves"]}
    for b, r in sorted({(c["bias_m"], c["ramp_s"]) for c in rc["curves"]}):
        cu, ch = by[(b, r, "cusum")], by[(b, r, "chi2")]
        L.append(
            f"| {_label(cu)} | {cu['passes']} | {cu['auc']:.4f} | {ch['auc']:.4f} | {_pct(cu['detected_at_operating_rate'])} "
            f"| {_pct(ch['detected_at_operating_rate'])} |"
        )
    L.append("")
    L.append(
        f"Operating point: the CUSUM at its threshold {rc['cusum_threshold']:.3f} alarms on {rc['operating_rate']:.2e} of attack-free "
        f"steps; the chi-square test has the same rate ({rc['chi2_matched_rate']:.2e}) at the threshold {rc['chi2_matched_threshold']:.3f} "
        f"(chi2_2 at alpha = {rc['chi2_matched_alpha']:.2e}; the nominal chi2_2(alpha) at alpha = {m['alpha']:g} is {rc['chi2_nominal_threshold']:.3f}).\n"
    )
    L.append("**Detection delay at an equal false-alarm rate** (recorded statistic, first alarm inside the zone)\n")
    L.append(
        "| bias (m) | ramp (s) | CUSUM never detected | CUSUM median [q1, q3] (s) | chi-square never detected | chi-square median [q1, q3] (s) |"
    )
    L.append("|---|---|---|---|---|---|")
    for r in res["equal_false_alarm"]:
        cu, ch = r["cusum"], r["chi2"]
        L.append(
            f"| {_label(r)} | {_pct(cu['never_detected_share'])} | {_f(cu['median_s'], '.1f')} "
            f"[{_f(cu['q1_s'], '.1f')}, {_f(cu['q3_s'], '.1f')}] | {_pct(ch['never_detected_share'])} | {_f(ch['median_s'], '.1f')} "
            f"[{_f(ch['q1_s'], '.1f')}, {_f(ch['q3_s'], '.1f')}] |"
        )
    L.append("")
    L.append(CHANCE + "\n")
    L.append(
        f"**Calibration without attack** ({cal['uav_steps']} UAV-steps, GPS fused throughout): the per-step statistic has mean "
        f"{cal['mean_statistic']:.3f} and variance {cal['var_statistic']:.3f} (chi2_2: 2 and 4), Kolmogorov-Smirnov distance "
        f"{cal['ks_distance']:.4f} to chi2_2\n"
    )
    L.append(
        "| alpha | chi-square test: measured rate | 95 % Wilson | measured / alpha | CUSUM threshold | CUSUM: measured rate | 95 % Wilson | closed form |"
    )
    L.append("|---|---|---|---|---|---|---|---|")
    for r in cal["rows"]:
        w, wc = r["chi2_wilson"], r["cusum_wilson"]
        L.append(
            f"| {r['alpha']:g} | {r['chi2_rate']:.2e} | [{w[0]:.2e}, {w[1]:.2e}] | {r['chi2_rate_over_alpha']:.3f} | {r['cusum_threshold']:.2f} "
            f"| {r['cusum_rate']:.2e} | [{wc[0]:.2e}, {wc[1]:.2e}] | {r['cusum_closed_form']:.2e} |"
        )
    L.append("")
    L.append(
        f"The live monitor (whose alarm drops GPS while it is up) alarms on {cal['live_alarm_rate']:.2e} of attack-free steps "
        f"at alpha = {m['alpha']:g}; the closed form for i.i.d. chi2_2 statistics gives {cal['live_closed_form']:.2e}.\n"
    )
    return "\n".join(L)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _beside(ax, fontsize: int = 8) -> None:
    ax.legend(fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)


def figures(res: dict, runs: dict[str, dict], out: Path) -> list[str]:
    """The PNGs: calibration and where the false alarms are, delay ECDFs, ROC curves."""
    from scipy import stats

    from uavspoof_env.core import bezier

    plt = _plt()
    m, names = res["meta"], []
    rec, live = runs["attack-free/recorded"], runs["attack-free/live"]
    delta = rec["delta"]
    stat = per_step_statistic(rec["S"], delta)[rec["valid"]]
    S_v = rec["S"][rec["valid"]]

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(14, 4.8))
    x = np.linspace(0, 30, 301)
    a1.semilogy(x, _sf(stat, x), color="tab:blue", label="per-step statistic, measured")
    a1.semilogy(x, stats.chi2(2).sf(x), "--", color="tab:blue", label="chi2_2 survival function")
    a1.semilogy(x, _sf(S_v, x), color="tab:red", label="CUSUM S_k, measured")
    a1.semilogy(x, [cusum_exceedance(v, delta) for v in x], "--", color="tab:red", label="CUSUM, closed form (i.i.d. chi2_2)")
    a1.axvline(m["threshold"], color="k", lw=0.8, label=f"CUSUM threshold {m['threshold']:.2f}")
    a1.set_ylim(max(1.0 / max(stat.size, 1), 1e-7), 1.5)
    a1.set_xlabel("threshold h (dimensionless)")
    a1.set_ylabel("share of attack-free UAV-steps above h")
    a1.set_title("Attack-free exceedance: measured vs chi2_2")
    _beside(a1)
    ctrl = live["control_points"]
    s = np.linspace(0, 1, 300)
    for i, cp in enumerate(ctrl):
        p = bezier.point(cp, s)
        a2.plot(p[:, 0], p[:, 1], ":", lw=1, color=f"C{i}", label=f"path of uav_{i}")
    ax_, ay_ = m["attacker"]
    a2.add_patch(plt.Circle((ax_, ay_), m["r_effect"], color="lightblue", alpha=0.5, zorder=0, label="spoofer's zone (r_effect)"))
    xy, ins = live["onset_xy"], live["onset_inside"]
    a2.plot(xy[~ins, 0], xy[~ins, 1], ".", ms=2, color="0.5", label=f"false alarm outside ({int((~ins).sum())})")
    a2.plot(xy[ins, 0], xy[ins, 1], "x", ms=5, color="tab:red", label=f"false alarm inside ({int(ins.sum())})")
    a2.set_aspect("equal")
    a2.set_xlabel("x (m)")
    a2.set_ylabel("y (m)")
    a2.set_title(f"Where false alarms begin ({m['seeds']} attack-free episodes)")
    _beside(a2)
    fig.tight_layout()
    fig.savefig(out / "fig_false_alarms.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    names.append("fig_false_alarms.png")

    ramps = sorted({r["ramp_s"] for r in res["delays"][1:]}) or [0.0]
    fig, axes = plt.subplots(1, len(ramps), figsize=(4.2 * len(ramps) + 2, 4), sharey=True, squeeze=False)
    ref = res["delays"][0]
    for ax, ramp in zip(axes[0], ramps):
        d = np.asarray(ref["delays_steps"], dtype=float)
        if d.size:
            t = np.sort(d[d >= 0] * m["dt"])
            y = np.arange(1, t.size + 1) / d.size
            label = f"no attack: first false alarm (never: {_pct(ref['never_detected_share'], 0)})"
            ax.step(np.r_[0.0, t], np.r_[0.0, y], where="post", color="k", ls="--", label=label)
        for j, r in enumerate(row for row in res["delays"][1:] if row["ramp_s"] == ramp):
            d = np.asarray(r["delays_steps"], dtype=float)
            if not d.size:
                continue
            t = np.sort(d[d >= 0] * m["dt"])
            y = np.arange(1, t.size + 1) / d.size
            ax.step(
                np.r_[0.0, t],
                np.r_[0.0, y],
                where="post",
                color=f"C{j}",
                label=f"|d| = {r['bias_m']:g} m (never: {_pct(r['never_detected_share'], 0)})",
            )
        ax.set_xlabel("delay after zone entry (s)")
        ax.set_title("constant bias" if ramp == 0 else f"bias ramped over {ramp:g} s")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("share of zone passes detected")
    for ax in axes[0]:
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.24), ncol=1)
    fig.suptitle(f"Detection delay of the live CUSUM (ECDF over {m['seeds']} seeds; a plateau below 1: never detected inside)")
    fig.tight_layout()
    fig.savefig(out / "fig_detection_delay.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    names.append("fig_detection_delay.png")

    rc = res["roc"]
    ramps = sorted({c["ramp_s"] for c in rc["curves"] if c["bias_m"] > 0}) or [0.0]
    fig, axes = plt.subplots(1, len(ramps), figsize=(4.6 * len(ramps) + 1, 5.2), sharey=True, squeeze=False)
    for ax, ramp in zip(axes[0], ramps):
        biases = sorted({c["bias_m"] for c in rc["curves"] if c["bias_m"] > 0 and c["ramp_s"] == ramp})
        for c in rc["curves"]:
            if c["bias_m"] == 0 and c["detector"] == "cusum":
                ax.semilogx(np.maximum(c["fpr"], 1e-7), c["tpr"], ":", color="k", label=f"no attack, CUSUM (AUC {c['auc']:.3f})")
            if c["bias_m"] == 0 or c["ramp_s"] != ramp:
                continue
            j = biases.index(c["bias_m"])
            style = "-" if c["detector"] == "cusum" else "--"
            label = f"{'CUSUM' if c['detector'] == 'cusum' else 'chi-square'}, |d| = {c['bias_m']:g} m (AUC {c['auc']:.3f})"
            ax.semilogx(np.maximum(c["fpr"], 1e-7), c["tpr"], style, color=f"C{j}", label=label)
        ax.axvline(rc["operating_rate"], color="0.4", lw=0.8, label=f"live CUSUM's rate {rc['operating_rate']:.1e}")
        ax.set_xlim(1e-6, 1)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("false alarms per attack-free UAV-step (log)")
        ax.set_title("constant bias" if ramp == 0 else f"bias ramped over {ramp:g} s")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=1)
    axes[0][0].set_ylabel(f"share of zone passes detected within {rc['window_s']:g} s")
    fig.suptitle("ROC of the CUSUM (solid) and of the plain chi-square test (dashed) on the same statistic")
    fig.tight_layout()
    fig.savefig(out / "fig_roc.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    names.append("fig_roc.png")
    return names


def _sf(values: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Share of ``values`` above each ``x``."""
    v = np.sort(values)
    return (v.size - np.searchsorted(v, x, side="right")) / v.size


def _jsonable(v):
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent, timeout=10)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def run(
    out_dir: str | Path,
    seeds: int = SEEDS,
    workers: int = 2,
    biases=BIASES,
    ramps=RAMPS,
    window_s: float = WINDOW_S,
    max_steps: int | None = None,
    command: str | None = None,
) -> dict:
    """Fly every case, measure, and write ``detection.json``, ``detection.md`` and the figures to
    ``out_dir``; returns what ``detection.json`` holds."""
    from uavspoof_env import make_scenario

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    biases, ramps = tuple(float(b) for b in biases), tuple(float(r) for r in ramps)
    if not biases or min(biases) <= 0:
        raise ValueError(f"biases: need at least one bias magnitude above 0 m, got {biases}")
    if seeds < 1:
        raise ValueError(f"seeds: need at least 1, got {seeds}")
    t0 = time.perf_counter()
    runs = fly(cases(biases, ramps), list(range(seeds)), workers, max_steps)
    flown = time.perf_counter() - t0
    c = make_scenario(SCENARIO)
    live = runs["attack-free/live"]
    roc_res = roc(runs, biases, ramps, window_s, c.alpha)
    res: dict[str, Any] = {
        "meta": {
            "command": command or f"uavspoof detection --out {out} --seeds {seeds}",
            "scenario": SCENARIO,
            "policy": POLICY,
            "seeds": seeds,
            "biases_m": biases,
            "ramps_s": ramps,
            "max_steps": max_steps or c.max_steps,
            "alpha": c.alpha,
            "delta": c.delta,
            "threshold": live["threshold"],
            "dt": c.dt,
            "attacker": list(c.attacker),
            "r_effect": c.r_effect,
            "bias_direction": [1 / math.sqrt(2.0), 1 / math.sqrt(2.0)],
            "recorded_alpha": SILENT_ALPHA,
            "recorded_in_loop_alarms": int(sum(int(r["alarm"].sum()) for n, r in runs.items() if n.endswith("/recorded"))),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "git_commit": _commit(),
        },
        "false_alarms": false_alarms(live),
        "delays": delays(runs, biases, ramps),
        "roc": roc_res,
        "equal_false_alarm": equal_false_alarm(
            runs, biases, ramps, {"cusum": roc_res["cusum_threshold"], "chi2": roc_res["chi2_matched_threshold"]}
        ),
        "calibration": calibration(runs["attack-free/recorded"], live),
    }
    res["meta"]["figures"] = figures(res, runs, out)
    res["meta"]["wall_s"] = {"flying": flown, "total": time.perf_counter() - t0}
    res = _jsonable(res)
    (out / "detection.json").write_text(json.dumps(res, indent=1) + "\n")
    (out / "detection.md").write_text(markdown(res))
    return res


# --- command line --------------------------------------------------------------------------------


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="folder for detection.json, detection.md and the figures")
    p.add_argument("--seeds", type=int, default=SEEDS, help="episodes (seeds) per case, flown at once in one batched world")
    p.add_argument("--workers", type=int, default=2, help="processes that fly the cases")
    p.add_argument(
        "--biases", type=_floats, default=",".join(f"{b:g}" for b in BIASES), help="bias magnitudes in m, separated by commas"
    )
    p.add_argument(
        "--ramps",
        type=_floats,
        default=",".join(f"{r:g}" for r in RAMPS),
        help="ramp times in s, separated by commas; 0 is the constant bias",
    )
    p.add_argument("--window", type=float, default=WINDOW_S, help="seconds after zone entry within which an ROC detection counts")
    p.add_argument("--max-steps", type=int, default=None, help="cut every episode after this many steps (a quick check)")


DESCRIPTION = (
    "Fly pd_only on the paper mission without attack and under each bias and ramp, and write the detector's "
    "false-alarm rates, detection delays, ROC curves against a plain chi-square test and its calibration to "
    "detection.json, detection.md and figures in --out."
)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``detection`` to argparse's sub-parsers ``subparsers``."""
    p = subparsers.add_parser(
        "detection", help="false alarms, detection delay and ROC of the on-board CUSUM detector", description=DESCRIPTION
    )
    _options(p)
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    argv = ["--out", str(args.out), "--seeds", str(args.seeds)]
    if tuple(args.biases) != BIASES:
        argv += ["--biases", ",".join(f"{b:g}" for b in args.biases)]
    if tuple(args.ramps) != RAMPS:
        argv += ["--ramps", ",".join(f"{r:g}" for r in args.ramps)]
    if args.window != WINDOW_S:
        argv += ["--window", f"{args.window:g}"]
    if args.max_steps is not None:
        argv += ["--max-steps", str(args.max_steps)]
    command = "uavspoof detection " + " ".join(argv)
    print(f"detection: flying {len(cases(args.biases, args.ramps))} cases of {args.seeds} seeds in {args.workers} processes")
    res = run(args.out, args.seeds, args.workers, args.biases, args.ramps, args.window, args.max_steps, command)
    print((Path(args.out) / "detection.md").read_text())
    print(
        f"wrote {args.out}/ (detection.json, detection.md, {len(res['meta']['figures'])} figures) in {res['meta']['wall_s']['total']:.0f} s"
    )
    return 0


class _Defaults(argparse.HelpFormatter):
    """Adds "(default: X)" to an option's help, as ``uavspoof`` does, but not for a required option
    or a default of None."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if not action.option_strings or action.required or action.default in (None, argparse.SUPPRESS):
            return text
        return f"{text} (default: %(default)s)"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m baselines.detection", description=DESCRIPTION, formatter_class=_Defaults)
    _options(p)
    return p


if __name__ == "__main__":
    sys.exit(main(_parser().parse_args()))
