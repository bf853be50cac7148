"""Matplotlib rendering (headless-safe): paths, true and estimated UAVs, virtual targets, the
spoofer's zone (red while any UAV's alarm is up)."""

from __future__ import annotations

import os

import numpy as np

from uavspoof_env.core import bezier

COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def _pyplot(human: bool):
    import matplotlib

    if not human or not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        matplotlib.use("Agg")  # no screen (or rgb_array): draw off-screen
    import matplotlib.pyplot as plt

    return plt


class Renderer:
    """Draws env 0 of a :class:`~uavspoof_env.world.World`."""

    def __init__(self, world, human: bool = False):
        self.world, self.human = world, human
        self.plt = _pyplot(human)
        self.fig, self.ax = self.plt.subplots(figsize=(6, 6), dpi=80)
        self._interactive = human and self.plt.get_backend().lower() != "agg"
        if self._interactive:
            self.plt.ion()

    def draw(self) -> np.ndarray | None:
        w, ax = self.world, self.ax
        ax.clear()
        s_grid = np.linspace(0, 1, 200)
        x, x_hat = w.x[0], w.x_hat[0]
        for i in range(w.N):
            col = COLORS[i % len(COLORS)]
            path = bezier.point(w.ctrl[0, i], s_grid)
            ax.plot(path[:, 0], path[:, 1], "--", color=col, lw=1, alpha=0.6)
            ax.plot(*x[i, :2], "o", color=col, ms=7)
            ax.plot(*x_hat[i, :2], "o", mfc="none", color=col, ms=11)
            ax.plot(*bezier.point(w.ctrl[0, i], w.s[0, i]), "x", color=col, ms=8)
        alarm = bool(w.alarm[0].any())
        zone = self.plt.Circle(w.attacker[0], w.r_effect[0], color="red" if alarm else "lightblue", alpha=0.3)
        ax.add_patch(zone)
        ax.plot(*w.attacker[0], "k^")
        ax.set_aspect("equal")
        ax.set_title(f"t = {w.k[0] * w.config.dt:6.1f} s   alarm: {np.flatnonzero(w.alarm[0]).tolist()}")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        self.fig.canvas.draw()
        if self._interactive:
            self.plt.pause(0.001)
            return None
        if self.human:
            return None
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self.plt.close(self.fig)
