"""PPO-Lagrangian on the environment's safety cost, around stable-baselines3.

The constrained problem is ``max_pi J_r(pi)`` subject to ``J_c(pi) <= d``, with ``J_c`` the
expected episodic cost (``info["cost"]`` summed over an episode: zone steps after the escape
deadline plus steps with an estimation error above ``zeta``) and ``d`` the budget. Its
Lagrangian relaxation ``min_{lambda >= 0} max_pi J_r - lambda (J_c - d)`` is solved by
alternating: PPO maximises the shaped reward ``(r - lambda c) / (1 + lambda)`` for a fixed
``lambda`` during one rollout, then ``lambda`` moves by a PID step on the constraint violation
``J_c - d`` measured on the episodes that rollout finished.

The PID form is that of Stooke, Achiam and Abbeel (ICML 2020); with ``kp = kd = 0`` it is
plain dual (gradient) ascent, ``lambda <- clip(lambda + ki (J_c - d), 0, lambda_max)``. The
bound matters where the budget is below the cost the policy can reach: there the violation never
changes sign and an unbounded ``lambda`` grows every rollout until the reward is lost in the cost
term. Dividing by ``1 + lambda`` keeps the shaped reward on the scale of ``r`` as ``lambda``
grows. One critic learns the value of the shaped reward; because ``lambda`` changes only
between rollouts, each rollout's advantages are those of one fixed Lagrangian.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper


@dataclass
class LagrangeMultiplier:
    """``lambda >= 0`` for ``J_c <= budget``, updated by :meth:`update` (PID Lagrangian).

    ``integral`` accumulates ``ki * (J_c - budget)`` and is kept in ``[0, max_value]``
    (anti-windup both ways: above the cap it would hold ``lambda`` there for as many rollouts as
    it took to wind up once the cost falls), the derivative term acts only on a rising cost, and
    ``lambda = kp e + integral + kd max(0, J_c - J_c_prev)`` clipped to ``[0, max_value]``
    (``lambda_max`` of :func:`uavspoof_env.agents.train.train`).
    """

    budget: float
    ki: float = 0.05
    kp: float = 0.0
    kd: float = 0.0
    value: float = 0.0
    max_value: float = 100.0  # uavspoof_env.agents.train.LAMBDA_MAX
    integral: float = field(init=False)
    previous_cost: float | None = field(default=None, init=False)
    history: list[tuple[float, float]] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        for name in ("budget", "ki", "kp", "kd", "value", "max_value"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"LagrangeMultiplier.{name}: must be a finite number >= 0, got {v!r}")
        if self.value > self.max_value:
            raise ValueError(f"LagrangeMultiplier.value: must be at most max_value={self.max_value!r}, got {self.value!r}")
        self.integral = float(self.value)

    def update(self, episode_cost: float) -> float:
        """One step on the measured mean episodic cost ``J_c``; returns the new ``lambda``."""
        if not math.isfinite(episode_cost):
            raise ValueError(f"LagrangeMultiplier.update: episode_cost must be finite, got {episode_cost!r}")
        error = episode_cost - self.budget
        self.integral = min(self.max_value, max(0.0, self.integral + self.ki * error))
        rise = 0.0 if self.previous_cost is None else max(0.0, episode_cost - self.previous_cost)
        self.previous_cost = episode_cost
        self.value = float(min(self.max_value, max(0.0, self.kp * error + self.integral + self.kd * rise)))
        self.history.append((episode_cost, self.value))
        return self.value

    def shape(self, reward: np.ndarray, cost: np.ndarray) -> np.ndarray:
        """The shaped reward ``(r - lambda c) / (1 + lambda)``."""
        return (reward - self.value * cost) / (1.0 + self.value)


class LagrangianVecEnv(VecEnvWrapper):
    """An SB3 vector env whose rewards are shaped by ``multiplier``, reading each sub-env's
    ``info["cost"]``; it keeps every sub-env's running episode cost and returns the costs of the
    episodes that ended since the last :meth:`pop_episode_costs`."""

    def __init__(self, venv, multiplier: LagrangeMultiplier):
        super().__init__(venv)
        self.multiplier = multiplier
        self._running = np.zeros(self.num_envs)
        self._finished: list[float] = []

    def reset(self):
        self._running[:] = 0.0
        return self.venv.reset()

    def step_wait(self):
        obs, reward, dones, infos = self.venv.step_wait()
        cost = np.array([float(info.get("cost", 0.0)) for info in infos])
        self._running += cost
        for i in np.flatnonzero(dones):
            self._finished.append(float(self._running[i]))
            self._running[i] = 0.0
        for info, r in zip(infos, reward):
            info["reward_unshaped"] = float(r)
        return obs, self.multiplier.shape(np.asarray(reward, dtype=float), cost).astype(np.float32), dones, infos

    def pop_episode_costs(self) -> list[float]:
        out, self._finished = self._finished, []
        return out


class LagrangianCallback(BaseCallback):
    """Updates the multiplier of a :class:`LagrangianVecEnv` at the end of every rollout from
    the mean cost of the episodes finished in it (no update when none finished), and logs
    ``lagrangian/lambda`` and ``lagrangian/episode_cost``."""

    def __init__(self, env: LagrangianVecEnv, verbose: int = 0):
        super().__init__(verbose)
        self.lagrangian_env = env

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        costs = self.lagrangian_env.pop_episode_costs()
        m = self.lagrangian_env.multiplier
        if costs:
            m.update(float(np.mean(costs)))
            self.logger.record("lagrangian/episode_cost", float(np.mean(costs)))
        self.logger.record("lagrangian/lambda", m.value)
