"""Frames a reader can read (a legend off the data, the alarm in words) and one call from an
episode to a GIF; MP4 is refused, before anything is flown, without the video extra."""

import sys

import numpy as np
import pytest
from PIL import Image

from uavspoof_env import uav_spoof_v0
from uavspoof_env.render import Renderer, alarm_words, save_episode


def test_alarm_in_words():
    assert alarm_words(np.zeros(3, bool)) == "none"
    assert alarm_words(np.array([False, True, True])) == "uav_1, uav_2"
    assert alarm_words(np.ones(7, bool), most=2) == "uav_0, uav_1 and 5 more"


def test_the_legend_is_beside_the_data_and_the_title_says_the_alarm():
    env = uav_spoof_v0.parallel_env(scenario="paper")
    env.reset(seed=0)
    r = Renderer(env.world)
    try:
        frame = r.draw()
        assert frame is not None and frame.shape == (480, 640, 3)
        assert r.ax.get_title().endswith("alarm: none")
        labels = [t.get_text() for t in r.ax.get_legend().get_texts()]
        assert labels[:3] == ["uav_0", "uav_1", "uav_2"] and "spoofer zone" in labels and "on-board estimate" in labels
        assert r.ax.get_legend().get_window_extent().x0 >= r.ax.get_window_extent().x1
    finally:
        r.close()
        env.close()


def test_an_episode_becomes_a_gif(tmp_path):
    env = uav_spoof_v0.parallel_env(scenario="paper")
    path = tmp_path / "episode.gif"
    n = save_episode(env, "pd_only", path, seed=3, max_steps=5, every=2, fps=5)
    assert n == 4  # the reset, steps 2 and 4, and the last step
    with Image.open(path) as gif:
        assert gif.n_frames == 4 and gif.size == (640, 480)
    env.close()


def test_mp4_without_the_video_extra_is_refused_before_flying(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio", None)
    env = uav_spoof_v0.parallel_env(scenario="paper")
    with pytest.raises(ImportError, match=r"video extra.*\[video\]"):
        save_episode(env, "pd_only", tmp_path / "episode.mp4", seed=0)
    assert not env.agents and not (tmp_path / "episode.mp4").exists()
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        save_episode(env, "pd_only", tmp_path / "episode.avi", seed=0)
