"""The detection benchmark's measurements, from the flights of :mod:`uavspoof_env.benchmarks.detection.flights`:
false alarms, delays, ROC, calibration (the offset law), delays of the other bias laws, the
stealthy attacker's induced error, and what a false alarm costs ``bilevel``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uavspoof_env.benchmarks.detection.stats import (
    auc,
    bootstrap_ratio,
    cusum_exceedance,
    delay_summary,
    detection_delays,
    first_stay,
    paired_difference,
    per_step_statistic,
    quartiles,
    rate_matched_threshold,
    roc_curve,
    wilson,
    window_max,
)

CALIBRATION_ALPHAS = (0.1, 0.05, 0.01, 0.001)
WINDOW_S = 5.0  # s after zone entry within which an ROC detection counts
AFTER_EXIT_S = 1.0  # s after the stealthy attacker's zone exit within which an alarm counts as its exit alarm
TRACE_S = 10.0  # s after entry over which the stealthy attacker's median error is traced


def team_view(run: dict) -> dict:
    """The run as the team monitor sees it: its gate (verdict "spoofed" or "ambiguous") as the alarm and its CUSUM as ``S``
    (the same flights; the measures below then apply to it unchanged)."""
    return run | {"alarm": run["team"], "S": run["team_S"]}


def _has_team(run: dict) -> bool:
    """Whether the run recorded the team monitor (the benchmark's flights always do)."""
    return "team" in run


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
        if _has_team(live):
            _, team, _ = _passes(team_view(live))
            d_team = detection_delays(team, inside) if inside.shape[1] else np.zeros(0, dtype=int)
            row["team"] = delay_summary(d_team, live["dt"]) | {"delays_steps": d_team.tolist()}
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
    neg_live = runs["attack-free/live"]
    team_on = _has_team(neg_live)
    if team_on:
        neg["team"] = neg_live["team_S"][neg_live["valid"]]
        out["team_operating_rate"] = float(neg_live["team"][neg_live["valid"]].mean())
    for b, r, case in _case_names(biases, ramps):
        S, _, inside = _passes(runs[f"{case}/recorded"])
        if not inside.shape[1]:
            continue
        scores = {"cusum": S, "chi2": per_step_statistic(S, delta)}
        # the team monitor on the live flights (it judges GPS readings and ranges, not the estimate):
        # its CUSUM's ROC, and detection by its verdict
        if team_on:
            team_S, team, team_inside = _passes(team_view(runs[f"{case}/live"]))
            pos = window_max(team_S, team_inside, window)
            fpr, tpr, _ = roc_curve(neg["team"], pos)
            keep = _thin(fpr)
            out["curves"].append(
                {
                    "bias_m": b,
                    "ramp_s": r,
                    "detector": "team",
                    "passes": int(pos.size),
                    "auc": auc(fpr, tpr),
                    "detected_at_operating_rate": float(window_max(team.astype(float), team_inside, window).mean()),
                    "fpr": fpr[keep].tolist(),
                    "tpr": tpr[keep].tolist(),
                }
            )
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
        if _has_team(runs[f"{case}/live"]):  # at its own budget, on the live flights
            _, team, team_inside = _passes(team_view(runs[f"{case}/live"]))
            s = delay_summary(detection_delays(team, team_inside), rec["dt"])
            row["team"] = {k: s[k] for k in ("passes", "never_detected_share", "q1_s", "median_s", "q3_s")}
        out.append(row)
    return out


# --- the other bias laws -------------------------------------------------------------------------


def law_delays(runs: dict[str, dict], cases: list[dict]) -> list[dict]:
    """Part 5: the live monitor's delay under each capture and stealthy case, as :func:`delays`
    measures the offset law. For the stealthy law also the first stay alone (entry to first exit,
    where its guarantee holds) and the largest ``S_k / h`` there, against its level ``1 - eps``."""
    out = []
    for case in cases:
        run = runs[case["name"]]
        S, alarm, inside = _passes(run)
        row: dict[str, Any] = {k: case[k] for k in ("law", "ramp_s") if k in case}
        row |= {k: case[k] for k in ("capture_m", "bias_m", "eps") if k in case}
        d = detection_delays(alarm, inside) if inside.shape[1] else np.zeros(0, dtype=int)
        row |= delay_summary(d, run["dt"])
        row["delays_steps"] = d.tolist()
        team = _passes(team_view(run))[1] if _has_team(run) else None
        if team is not None:
            d_team = detection_delays(team, inside) if inside.shape[1] else np.zeros(0, dtype=int)
            row["team"] = delay_summary(d_team, run["dt"]) | {"delays_steps": d_team.tolist()}
        if case["law"] == "stealthy" and inside.shape[1]:
            stay, _ = first_stay(inside)
            row["alarmed_in_first_stay"] = int((alarm & stay).any(axis=0).sum())
            if team is not None:
                row["team_alarmed_in_first_stay"] = int((team & stay).any(axis=0).sum())
            peak = np.where(stay, S, -np.inf).max(axis=0) / run["threshold"]
            row["level"] = 1.0 - case["eps"]
            row["max_S_over_h_first_stay"] = float(peak.max())
            row["S_over_h_first_stay_peaks"] = peak.tolist()
        out.append(row)
    return out


def _beyond(err: np.ndarray, zeta) -> np.ndarray:
    """The task's estimation cost: ``|r - r_hat| > zeta`` on an axis (``err`` ``(..., 2)``)."""
    return (np.abs(err[..., 0]) > zeta[0]) | (np.abs(err[..., 1]) > zeta[1])


def stealthy_error(runs: dict[str, dict], cases: list[dict]) -> list[dict]:
    """Part 6: what the stealthy attacker does to the estimate without an alarm, per target bias and
    ``eps``: the true error ``||r - r_hat||`` on the last step of the first stay (the UAV's exit)
    and its largest value in the stay, the share of passes beyond ``zeta`` (the task's estimation
    cost), how soon it gets there, and whether the alarm fires once the spoofed reading stops."""
    out = []
    for case in cases:
        if case["law"] != "stealthy":
            continue
        run = runs[case["name"]]
        _, alarm, inside = _passes(run)
        team = _passes(team_view(run))[1] if _has_team(run) else None
        err, dt, zeta = run["err"], run["dt"], run["zeta"]
        row: dict[str, Any] = {"bias_m": case["bias_m"], "eps": case["eps"], "zeta_m": list(zeta), "passes": int(inside.shape[1])}
        if not inside.shape[1]:
            out.append(row)
            continue
        stay, exit_ = first_stay(inside)
        T, P = inside.shape
        norm = np.hypot(err[..., 0], err[..., 1])
        cols = np.arange(P)
        left = exit_ < run["valid"].sum(axis=0)  # left the zone before the episode ended
        last = np.clip(exit_ - 1, 0, T - 1)
        at_exit = np.where(left, norm[last, cols], np.nan)
        beyond = _beyond(err, zeta) & stay
        enter = np.argmax(inside, axis=0)
        first_beyond = np.where(beyond.any(axis=0), (np.argmax(beyond, axis=0) - enter) * dt, np.nan)
        window = max(1, int(round(AFTER_EXIT_S / dt)))
        t = np.arange(T)[:, None]
        after = (t >= exit_) & (t < exit_ + window) & run["valid"]
        n_left = int(left.sum())
        row |= {
            "exited": n_left,
            "error_at_exit_m": quartiles(at_exit),
            "norm_beyond_zeta_at_exit_share": float((at_exit[left] > zeta[0]).mean()) if n_left else None,
            "max_error_in_stay_m": quartiles(np.where(stay, norm, -np.inf).max(axis=0)),
            "beyond_zeta_at_exit": int(_beyond(err[last, cols], zeta)[left].sum()),
            "beyond_zeta_at_exit_share": float(_beyond(err[last, cols], zeta)[left].mean()) if n_left else None,
            "beyond_zeta_in_stay_share": float(beyond.any(axis=0).mean()),
            "time_to_zeta_s": quartiles(first_beyond),
            "alarmed_in_first_stay": int((alarm & stay).any(axis=0).sum()),
            "alarm_at_exit_share": float(alarm[np.minimum(exit_, T - 1), cols][left].mean()) if n_left else None,
            "alarm_after_exit_share": float((alarm & after).any(axis=0)[left].mean()) if n_left else None,
            "after_exit_s": window * dt,
            "error_by_time_m": _error_by_time(norm, stay, enter, int(round(TRACE_S / dt))),
            "trace_dt_s": dt,
        }
        if team is not None:
            row["team_alarmed_in_first_stay"] = int((team & stay).any(axis=0).sum())
        out.append(row)
    return out


def _error_by_time(norm: np.ndarray, stay: np.ndarray, enter: np.ndarray, steps: int) -> list[float | None]:
    """The median error ``steps`` steps after entry, over the passes still in their first stay
    (None once fewer than half of them are)."""
    cols = np.arange(norm.shape[1])
    out: list[float | None] = []
    for j in range(steps):
        k = np.minimum(enter + j, len(norm) - 1)
        still = stay[k, cols] & (enter + j < len(norm))
        out.append(float(np.median(norm[k, cols][still])) if still.mean() >= 0.5 else None)
    return out


# --- the false alarm's cost to the baseline ------------------------------------------------------

COST_MEASURES = (
    ("mission_time_s", "mission time (s)"),
    ("control_effort", "control effort (m^2/s^3)"),
    ("arrival_spread_s", "arrival spread (s)"),
)


def false_alarm_cost(episodes: list[dict], monitor: str = "live") -> dict:
    """Part 7: ``bilevel`` on attack-free missions with the zone in place, the ``monitor``'s missions
    (``live``: the paper's; ``team``: the team monitor's verdict gating GPS) against the paper's
    alarm switched off, paired by seed. A UAV that comes to know the zone (``attacker_known``) has
    escaped for nothing; each measure's paired difference is given over all seeds, and split into the
    seeds with such an escape and those without (whose false alarms, all outside the zone, only
    drop GPS for a few steps and count the UAV as attacked in Eq. (5))."""
    episodes = [e for e in episodes if e.get("stealthy_m") is None]
    by = {m: {e["seed"]: e for e in episodes if e["monitor"] == m} for m in (monitor, "recorded")}
    seeds = sorted(set(by[monitor]) & set(by["recorded"]))
    if not seeds:
        return {"seeds": 0}
    live, ref = [by[monitor][s] for s in seeds], [by["recorded"][s] for s in seeds]
    known = np.array([e["attacker_known"] for e in live], dtype=bool)  # (seeds, N)
    escaped = np.asarray(known.any(axis=1), dtype=bool)
    out: dict[str, Any] = {
        "seeds": len(seeds),
        "uavs": int(known.size),
        "zone_passes": int(sum(e["zone_passes"] for e in live)),
        "needless_escapes": int(known.sum()),
        "episodes_with_needless_escape": int(escaped.sum()),
        "episodes_with_needless_escape_share": float(escaped.mean()),
        "episodes_with_needless_escape_wilson": list(wilson(int(escaped.sum()), len(seeds))),
        "reference_known": int(sum(sum(e["attacker_known"]) for e in ref)),
        "not_arrived": {
            "live": int(sum(not e["terminated"] for e in live)),
            "recorded": int(sum(not e["terminated"] for e in ref)),
        },
        "esc_solves_live": int(sum(e["esc_solves"] for e in live)),
        "reference": {m: quartiles([e[m] for e in ref]) for m, _ in COST_MEASURES},
        "differences": [],
        "pairs": {m: [[a[m], b[m]] for a, b in zip(live, ref)] for m, _ in COST_MEASURES} | {"escaped": escaped.tolist()},
    }
    esc: list[bool] = escaped.tolist()
    groups = (("all", [True] * len(seeds)), ("needless escape", esc), ("no escape", [not v for v in esc]))
    for group, keep in groups:
        for j, (m, label) in enumerate(COST_MEASURES):
            a = [e[m] for e, k in zip(live, keep) if k]
            b = [e[m] for e, k in zip(ref, keep) if k]
            out["differences"].append({"group": group, "measure": m, "label": label} | paired_difference(a, b, seed=j))
    return out


def stealthy_bilevel(episodes: list[dict], monitor: str = "live") -> list[dict]:
    """Part 8: ``bilevel`` against the stealthy attacker on the ``monitor``'s missions (``live``,
    ``team``, ``reacquire``: the paper's with GPS re-acquisition), per target bias: the UAVs that met the zone,
    how many came to know it, how many arrived, and their alarm and true error at the end. The
    exit alarm comes outside the zone, where it reveals nothing, and the prior it fires on is off by
    the whole drift: unless the UAV re-enters the zone, nothing tells it where it is again."""
    out = []
    episodes = [e for e in episodes if e["monitor"] == monitor]
    for b in sorted({e["stealthy_m"] for e in episodes if e.get("stealthy_m") is not None}):
        eps = [e for e in episodes if e.get("stealthy_m") == b]
        uavs = [(e, i) for e in eps for i in e["in_zone_uavs"]]
        n = len(uavs)
        arrived = [e["arrived"][i] for e, i in uavs]
        out.append(
            {
                "bias_m": b,
                "missions": len(eps),
                "missions_completed": int(sum(e["terminated"] for e in eps)),
                "uavs_in_zone": n,
                "knew_the_zone": int(sum(e["attacker_known"][i] for e, i in uavs)),
                "arrived": int(sum(arrived)),
                "alarm_up_at_end": int(sum(e["alarm_at_end"][i] for e, i in uavs)),
                "max_error_in_zone_m": quartiles([m for e in eps for m in e["max_error_in_zone_m"]]),
                "error_at_end_m": quartiles([e["error_at_end_m"][i] for e, i in uavs]),
                "error_at_end_lost_m": quartiles([e["error_at_end_m"][i] for (e, i), a in zip(uavs, arrived) if not a]),
                "missions_wilson": list(wilson(int(sum(e["terminated"] for e in eps)), len(eps))) if eps else [None, None],
            }
        )
    return out
