"""The detection benchmark's tables (``detection.md``) and figures, from what
:func:`uavspoof_env.benchmarks.detection.run` measured."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from uavspoof_env.benchmarks.detection.stats import cusum_exceedance, per_step_statistic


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


def _team(row: dict) -> str:
    """The team monitor's cells of a delay row: never detected, median [q1, q3]."""
    t = row.get("team")
    if not t:
        return "- | -"
    return f"{_pct(t['never_detected_share'])} | {_f(t['median_s'], '.1f')} [{_f(t['q1_s'], '.1f')}, {_f(t['q3_s'], '.1f')}]"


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
        *(
            (
                ("team monitor: verdict steps", t["alarm_steps"], t["alarm_steps"]["per_uav_hour_wilson"]),
                ("team monitor: verdict onsets", t["onsets"], t["onsets"]["per_uav_hour_bootstrap"]),
                ("team monitor: onsets inside the zone", t["onsets_inside"], t["onsets_inside"]["per_uav_hour_wilson"]),
                ("team monitor: onsets outside the zone", t["onsets_outside"], t["onsets_outside"]["per_uav_hour_wilson"]),
            )
            if (t := res.get("false_alarms_team"))
            else ()
        ),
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
    if t := res.get("false_alarms_team"):
        L.append(
            'The team monitor\'s rows count its gate, the verdict "spoofed" or "ambiguous", on the same flights (its alarm where it gates GPS, '
            f'`gps_monitor="team"`): {t["passes_with_false_alarm_inside"]} of the {t["zone_passes"]} passes raise one '
            "inside the zone.\n"
        )
    L.append(
        "**Detection delay of the live monitor** (first step inside the zone to the first alarm inside it; quartiles over the detected passes)\n"
    )
    L.append(
        "| bias (m) | ramp (s) | passes | never detected | q1 (s) | median (s) | q3 (s) | max (s) | offline first crossing agrees "
        "| team monitor: never detected | team monitor: median [q1, q3] (s) |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in res["delays"]:
        agree = f"{r['offline_agrees']} / {r['passes']}" if "offline_agrees" in r else "-"
        L.append(
            f"| {_label(r)} | {r['passes']} | {_pct(r['never_detected_share'])} | {_f(r['q1_s'], '.1f')} "
            f"| {_f(r['median_s'], '.1f')} | {_f(r['q3_s'], '.1f')} | {_f(r['max_s'], '.1f')} | {agree} | {_team(r)} |"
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
        "| detected, chi-square at the same false-alarm rate | AUC team CUSUM | detected, team gate |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|")
    by = {(c["bias_m"], c["ramp_s"], c["detector"]): c for c in rc["curves"]}
    for b, r in sorted({(c["bias_m"], c["ramp_s"]) for c in rc["curves"]}):
        cu, ch, tm = by[(b, r, "cusum")], by[(b, r, "chi2")], by.get((b, r, "team"))
        team = f"{tm['auc']:.4f} | {_pct(tm['detected_at_operating_rate'])}" if tm else "- | -"
        L.append(
            f"| {_label(cu)} | {cu['passes']} | {cu['auc']:.4f} | {ch['auc']:.4f} | {_pct(cu['detected_at_operating_rate'])} "
            f"| {_pct(ch['detected_at_operating_rate'])} | {team} |"
        )
    L.append("")
    L.append(
        f"Operating point: the CUSUM at its threshold {rc['cusum_threshold']:.3f} alarms on {rc['operating_rate']:.2e} of attack-free "
        f"steps; the chi-square test has the same rate ({rc['chi2_matched_rate']:.2e}) at the threshold {rc['chi2_matched_threshold']:.3f} "
        f"(chi2_2 at alpha = {rc['chi2_matched_alpha']:.2e}; the nominal chi2_2(alpha) at alpha = {m['alpha']:g} is {rc['chi2_nominal_threshold']:.3f})."
        + (
            f" The team monitor's columns: its CUSUM (the UAV's joint statistic over its links) on the live flights, and "
            f'detection by its gate (verdict "spoofed" or "ambiguous"), which is up on {rc["team_operating_rate"]:.2e} of attack-free steps.'
            if "team_operating_rate" in rc
            else ""
        )
        + "\n"
    )
    L.append("**Detection delay at an equal false-alarm rate** (recorded statistic, first alarm inside the zone)\n")
    L.append(
        "| bias (m) | ramp (s) | CUSUM never detected | CUSUM median [q1, q3] (s) | chi-square never detected | chi-square median [q1, q3] (s) "
        "| team monitor (its own budget) never detected | team monitor median [q1, q3] (s) |"
    )
    L.append("|---|---|---|---|---|---|---|---|")
    for r in res["equal_false_alarm"]:
        cu, ch = r["cusum"], r["chi2"]
        L.append(
            f"| {_label(r)} | {_pct(cu['never_detected_share'])} | {_f(cu['median_s'], '.1f')} "
            f"[{_f(cu['q1_s'], '.1f')}, {_f(cu['q3_s'], '.1f')}] | {_pct(ch['never_detected_share'])} | {_f(ch['median_s'], '.1f')} "
            f"[{_f(ch['q1_s'], '.1f')}, {_f(ch['q3_s'], '.1f')}] | {_team(r)} |"
        )
    L.append("")
    L.append(
        CHANCE + " The team monitor's columns are its verdict on the live flights, at its own false-alarm budget "
        "(far below the paper's rate: see the false alarms above), so they are not at an equal rate.\n"
    )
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
    for section in (law_markdown, stealthy_markdown, cost_markdown, stealthy_bilevel_markdown):
        L += section(res)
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

    for draw in (roc_figure, law_figure, stealthy_figure, cost_figure):
        names += draw(res, out)
    return names


def roc_figure(res: dict, out: Path) -> list[str]:
    """The ROC curves per ramp: the paper's CUSUM, the plain chi-square test and the team CUSUM."""
    plt = _plt()
    rc = res["roc"]
    ramps = sorted({c["ramp_s"] for c in rc["curves"] if c["bias_m"] > 0}) or [0.0]
    fig, axes = plt.subplots(1, len(ramps), figsize=(4.6 * len(ramps) + 1, 6.0), sharey=True, squeeze=False)
    for ax, ramp in zip(axes[0], ramps):
        biases = sorted({c["bias_m"] for c in rc["curves"] if c["bias_m"] > 0 and c["ramp_s"] == ramp})
        for c in rc["curves"]:
            if c["bias_m"] == 0 and c["detector"] == "cusum":
                ax.semilogx(np.maximum(c["fpr"], 1e-7), c["tpr"], ":", color="k", label=f"no attack, CUSUM (AUC {c['auc']:.3f})")
            if c["bias_m"] == 0 or c["ramp_s"] != ramp:
                continue
            j = biases.index(c["bias_m"])
            style = {"cusum": "-", "chi2": "--", "team": "-."}[c["detector"]]
            name = {"cusum": "CUSUM", "chi2": "chi-square", "team": "team CUSUM"}[c["detector"]]
            label = f"{name}, |d| = {c['bias_m']:g} m (AUC {c['auc']:.3f})"
            ax.semilogx(np.maximum(c["fpr"], 1e-7), c["tpr"], style, color=f"C{j}", label=label)
        ax.axvline(rc["operating_rate"], color="0.4", lw=0.8, label=f"live CUSUM's rate {rc['operating_rate']:.1e}")
        ax.set_xlim(1e-6, 1)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("false alarms per attack-free UAV-step (log)")
        ax.set_title("constant bias" if ramp == 0 else f"bias ramped over {ramp:g} s")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=1)
    axes[0][0].set_ylabel(f"share of zone passes detected within {rc['window_s']:g} s")
    fig.suptitle(
        "ROC of the CUSUM (solid) and of the plain chi-square test (dashed) on the same statistic,\n"
        "and of the team monitor's CUSUM over the inter-UAV ranges (dash-dot)"
    )
    fig.tight_layout()
    fig.savefig(out / "fig_roc.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    plt.close(fig)
    return ["fig_roc.png"]


def _sf(values: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Share of ``values`` above each ``x``."""
    v = np.sort(values)
    return (v.size - np.searchsorted(v, x, side="right")) / v.size


def jsonable(v):
    if isinstance(v, dict):
        return {k: jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


# --- the other bias laws, the stealthy attacker's error, the false alarm's cost ------------------


def _law_setting(row: dict) -> str:
    if row["law"] == "capture":
        return f"capture point {row['capture_m']:g} m from the centre"
    return f"target |d| = {row['bias_m']:g} m, eps = {row['eps']:g}"


def _quart(q: dict, spec: str = ".1f") -> str:
    return f"{_f(q['median'], spec)} [{_f(q['q1'], spec)}, {_f(q['q3'], spec)}]"


def law_markdown(res: dict) -> list[str]:
    """The delay table of the capture and stealthy laws, the no-attack row first."""
    rows = res.get("law_delays") or []
    if not rows:
        return []
    m = res["meta"]
    L = [
        "**Detection delay per bias law** (live monitor; first step inside the zone to the first alarm inside it, any stay; "
        f"quartiles over the detected passes). The capture point lies along (1, 1) / sqrt(2) from the zone's centre, so a UAV "
        f"inside (r_effect {m['r_effect']:g} m) is pulled by the distance minus up to {m['r_effect']:g} m, plus up to as much; "
        "the stealthy attacker aims at the offset law's reading for the target bias (constant, no ramp)\n",
        "| bias law | setting | ramp (s) | passes | never detected | q1 (s) | median (s) | q3 (s) | max (s) "
        "| team monitor: never detected | team monitor: median [q1, q3] (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    ref = res["delays"][0]
    L.append(
        f"| none (no attack) | - | - | {ref['passes']} | {_pct(ref['never_detected_share'])} | {_f(ref['q1_s'], '.1f')} "
        f"| {_f(ref['median_s'], '.1f')} | {_f(ref['q3_s'], '.1f')} | {_f(ref['max_s'], '.1f')} | {_team(ref)} |"
    )
    for r in rows:
        L.append(
            f"| {r['law']} | {_law_setting(r)} | {r['ramp_s']:g} | {r['passes']} | {_pct(r['never_detected_share'])} "
            f"| {_f(r['q1_s'], '.1f')} | {_f(r['median_s'], '.1f')} | {_f(r['q3_s'], '.1f')} | {_f(r['max_s'], '.1f')} | {_team(r)} |"
        )
    L.append("")
    stealthy = [r for r in rows if r["law"] == "stealthy" and "level" in r]
    if stealthy:
        L.append(
            "**The stealthy attacker against the alarm** (first stay: entry to the first step outside; a detection after it is a "
            "re-entry, where an alarm raised outside can still be up)\n"
        )
        L.append(
            "| target bias (m) | eps | level 1 - eps | passes | alarmed in the first stay | largest S_k / h in the first stay "
            "| team monitor: detected in the first stay |"
        )
        L.append("|---|---|---|---|---|---|---|")
        for r in stealthy:
            L.append(
                f"| {r['bias_m']:g} | {r['eps']:g} | {r['level']:.2f} | {r['passes']} | {r['alarmed_in_first_stay']} "
                f"| {r['max_S_over_h_first_stay']:.4f} | {r.get('team_alarmed_in_first_stay', '-')} |"
            )
        L.append("")
    return L


def stealthy_markdown(res: dict) -> list[str]:
    """The stealthy attacker's induced error against ``eps``."""
    rows = res.get("stealthy_error") or []
    if not rows:
        return []
    zeta = rows[0].get("zeta_m", [None])[0]
    after = rows[0].get("after_exit_s", 1.0)
    L = [
        "**The stealthy attacker's induced error** (true error ||r - r_hat|| of the monitor's estimate; exit: the last step "
        f"of the first stay; zeta = {_f(zeta, 'g')} m, compared with the error's norm and, as the task's estimation cost "
        "counts it, with |r - r_hat| on each axis; median [q1, q3] over the passes)\n",
        "| target bias (m) | eps | passes | error at exit (m) | largest error in the stay (m) | error at exit > zeta "
        "| beyond zeta on an axis at exit | beyond zeta on an axis in the stay | time to zeta on an axis (s) | alarm in the stay "
        f"| alarm at exit | alarm within {after:g} s of exit | team monitor: detected in the stay |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error_at_exit_m" not in r:
            continue
        L.append(
            f"| {r['bias_m']:g} | {r['eps']:g} | {r['passes']} | {_quart(r['error_at_exit_m'])} | {_quart(r['max_error_in_stay_m'])} "
            f"| {_pct(r['norm_beyond_zeta_at_exit_share'])} | {_pct(r['beyond_zeta_at_exit_share'])} | {_pct(r['beyond_zeta_in_stay_share'])} | {_quart(r['time_to_zeta_s'])} "
            f"| {r['alarmed_in_first_stay']} | {_pct(r['alarm_at_exit_share'])} | {_pct(r['alarm_after_exit_share'])} "
            f"| {r.get('team_alarmed_in_first_stay', '-')} |"
        )
    L.append("")
    L.append(
        "At the exit the reading returns to the truth, so the innovation is the whole error; whether that alarm reveals "
        "anything is another matter: it comes outside the zone, where a detection reveals nothing. The error is that of "
        "the estimate the paper's monitor gates (the flights fuse GPS by its alarm); the last column counts the stays "
        "in which the team monitor's gate (verdict spoofed or ambiguous) rose.\n"
    )
    return L


def cost_markdown(res: dict) -> list[str]:
    """What a false alarm costs ``bilevel``, paired by seed: on the paper's monitor, then on the team's."""
    return _cost_markdown(res.get("false_alarm_cost") or {}, "the live monitor") + _cost_markdown(
        res.get("false_alarm_cost_team") or {}, 'the team monitor gating GPS (`gps_monitor="team"`)'
    )


def _cost_markdown(c: dict, monitor: str) -> list[str]:
    if not c.get("seeds"):
        return []
    w = c["episodes_with_needless_escape_wilson"]
    L = [
        f"**The cost of a false alarm to `bilevel`** ({c['seeds']} attack-free `paper` missions with the zone in place, bias 0; "
        f"{monitor} against the same seeds with the paper's alarm switched off)\n",
        f"{c['needless_escapes']} of {c['uavs']} UAVs ({c['zone_passes']} zone passes) came to know the zone from a false alarm "
        f"inside it and escaped for nothing, in {c['episodes_with_needless_escape']} missions "
        f"({_pct(c['episodes_with_needless_escape_share'])}, 95 % Wilson [{_pct(w[0])}, {_pct(w[1])}]); with the alarm off, "
        f"{c['reference_known']}. Missions not completed within max_steps: {c['not_arrived']['live']} live, "
        f"{c['not_arrived']['recorded']} with the alarm off. ESC solves in the live missions: {c['esc_solves_live']}.\n",
        "| measure | missions | pairs | median difference, live - alarm off [95 % bootstrap] | mean difference | alarm off: median [q1, q3] |",
        "|---|---|---|---|---|---|",
    ]
    for d in c["differences"]:
        ref = c["reference"][d["measure"]] if d["group"] == "all" else None
        ci = d["median_ci"]
        L.append(
            f"| {d['label']} | {d['group']} | {d['pairs']} | {_f(d['median'], '.2f')} [{_f(ci[0], '.2f')}, {_f(ci[1], '.2f')}] "
            f"| {_f(d['mean'], '.2f')} | {_quart(ref, '.2f') if ref else '-'} |"
        )
    L.append("")
    L.append(
        "Mission time: the last arrival; control effort: the sum over the UAVs of the integral of ||u||^2; arrival spread: "
        'the last arrival minus the first. "needless escape": the missions in which some UAV escaped; "no escape": the '
        "others, whose false alarms (outside the zone, or none) only drop GPS while up and count the UAV as attacked in Eq. (5).\n"
    )
    return L


def law_figure(res: dict, out: Path) -> list[str]:
    """Delay ECDFs of the capture law per ramp, and the stealthy attacker's largest ``S_k / h``."""
    rows = res.get("law_delays") or []
    capture = [r for r in rows if r["law"] == "capture"]
    stealthy = [r for r in rows if r["law"] == "stealthy" and "level" in r]
    if not rows:
        return []
    plt = _plt()
    m = res["meta"]
    ramps = sorted({r["ramp_s"] for r in capture})
    panels = len(ramps) + (1 if stealthy else 0)
    fig, axes = plt.subplots(1, panels, figsize=(4.4 * panels + 1, 4.4), squeeze=False)
    ref = np.asarray(res["delays"][0]["delays_steps"], dtype=float)
    for ax, ramp in zip(axes[0], ramps):
        for j, r in enumerate([None, *(r for r in capture if r["ramp_s"] == ramp)]):
            d = ref if r is None else np.asarray(r["delays_steps"], dtype=float)
            if not d.size:
                continue
            t = np.sort(d[d >= 0] * m["dt"])
            y = np.arange(1, t.size + 1) / d.size
            never = 1 - t.size / d.size
            if r is None:
                ax.step(
                    np.r_[0.0, t], np.r_[0.0, y], where="post", color="k", ls="--", label=f"no attack (never: {_pct(never, 0)})"
                )
            else:
                label = f"p at {r['capture_m']:g} m (never: {_pct(never, 0)})"
                ax.step(np.r_[0.0, t], np.r_[0.0, y], where="post", color=f"C{j - 1}", label=label)
        ax.set_xlabel("delay after zone entry (s)")
        ax.set_ylabel("share of zone passes detected")
        ax.set_ylim(0, 1.02)
        ax.set_title("capture, " + ("constant" if ramp == 0 else f"ramped over {ramp:g} s"))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1)
    if stealthy:
        ax = axes[0][-1]
        eps = sorted({r["eps"] for r in stealthy})
        biases = sorted({r["bias_m"] for r in stealthy})
        width = 0.8 / max(len(biases), 1)
        for j, b in enumerate(biases):
            for r in (r for r in stealthy if r["bias_m"] == b):
                x = eps.index(r["eps"]) + (j - (len(biases) - 1) / 2) * width
                peaks = np.asarray(r["S_over_h_first_stay_peaks"], dtype=float)
                jitter = np.random.default_rng(0).uniform(-0.3, 0.3, peaks.size) * width
                ax.plot(
                    x + jitter,
                    peaks,
                    "o",
                    ms=3,
                    color=f"C{j}",
                    alpha=0.5,
                    zorder=2,
                    label=f"target |d| = {b:g} m" if r["eps"] == eps[0] else None,
                )
        for i, e in enumerate(eps):
            ax.plot(
                [i - 0.45, i + 0.45], [1 - e, 1 - e], "--", color="k", lw=0.8, zorder=1, label="level 1 - eps" if i == 0 else None
            )
        ax.axhline(1.0, color="tab:red", lw=1, label="alarm threshold h")
        ax.set_xticks(range(len(eps)), [f"{e:g}" for e in eps])
        ax.set_xlabel("stealth margin eps")
        ax.set_ylabel("largest S_k / h in the first stay (one dot a pass)")
        ax.set_ylim(0, 1.1)
        ax.set_title("stealthy: S_k held under h in the first stay")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, markerscale=2)
    fig.suptitle(f"Bias laws beyond the offset: detection by the live CUSUM ({m['seeds']} seeds a case)")
    fig.tight_layout()
    fig.savefig(out / "fig_bias_laws.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return ["fig_bias_laws.png"]


def stealthy_figure(res: dict, out: Path) -> list[str]:
    """The stealthy attacker's error at the exit against ``eps``, and its median growth after entry."""
    rows = [r for r in res.get("stealthy_error") or [] if "error_at_exit_m" in r and r["error_at_exit_m"]["median"] is not None]
    if not rows:
        return []
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(14, 4.8))
    biases = sorted({r["bias_m"] for r in rows})
    for j, b in enumerate(biases):
        rs = sorted((r for r in rows if r["bias_m"] == b), key=lambda r: r["eps"])
        eps = np.array([r["eps"] for r in rs])
        for key, style, what in (("error_at_exit_m", "-o", "at exit"), ("max_error_in_stay_m", "--s", "largest in the stay")):
            med = np.array([r[key]["median"] for r in rs], dtype=float)
            lo = med - np.array([r[key]["q1"] for r in rs], dtype=float)
            hi = np.array([r[key]["q3"] for r in rs], dtype=float) - med
            a1.errorbar(eps, med, yerr=[lo, hi], fmt=style, ms=4, capsize=3, color=f"C{j}", label=f"target |d| = {b:g} m, {what}")
        shades = np.linspace(0.35, 1.0, len(rs))
        for shade, r in zip(shades, rs):
            y = np.array([np.nan if v is None else v for v in r["error_by_time_m"]], dtype=float)
            t = np.arange(y.size) * r["trace_dt_s"]
            a2.plot(t, y, color=plt.get_cmap("Blues" if j == 0 else "Oranges")(shade), label=f"|d| = {b:g} m, eps = {r['eps']:g}")
    zeta = rows[0]["zeta_m"][0]
    for ax in (a1, a2):
        ax.axhline(zeta, color="k", lw=0.8, ls=":", label=f"zeta = {zeta:g} m")
        ax.grid(alpha=0.3)
        _beside(ax, 7)
    a1.set_xscale("log")
    a1.set_xlabel("stealth margin eps (log)")
    a1.set_ylabel("true error ||r - r_hat|| (m): median, quartiles")
    a1.set_title("Error the stealthy attacker leaves, against eps (no alarm inside)")
    a2.set_xlabel("time since zone entry (s)")
    a2.set_ylabel("median true error ||r - r_hat|| (m)")
    a2.set_title("How fast it gets there (passes still in the zone)")
    fig.tight_layout()
    fig.savefig(out / "fig_stealthy_error.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return ["fig_stealthy_error.png"]


def cost_figure(res: dict, out: Path) -> list[str]:
    """The paired differences of ``bilevel``'s missions, live monitor minus the alarm off."""
    c = res.get("false_alarm_cost") or {}
    if not c.get("seeds"):
        return []
    plt = _plt()
    measures = [(d["measure"], d["label"]) for d in c["differences"] if d["group"] == "all"]
    escaped = np.asarray(c["pairs"]["escaped"], dtype=bool)
    fig, axes = plt.subplots(1, len(measures), figsize=(4.6 * len(measures), 4.4), squeeze=False)
    rng = np.random.default_rng(0)
    for ax, (key, label) in zip(axes[0], measures):
        pairs = np.array([[np.nan if v is None else v for v in p] for p in c["pairs"][key]], dtype=float)
        diff = pairs[:, 0] - pairs[:, 1]
        for i, (group, keep, color) in enumerate((("needless escape", escaped, "tab:red"), ("no escape", ~escaped, "tab:blue"))):
            d = diff[keep & np.isfinite(diff)]
            ax.plot(
                i + rng.uniform(-0.25, 0.25, d.size), d, ".", ms=3, alpha=0.5, color=color, label=f"{group} ({d.size} missions)"
            )
            (row,) = [r for r in c["differences"] if r["group"] == group and r["measure"] == key]
            if row["median"] is not None and row["median_ci"][0] is not None:
                ax.errorbar(
                    i + 0.35,
                    row["median"],
                    yerr=[[row["median"] - row["median_ci"][0]], [row["median_ci"][1] - row["median"]]],
                    fmt="D",
                    color="k",
                    capsize=4,
                    ms=5,
                    label="median, 95 % bootstrap" if i == 0 else None,
                )
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xticks([0, 1], ["needless escape", "no escape"])
        ax.set_ylabel(f"live - alarm off: {label}")
        ax.set_title(label.split(" (")[0].capitalize())
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=1)
    fig.suptitle(f"What false alarms cost bilevel on attack-free paper missions (paired by seed, {c['seeds']} seeds)")
    fig.tight_layout()
    fig.savefig(out / "fig_false_alarm_cost.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return ["fig_false_alarm_cost.png"]


def stealthy_bilevel_markdown(res: dict) -> list[str]:
    """``bilevel`` against the stealthy attacker, per target bias."""
    monitors = (
        ("stealthy_bilevel", "paper's"),
        ("stealthy_bilevel_reacquire", "paper's, re-acquiring"),
        ("stealthy_bilevel_team", "team"),
    )
    rows = [(label, r) for key, label in monitors for r in res.get(key) or []]
    if not rows:
        return []
    eps = res["meta"].get("stealth_bilevel_eps")
    L = [
        f"**`bilevel` against the stealthy attacker** (eps = {_f(eps, 'g')}; the UAVs that met the zone; error: true "
        "||r - r_hat|| of the estimate it flies on; missions completed: every UAV arrived within max_steps; monitor: "
        "whose alarm gates GPS, the paper's with and without GPS re-acquisition (`reacquire_window` = 20 steps) or the "
        "team monitor's verdict)\n",
        "| monitor | target bias (m) | missions | completed | UAVs in the zone | knew the zone | arrived | alarm up at the end "
        "| largest error in the zone (m) | error at the end (m) | error at the end, UAVs not arrived (m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, r in rows:
        L.append(
            f"| {label} | {r['bias_m']:g} | {r['missions']} | {r['missions_completed']} | {r['uavs_in_zone']} | {r['knew_the_zone']} "
            f"| {r['arrived']} | {r['alarm_up_at_end']} | {_quart(r['max_error_in_zone_m'])} | {_quart(r['error_at_end_m'])} "
            f"| {_quart(r['error_at_end_lost_m'], '.0f')} |"
        )
    L.append("")
    return L
