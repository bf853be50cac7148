"""The learning interface (``uav_spoof_v1``): the paper's environment as a MARL task of the usual shape.

:class:`LearningParallelEnv` (PettingZoo) wraps :class:`~uavspoof_env.views.pettingzoo_env.UAVSpoofParallelEnv` (the paper's
interface, which stays as it is) and changes what a learner sees, not the plant:

- **Decisions every few control periods.** Each :meth:`~LearningParallelEnv.step` holds the
  action for ``decision_interval`` control periods of the 10 Hz plant and monitor (fewer when the
  episode ends inside the interval), so the ``paper`` mission's 1,800 control periods are 360
  decisions at the default 5, within reach of a discount of 0.99.
- **Observations of order one, independent of the team size**: :func:`uavspoof_env.learning.features.features`
  (relative, scaled quantities computed from the on-board observation, clipped to [-10, 10]).
- **The coordination action centred**: ``z = rho (1 + a_z)``
  (:func:`~uavspoof_env.learning.batch.coordination_action`), so ``a_z = 0`` runs the virtual
  target at the mission's reference rate ``rho`` and ``a_z`` in [-1, 1] spans [0, 2 rho].
- **A bounded reward** that pays for what the paper scores, per control period and averaged over
  the interval (:class:`LearningReward`): progress ``min(Δs, rho) / rho`` in [0, 1]; minus the
  tracking error ``min(||g - r|| / track_scale, 1)``; minus the coordination error
  ``min(|sum_j (s_i - s_j)| / coord_scale, 1)``; minus 1 for every control period inside a known
  zone after the escape deadline; minus ``w_effort min(||u||^2 / u_max^2, 1)`` (0 by default);
  plus the approach term (the decrease of the tracking and coordination errors over the period,
  on the same scales: it telescopes over an episode and keeps a gradient where the saturated
  terms are flat); and, once, when the last UAV arrives, ``arrival_bonus max(0,
  1 - spread / spread_scale)`` to every UAV. A decision's reward lies in
  ``LearningReward.bounds`` plus that bonus.
- **Safety stays the separate cost**: ``infos[agent]["cost"]`` is the sum of the paper
  interface's cost over the interval (zone steps after the deadline plus estimation-error steps).

``infos[agent]`` is the paper interface's info of the last control period, with ``cost`` summed and
``control_periods`` (how many the decision held). The true state is in the infos for evaluation, as
in the paper interface; the features use only what the UAV has on board.

The same task over a batch of worlds, for vectorised learners, is
:class:`~uavspoof_env.learning.batch.LearningBatch` (its SB3 view
:class:`~uavspoof_env.learning.sb3_vector.LearningVecEnv`); :mod:`uavspoof_env.uav_spoof_v1` is the
versioned PettingZoo module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from uavspoof_env.learning.batch import (
    FEATURE_BOUND,
    check_decision_interval,
    coordination_action,
    errors,
    learning_config,
    period_reward,
)
from uavspoof_env.learning.features import DIM, features
from uavspoof_env.sim import actions as act
from uavspoof_env.views.pettingzoo_env import UAVSpoofParallelEnv


@dataclass(frozen=True)
class LearningReward:
    """Weights and scales of the learning reward (see the module docstring)."""

    w_progress: float = 1.0
    w_track: float = 0.5
    w_coord: float = 0.5
    w_zone: float = 1.0
    w_effort: float = 0.0  # weight of (||u|| / u_max)^2, in [0, 1]; 0 in the default task
    w_approach: float = 1.0  # weight of the decrease of the tracking and coordination errors (a telescoping term)
    track_scale: float = 20.0  # m of tracking error at which the tracking term saturates
    coord_scale: float = 0.01  # |disagreement| at which the coordination term saturates (1 % of the path)
    arrival_bonus: float = 10.0
    spread_scale: float = 2.0  # s of arrival spread at which the bonus reaches 0

    def __post_init__(self) -> None:
        for name, v in vars(self).items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise ValueError(f"LearningReward.{name}: must be a finite number >= 0, got {v!r}")
        for name in ("track_scale", "coord_scale", "spread_scale"):
            if getattr(self, name) <= 0:
                raise ValueError(f"LearningReward.{name}: must be > 0, got {getattr(self, name)!r}")

    @property
    def bounds(self) -> tuple[float, float]:
        """``(lowest, highest)`` reward of one control period without the approach term (which
        is bounded by how far the errors move in one period) and the arrival bonus."""
        return -(self.w_track + self.w_coord + self.w_zone + self.w_effort), self.w_progress

    def step_terms(
        self, ds, rho, track_error, disagreement, late_in_zone, effort=0.0, u_max=1.0, track_prev=None, disagreement_prev=None
    ):
        """The reward of one control period, before averaging over the decision (scalars or
        arrays that broadcast): progress ``min(max(ds, 0), rho) / rho``, minus the saturated
        tracking, coordination and effort (``effort = ||u||^2``) terms, minus ``w_zone`` for a
        late step inside a known zone, plus the approach term ``w_approach ((e_prev - e) /
        track_scale + (|c_prev| - |c|) / coord_scale)`` (tracking error ``e``, disagreement ``c``,
        before and after the period; given when ``track_prev`` is). The approach term telescopes
        over an episode (its sum is the errors' total decrease), and keeps a gradient where the
        saturated terms have none: a UAV far from its target is paid for flying back."""
        approach = 0.0
        if track_prev is not None:
            approach = self.w_approach * (
                (np.asarray(track_prev) - track_error) / self.track_scale
                + (np.abs(disagreement_prev) - np.abs(disagreement)) / self.coord_scale
            )
        return approach + (
            self.w_progress * np.minimum(np.maximum(ds, 0.0), rho) / rho
            - self.w_track * np.minimum(np.asarray(track_error) / self.track_scale, 1.0)
            - self.w_coord * np.minimum(np.abs(disagreement) / self.coord_scale, 1.0)
            - self.w_zone * np.asarray(late_in_zone)
            - self.w_effort * np.minimum(np.asarray(effort) / (u_max * u_max), 1.0)
        )

    def arrival(self, spread_s: float) -> float:
        """The one-off bonus when the last UAV arrives, for an arrival spread of ``spread_s``."""
        return self.arrival_bonus * max(0.0, 1.0 - spread_s / self.spread_scale)


class LearningParallelEnv(ParallelEnv):
    """The learning interface over the paper's PettingZoo environment (module docstring).

    ``scenario`` and ``**overrides`` as for :class:`~uavspoof_env.views.pettingzoo_env.UAVSpoofParallelEnv`;
    ``decision_interval`` control periods per decision (an int >= 1); ``reward`` a
    :class:`LearningReward`. ``coordination="policy"`` (default): the learner sets ``z``;
    ``"env"``: the paper's law Eq. (5) does, and the action is the acceleration only. Copies,
    pickles, reset arguments and ``close()`` as for the paper's environment.
    """

    metadata: dict[str, Any] = {
        "name": "uav_spoof_v1",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 2,  # a decision every 5 control periods of 0.1 s (the default decision interval)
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
        self.decision_interval = check_decision_interval(decision_interval)
        if reward is not None and not isinstance(reward, LearningReward):
            raise TypeError(f"reward: expected a LearningReward, got {reward!r}")
        self.par = UAVSpoofParallelEnv(learning_config(scenario, overrides), render_mode=render_mode)
        self.config = self.par.config
        self.reward_terms = reward or LearningReward()
        self.render_mode = render_mode
        self.possible_agents = list(self.par.possible_agents)
        self.agents: list[str] = []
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

    @property
    def closed(self) -> bool:
        return self.par.closed

    def step(self, actions: dict[str, Any]):
        self.par.check_open()
        if not self.agents:
            raise RuntimeError("step(): no episode running (not reset yet, or finished); call reset() first")
        dim = act.action_dim(self.config.coordination)
        a = act.from_dict(actions, self.possible_agents, dim)  # refused by agent name before any state changes
        a[:, :2] = np.clip(a[:, :2], -1.0, 1.0)
        if dim == 3:
            a[:, 2] = coordination_action(a[:, 2], self.config.rho, self.config.z_top)
        paper = dict(zip(self.possible_agents, a.astype(np.float32)))  # float32, as the paper interface's policies give them
        rt, dt, w = self.reward_terms, self.config.dt, self.par.world
        total = np.zeros(len(self.possible_agents))
        cost = dict.fromkeys(self.possible_agents, 0.0)
        periods = 0
        obs = self._raw
        for _ in range(self.decision_interval):
            before = (w.s.copy(), *errors(w))
            obs, _, term, trunc, infos = self.par.step(paper)
            periods += 1
            late = np.array([[infos[ag]["cost_zone"] for ag in self.possible_agents]])
            total += period_reward(rt, w, before, late, self.config.u_max)[0]
            for ag in self.possible_agents:
                cost[ag] += float(infos[ag]["cost"])
            if not self.par.agents:
                break
        done = not self.par.agents
        rewards = {ag: float(total[i] / periods) for i, ag in enumerate(self.possible_agents)}
        if any(term.values()):
            steps = [infos[ag]["arrival_step"] for ag in self.possible_agents]
            bonus = rt.arrival((max(steps) - min(steps)) * dt)
            rewards = {ag: r + bonus for ag, r in rewards.items()}
        for ag in self.possible_agents:
            infos[ag] = dict(infos[ag], cost=cost[ag], control_periods=periods)
        self._raw = obs
        terminations = {ag: bool(term[ag]) for ag in self.agents}
        truncations = {ag: bool(trunc[ag]) for ag in self.agents}
        infos = {ag: infos[ag] for ag in self.agents}
        rewards = {ag: rewards[ag] for ag in self.agents}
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
