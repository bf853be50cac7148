"""Matplotlib rendering (headless-safe): paths, true and estimated UAVs, virtual targets, the
spoofer's zone (red while any UAV's alarm is up), with a legend beside the plot and the alarm in
words in the title; :func:`save_episode` flies one episode and writes it as a GIF or an MP4.

>>> from uavspoof_env import uav_spoof_v0
>>> from uavspoof_env.render import save_episode
>>> save_episode(uav_spoof_v0.parallel_env(scenario="paper"), "bilevel", "results/episode.gif", seed=0)

GIF goes through Pillow (a matplotlib dependency); MP4 needs the ``video`` extra (imageio and
imageio-ffmpeg: ``pip install -e ".[video]"``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from uavspoof_env.core import bezier
from uavspoof_env.sim import kernel

COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
LEGEND_UAVS = len(COLORS)  # up to this many UAVs are named in the legend; beyond, the colours repeat
VIDEO_EXTRA = 'writing MP4 needs the video extra (imageio, imageio-ffmpeg): pip install -e ".[video]"'


def _pyplot(human: bool):
    import matplotlib

    if not human or not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        matplotlib.use("Agg")  # no screen (or rgb_array): draw off-screen
    import matplotlib.pyplot as plt

    return plt


def alarm_words(alarm: np.ndarray, names: list[str] | None = None, most: int = 4) -> str:
    """``"none"`` or the alarmed UAVs by name (``"uav_1, uav_2"``; beyond ``most``, ``"and 3 more"``)."""
    idx = np.flatnonzero(alarm)
    if idx.size == 0:
        return "none"
    named = [names[i] if names else f"uav_{i}" for i in idx[:most]]
    return ", ".join(named) + (f" and {idx.size - most} more" if idx.size > most else "")


class Renderer:
    """Draws env 0 of a :class:`~uavspoof_env.sim.world.World`: the plot on the left, the legend to its
    right (off the data, whatever the UAVs' positions)."""

    def __init__(self, world, human: bool = False):
        self.world, self.human = world, human
        self.plt = _pyplot(human)
        self.fig, self.ax = self.plt.subplots(figsize=(8, 6), dpi=80)  # 640 x 480: MP4 codecs take it as is
        self.fig.subplots_adjust(left=0.09, right=0.68, bottom=0.1, top=0.92)
        self.names = [f"uav_{i}" for i in range(world.N)]  # the environments' agent names
        self._interactive = human and self.plt.get_backend().lower() != "agg"
        if self._interactive:
            self.plt.ion()

    def _legend(self, alarm: bool) -> None:
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        n = self.world.N
        handles: list[Any] = [
            Line2D([], [], color=COLORS[i % len(COLORS)], marker="o", ls="--", lw=1, label=self.names[i])
            for i in range(min(n, LEGEND_UAVS))
        ]
        if n > LEGEND_UAVS:
            handles.append(Line2D([], [], ls="none", label=f"... {n} UAVs, colours repeat"))
        grey = "0.3"
        handles += [
            Line2D([], [], color=grey, marker="o", ls="none", label="true position"),
            Line2D([], [], color=grey, marker="o", mfc="none", ms=10, ls="none", label="on-board estimate"),
            Line2D([], [], color=grey, marker="x", ls="none", label="virtual target"),
            Line2D([], [], color=grey, ls="--", lw=1, label="path"),
            Line2D([], [], color="k", marker="^", ls="none", label="spoofer"),
            Patch(color="red" if alarm else "lightblue", alpha=0.3, label="spoofer zone" + (" (alarm)" if alarm else "")),
        ]
        self.ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.03, 1.0), borderaxespad=0.0, fontsize=9)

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
        centres = w.zone_centres[0]
        for j in np.flatnonzero(w.zones[0, :, kernel.Z_ON] > 0):  # every spoofer's zone, red while an alarm is up
            r = w.zones[0, j, kernel.Z_R_EFFECT]
            ax.add_patch(self.plt.Circle(centres[j], r, color="red" if alarm else "lightblue", alpha=0.3))
            ax.plot(*centres[j], "k^")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"t = {w.k[0] * w.config.dt:6.1f} s   alarm: {alarm_words(w.alarm[0], self.names)}")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        self._legend(alarm)
        self.fig.canvas.draw()
        if self._interactive:
            self.plt.pause(0.001)
            return None
        if self.human:
            return None
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self.plt.close(self.fig)


def _world_of(env: Any):
    """The batched world under a parallel env of this package (the paper's or the learning interface)."""
    for candidate in (env, getattr(env, "par", None), getattr(env, "unwrapped", None)):
        world = getattr(candidate, "world", None)
        if world is not None:
            return world
    raise TypeError(
        f"env: expected a parallel env of uavspoof_env (uav_spoof_v0 or uav_spoof_v1 .parallel_env), got {type(env).__name__}"
    )


def _actor(policy: Any, env: Any, seed: int | None) -> Callable[[dict], dict]:
    """``observations -> actions`` from a registered policy name, a Policy or a plain callable."""
    if isinstance(policy, str):
        from uavspoof_env import registry

        policy = registry.make_policy(policy, env)
    if hasattr(policy, "act"):
        if hasattr(policy, "reset"):
            policy.reset(seed)
        return policy.act
    if callable(policy):
        return policy
    raise TypeError(f"policy: expected a policy name, an object with act(observations) or a callable, got {policy!r}")


def _writer(path: Path) -> Callable[[list[np.ndarray], float], None]:
    """The function that writes frames to ``path`` at ``fps``, checked before any step is flown."""
    suffix = path.suffix.lower()
    if suffix == ".gif":
        from PIL import Image

        def gif(frames: list[np.ndarray], fps: float) -> None:
            images = [Image.fromarray(f) for f in frames]
            images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)

        return gif
    if suffix == ".mp4":
        try:
            import imageio.v2 as imageio
            import imageio_ffmpeg  # noqa: F401  (the ffmpeg binary imageio writes MP4 with)
        except ImportError as err:
            raise ImportError(VIDEO_EXTRA) from err

        def mp4(frames: list[np.ndarray], fps: float) -> None:
            imageio.mimwrite(path, frames, fps=fps, macro_block_size=16)

        return mp4
    raise ValueError(f"path: expected a .gif or .mp4 file, got {str(path)!r}")


def save_episode(
    env: Any,
    policy: Any,
    path: str | os.PathLike,
    *,
    seed: int | None = None,
    max_steps: int | None = None,
    every: int = 10,
    fps: float = 10.0,
) -> int:
    """Fly one episode of ``env`` with ``policy`` and write every ``every``-th step (and the last) as
    a frame of ``path`` (its folder made if missing): ``.gif`` (Pillow) or ``.mp4`` (the ``video`` extra; refused before flying
    without it). Returns the number of frames.

    ``env`` is a parallel env of this package (``uav_spoof_v0`` or ``uav_spoof_v1``, any
    ``render_mode``: the frames are drawn off-screen); ``policy`` a registered name (``"bilevel"``),
    an object with ``act(observations)`` (and ``reset(seed)``, called with ``seed``) or a callable
    ``observations -> actions``. ``max_steps`` stops early; with ``every=10`` and ``fps=10`` a
    ``dt = 0.1`` s episode plays ten times faster than flown.
    """
    if every < 1 or fps <= 0:
        raise ValueError(f"every: expected >= 1 and fps > 0, got every={every}, fps={fps}")
    path = Path(path)
    write = _writer(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    renderer = Renderer(_world_of(env))
    try:
        obs, _ = env.reset(seed=seed)
        act = _actor(policy, env, seed)
        frames = [renderer.draw()]
        steps = 0
        while env.agents and (max_steps is None or steps < max_steps):
            obs, *_ = env.step(act(obs))
            steps += 1
            if steps % every == 0:
                frames.append(renderer.draw())
        if steps % every:
            frames.append(renderer.draw())
    finally:
        renderer.close()
    write([f for f in frames if f is not None], fps)
    return len(frames)
