"""The learning interface: the paper's environment as a MARL task of the usual shape.

:class:`LearningParallelEnv` wraps :class:`~uavspoof_env.env.UAVSpoofParallelEnv` (the paper's
interface, which stays as it is) and changes what a learner sees, not the plant:

- **Decisions every few control periods.** Each :meth:`~LearningParallelEnv.step` holds the
  action for ``decision_interval`` control periods of the 10 Hz plant and monitor (fewer when the
  episode ends inside the interval), so the ``paper`` mission's 1,800 control periods are 360
  decisions at the default 5, within reach of a discount of 0.99.
- **Observations of order one, independent of the team size**: :func:`uavspoof_env.features.features`
  (relative, scaled quantities computed from the on-board observation, clipped to [-10, 10]).
- **The coordination action centred**: ``z_max = 2 rho`` (unless given), so ``a_z = 0`` runs the
  virtual target at the reference rate ``rho`` and ``a_z`` in [-1, 1] spans [0, 2 rho].
- **A bounded reward** that pays for what the paper scores, per control period and averaged over
  the interval (:class:`LearningReward`): progress ``min(Δs, rho) / rho`` in [0, 1]; minus the
  tracking error ``min(||g - r|| / track_scale, 1)``; minus the coordination error
  ``min(|sum_j (s_i - s_j)| / coord_scale, 1)``; minus 1 for every control period inside a known
  zone after the escape deadline; and, once, when the last UAV arrives, ``arrival_bonus max(0,
  1 - spread / spread_scale)`` to every UAV. A decision's reward lies in
  ``[-(w_track + w_coord + w_zone), w_progress]`` plus that bonus.
- **Safety stays the separate cost**: ``infos[agent]["cost"]`` is the sum of the paper
  interface's cost over the interval (zone steps after the deadline plus estimation-error steps).

``infos[agent]`` is the paper interface's info of the last control period, with ``cost`` summed and
``control_periods`` (how many the decision held). The true state is in the infos for evaluation, as
in the paper interface; the features use only what the UAV has on board.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from uavspoof_env.batch import scenario_config
from uavspoof_env.env import UAVSpoofParallelEnv
from uavspoof_env.features import DIM, features
from uavspoof_env.observation import config_layout

FEATURE_BOUND = 10.0  # features() clips to [-FEATURE_BOUND, FEATURE_BOUND]


@dataclass(frozen=True)
class LearningReward:
    """Weights and scales of the learning reward (see the module docstring)."""

    w_progress: float = 1.0
    w_track: float = 0.5
    w_coord: float = 0.5
    w_zone: float = 1.0
    track_scale: float = 20.0  # m of tracking error at which the tracking term saturates
    coord_scale: float = 0.01  # |disagreement| at which the coordination term saturates (1 % of the path)
    arrival_bonus: float = 10.0
    spread_scale: float = 2.0  # s of arrival spread at which the bonus reaches 0

    def __post_init__(self) -> None:
        for name, v in vars(self).items():
            if not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise ValueError(f"LearningReward.{name}: must be a finite number >= 0, got {v!r}")
        for name in ("track_scale", "coord_scale", "spread_scale"):
            if getattr(self, name) <= 0:
                raise ValueError(f"LearningReward.{name}: must be > 0, got {getattr(self, name)!r}")

    def step_terms(self, ds: float, rho: float, track_error: float, disagreement: float, late_in_zone: float) -> float:
        """The reward of one control period, before averaging over the decision."""
        return (
            self.w_progress * min(max(ds, 0.0), rho) / rho
            - self.w_track * min(track_error / self.track_scale, 1.0)
            - self.w_coord * min(abs(disagreement) / self.coord_scale, 1.0)
            - self.w_zone * late_in_zone
        )

    def arrival(self, spread_s: float) -> float:
        """The one-off bonus when the last UAV arrives, for an arrival spread of ``spread_s``."""
        return self.arrival_bonus * max(0.0, 1.0 - spread_s / self.spread_scale)


class LearningParallelEnv(ParallelEnv):
    """The learning interface over the paper's PettingZoo environment (module docstring).

    ``scenario`` and ``**overrides`` as for :class:`~uavspoof_env.env.UAVSpoofParallelEnv`;
    ``decision_interval`` control periods per decision (an int >= 1); ``reward`` a
    :class:`LearningReward`. Needs ``coordination="policy"`` (the learner sets ``z``).
    """

    metadata: dict[str, Any] = {
        "name": "uav_spoof_learning_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: Any = "paper",
        render_mode: str | None = None,
        decision_interval: int = 5,
        reward: LearningReward | None = None,
        **overrides: Any,
    ):
        if isinstance(decision_interval, bool) or not isinstance(decision_interval, (int, np.integer)) or decision_interval < 1:
            raise ValueError(f"decision_interval: must be an int >= 1, got {decision_interval!r}")
        if reward is not None and not isinstance(reward, LearningReward):
            raise TypeError(f"reward: expected a LearningReward, got {reward!r}")
        if overrides.get("coordination", "policy") != "policy":
            raise ValueError(
                f"coordination: the learning interface needs 'policy' (the learner sets z), got {overrides['coordination']!r}"
            )
        config = scenario_config(scenario, overrides)
        if "z_max" not in overrides:  # centre the coordination action on rho
            config = scenario_config(config, {"z_max": 2.0 * config.rho})
        self.par = UAVSpoofParallelEnv(config, render_mode=render_mode)
        self.config = self.par.config
        self.decision_interval = int(decision_interval)
        self.reward_terms = reward or LearningReward()
        self.render_mode = render_mode
        self.possible_agents = list(self.par.possible_agents)
        self.agents: list[str] = []
        self._layout = config_layout(self.config)
        self._obs_space = spaces.Box(-FEATURE_BOUND, FEATURE_BOUND, (DIM,), np.float32)
        self._act_space = self.par.action_space(self.possible_agents[0])

    def observation_space(self, agent: str) -> spaces.Box:
        self.par.observation_space(agent)  # an unknown agent is refused by name there
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self.par.action_space(agent)

    def _features(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        raw = np.stack([obs[a] for a in self.possible_agents])
        f = features(raw, self.config.num_agents, self.config.max_degree)
        return dict(zip(self.possible_agents, f))

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, infos = self.par.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        self._raw = obs
        return self._features(obs), infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step(): no episode running (not reset yet, or finished); call reset() first")
        lay, rt, rho, dt = self._layout, self.reward_terms, self.config.rho, self.config.dt
        total = dict.fromkeys(self.possible_agents, 0.0)
        cost = dict.fromkeys(self.possible_agents, 0.0)
        periods = 0
        obs, prev = self._raw, self._raw
        for _ in range(self.decision_interval):
            obs, _, term, trunc, infos = self.par.step(actions)  # refuses bad actions before any state changes
            periods += 1
            for a in self.possible_agents:
                info, o, p = infos[a], obs[a], prev[a]
                ds = float(o[lay["s"]][0] - p[lay["s"]][0])
                track = float(np.hypot(*(o[lay["target"]] - np.asarray(info["x"][:2]))))
                total[a] += rt.step_terms(ds, rho, track, float(o[lay["disagreement"]][0]), float(info["cost_zone"]))
                cost[a] += float(info["cost"])
            prev = obs
            if not self.par.agents:
                break
        done = not self.par.agents
        rewards = {a: total[a] / periods for a in self.possible_agents}
        ended = any(term.values())
        if ended:
            steps = [infos[a]["arrival_step"] for a in self.possible_agents]
            bonus = rt.arrival((max(steps) - min(steps)) * dt)
            rewards = {a: r + bonus for a, r in rewards.items()}
        for a in self.possible_agents:
            infos[a] = dict(infos[a], cost=cost[a], control_periods=periods)
        self._raw = obs
        terminations = {a: bool(term[a]) for a in self.agents}
        truncations = {a: bool(trunc[a]) for a in self.agents}
        infos = {a: infos[a] for a in self.agents}
        rewards = {a: rewards[a] for a in self.agents}
        if done:
            self.agents = []
        return self._features(obs), rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        return self.par.state()

    def render(self):
        return self.par.render()

    def close(self):
        self.par.close()


def parallel_env(scenario: Any = "paper", render_mode: str | None = None, **kwargs: Any) -> LearningParallelEnv:
    """The learning interface (:class:`LearningParallelEnv`) on ``scenario``."""
    return LearningParallelEnv(scenario, render_mode=render_mode, **kwargs)
