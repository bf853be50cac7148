"""The figures of the paper's simulation section, from traced episodes (PNG).

The UAVs are named as the environment names its agents (``uav_0``, ``uav_1``, ...), in every
figure, and the legends stand beside the axes, never over the data."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavspoof_env import make_scenario
from uavspoof_env.core import bezier
from uavspoof_env.core.detector import cusum_threshold

COLORS = ("tab:blue", "tab:orange", "tab:green")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _paths(ax, ctrl, points=False):
    s = np.linspace(0, 1, 300)
    for i, c in enumerate(ctrl):
        p = bezier.point(c, s)
        ax.plot(p[:, 0], p[:, 1], ":", color=COLORS[i], lw=1, label=f"path of uav_{i}")
        if points:
            ax.plot(c[:, 0], c[:, 1], "o", color=COLORS[i], ms=5, label=f"control points of uav_{i}'s path")


def _zone(ax, plt, r, center=(200.0, 200.0)):
    """The zone filled under the data and outlined over it, so that a small one stays visible."""
    if r > 0:
        ax.add_patch(plt.Circle(center, r, color="lightblue", alpha=0.5, zorder=0, label="spoofed zone (radius r_effect)"))
        ax.add_patch(plt.Circle(center, r, fill=False, edgecolor="steelblue", lw=1, zorder=3))
        ax.plot(*center, "k^", ms=7, label="attacker x^a")


def _legend_beside(ax, fontsize=7):
    ax.legend(fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)


def _xy_axes(ax):
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _trajectory(ax, plt, res, ctrl, title, legend=True):
    """Solid: true trajectories; dashed: the estimate the policy flies on; markers: detection
    (k_a) and the true exit from the zone of each attacked UAV."""
    _flown(ax, plt, res, ctrl)
    _xy_axes(ax)
    ax.set_title(title, fontsize=9)
    if legend:
        _legend_beside(ax)


def _flown(ax, plt, res, ctrl):
    tr = res["trace"]
    x, x_hat = tr["x"], tr[res["attacked"][0]["estimate"] if res["attacked"] else "x_hat"]
    _paths(ax, ctrl)
    _zone(ax, plt, res["r_effect"])
    attacked = {int(a["agent"].split("_")[1]): a for a in res["attacked"] if a["k_a"] >= 0}
    for i in range(x.shape[1]):
        tag = " (attacked)" if i in attacked else ""
        ax.plot(x[:, i, 0], x[:, i, 1], "-", color=COLORS[i], lw=1.5, label=f"uav_{i} true{tag}")
        if i in attacked:
            ax.plot(x_hat[:, i, 0], x_hat[:, i, 1], "--", color=COLORS[i], lw=1, label=f"uav_{i} estimate")
            a = attacked[i]
            k_a, k_out = a["k_a"], a["exit_step"]
            ax.plot(*x[k_a, i, :2], "kx", ms=8, mew=2, label="detection (k_a)")
            if 0 <= k_out < len(x):
                ax.plot(*x[k_out, i, :2], "ko", mfc="none", ms=8, label="true exit from the zone")


def _zoom(ax, plt, res, ctrl, half=45.0, center=(200.0, 200.0)):
    """An inset of the zone and its surroundings (``half`` m each side), for a zone too small to
    read at the scale of the paths."""
    inset = ax.inset_axes([0.56, 0.06, 0.3, 0.3])
    _flown(inset, plt, res, ctrl)
    inset.set_xlim(center[0] - half, center[0] + half)
    inset.set_ylim(center[1] - half, center[1] + half)
    inset.set_aspect("equal")
    inset.tick_params(labelsize=6)
    ax.indicate_inset_zoom(inset, edgecolor="0.4")


def write_all(traces: dict, out: Path) -> None:
    plt = _plt()
    cfg = make_scenario("paper")
    ctrl = np.asarray(cfg.control_points)
    dt = cfg.dt

    fig, ax = plt.subplots(figsize=(5, 5))
    _paths(ax, ctrl, points=True)
    _xy_axes(ax)
    ax.set_title("Bezier paths and control points (Table 1)")
    _legend_beside(ax, fontsize=8)
    fig.savefig(out / "fig_bezier_paths.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    res = traces["trace/bilevel/no_attack"]
    x, s = res["trace"]["x"], res["trace"]["s"]
    fig, ax = plt.subplots(figsize=(5, 5))
    _paths(ax, ctrl)
    for i in range(3):
        ax.plot(x[:, i, 0], x[:, i, 1], "-", color=COLORS[i], lw=1.5, label=f"uav_{i} true trajectory")
    for n, level in enumerate(np.linspace(0.1, 0.9, 9)):
        rows = [int(np.argmax(s[:, i] >= level)) for i in range(3)]
        pts = np.array([x[rows[i], i, :2] for i in range(3)])
        ax.plot(pts[:, 0], pts[:, 1], "k:", lw=0.8)
        ax.plot(pts[:, 0], pts[:, 1], "kh", ms=5, label="UAVs when s_i = 0.1, 0.2, ..., 0.9" if n == 0 else None)
    _xy_axes(ax)
    ax.set_title("Path following, no attack; hexagons join equal coordination states", fontsize=9)
    _legend_beside(ax)
    fig.savefig(out / "fig_path_following.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    res = traces["trace/bilevel/r30"]
    tr = res["trace"]
    t = np.arange(1, len(tr["S"]) + 1) * dt
    att = res["attacked"][0]
    i = int(att["agent"].split("_")[1])
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot(t, tr["d_hat"][:, i, 0], lw=0.8, label="d_hat x")
    ax.plot(t, tr["d_hat"][:, i, 1], lw=0.8, label="d_hat y")
    ax.plot(t, tr["d"][:, i, 0], "k--", lw=1, label="true bias d_k (x = y)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("attack estimate (m)")
    ax.set_title(f"Attack estimate d_hat_k (Eq. (9)), uav_{i}, r_effect = 30")
    _legend_beside(ax, fontsize=8)
    fig.savefig(out / "fig_attack_estimate.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3))
    ax.semilogy(t, np.maximum(tr["S"][:, i], 1e-2), lw=0.8, label="S_k")
    ax.axhline(cusum_threshold(cfg.alpha, cfg.delta), color="r", ls="--", label="chi2_2(0.01)/(1-0.15) = 10.84")
    ax.axvline(att["k_a"] * dt, color="k", ls=":", lw=0.8, label="k_a")
    ax.axvline(att["deadline_step"] * dt, color="k", ls="-.", lw=0.8, label="k_a + k_esc")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("S_k (dimensionless, log scale)")
    ax.set_title(f"CUSUM detector state (Eq. (11)) of uav_{i} against its threshold (Eq. (12))")
    _legend_beside(ax, fontsize=8)
    fig.savefig(out / "fig_cusum.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 5))
    _trajectory(ax, plt, res, ctrl, "bilevel, attacker at [200, 200], r_effect = 30")
    fig.savefig(out / "fig_attack_trajectory_r30.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, axes = plt.subplots(1, 4, figsize=(16, 4.5))
    for ax, r in zip(axes, (15, 50, 60, 70)):
        rec = traces[f"trace/bilevel/r{r}"]
        _trajectory(ax, plt, rec, ctrl, f"r_effect = {r} m", legend=False)
        if r < 30:
            _zoom(ax, plt, rec, ctrl)
    fig.suptitle("bilevel against a spoofer at [200, 200] of four zone radii (the r_effect = 15 m zone enlarged)", fontsize=11)
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=6, fontsize=8, bbox_to_anchor=(0.5, -0.1))
    fig.savefig(out / "fig_radii.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3))
    for key, label in (
        ("trace/pd_only/r30", "pd_only (trusts GPS)"),
        ("trace/pd_detect/r30", "pd_detect (no ESC)"),
        ("trace/bilevel/r30", "bilevel"),
    ):
        tr = traces[key]["trace"]
        est = "x_hat_gps" if key.startswith("trace/pd_only") else "x_hat"  # the estimate each policy flies on
        err = np.linalg.norm(tr["x"][:, i, :2] - tr[est][:, i, :2], axis=1)
        ax.plot(np.arange(1, len(err) + 1) * dt, err, lw=0.9, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("||r - r_hat|| of the flown estimate (m)")
    ax.set_title(f"True position error of uav_{i}, r_effect = 30 (|d| = 14.1 m)")
    _legend_beside(ax, fontsize=8)
    fig.savefig(out / "fig_error_by_policy.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    tr = traces["trace/bilevel/paper_literal"]["trace"]
    fig, ax = plt.subplots(figsize=(7, 3))
    for j in range(3):
        ax.plot(np.arange(1, len(tr["s"]) + 1) * dt, tr["s"][:, j], color=COLORS[j], label=f"s of uav_{j}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("coordination state s_i (-)")
    ax.set_title("paper_literal: coordination states stall (rho / k_e = 0.167 m)")
    _legend_beside(ax, fontsize=8)
    fig.savefig(out / "fig_paper_literal.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
