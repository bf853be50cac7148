"""A training env whose reward is the learner's gain over the bi-level baseline on the same mission.

Over the baseline (the residual, shielded and engaged set-ups) most of an episode's reward is the
baseline's own: with the engaged set-up the flight is ``bilevel``'s, bit for bit, until a UAV
meets a zone, and the engaged periods are a few hundred control periods of about 2,000. The
return's variance from one mission to the next then swamps what the correction changes.
:class:`PairedVecEnv` flies, at every reset, the baseline alone on the same mission with the same
noise (a twin world: every world has its own noise generator, reseeded for each mission) and pays
each decision its reward less the twin's at the same decision; at the episode's end it takes off
the twin's rewards still to come. An episode's return is then the learner's return less the
baseline's on that mission, exactly, and it is zero wherever the correction has changed nothing.
The subtracted rewards do not depend on the learner's actions (a control variate, in the
terminology of variance reduction), so the undiscounted objective keeps its maximiser; with
discounting the only difference is where the twin's remainder is taken off.

With the escape-structured set-up (:mod:`uavspoof_env.agents.escape_structured`) the learner's
worlds are an :class:`~uavspoof_env.agents.escape_structured.EscapeBatch`, the twin the same
baseline flown alone, and ``info["corrected"]`` marks the decisions where a UAV was engaged.

Training only: no evaluation flies this env, and a trained model runs as any other
(``uavspoof_env.agents.load_policy``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavspoof_env.agents.envs import TRAIN_SEEDS
from uavspoof_env.agents.residual import OVER_BASELINE, SHIELD, STRUCTURED, BaselinePool, check_setup
from uavspoof_env.config import random_scenario
from uavspoof_env.learning import LearningReward
from uavspoof_env.learning.batch import LearningBatch
from uavspoof_env.learning.sb3_vector import LearningVecEnv
from uavspoof_env.sim.world import RSS_STREAM


class PairedVecEnv(LearningVecEnv):
    """The learning interface over the baseline (``setup`` one of the set-ups that fly it) on random
    training missions of ``num_agents`` UAVs whose bias ramps in with probability
    ``ramp_probability`` (default: the random generator's, as for every set-up); rewards are
    paired differences against the baseline alone (module docstring). ``info["baseline_reward"]``
    holds what was taken off, ``info["corrected"]`` whether the correction acted in any control
    period of the decision (with the engaged set-up, where the baseline's safety level was engaged
    in one), since a correction in any of them changes the flight. Its missions and noise come
    from ``seed``."""

    def __init__(
        self,
        setup: str = "engaged",
        n_worlds: int = 16,
        seed: int = 0,
        num_agents: int = 3,
        decision_interval: int = 5,
        reward: LearningReward | None = None,
        ramp_probability: float | None = None,
        structure: Any = None,
    ):
        if check_setup(setup) not in OVER_BASELINE:
            raise ValueError(f"setup: the paired reward needs a set-up over the baseline, one of {OVER_BASELINE}, got {setup!r}")
        if ramp_probability is not None and not 0.0 <= ramp_probability <= 1.0:
            raise ValueError(f"ramp_probability: a probability in [0, 1], got {ramp_probability!r}")
        # the random generator's own share unless one is given (that of every set-up's missions)
        self._mission_options: dict[str, Any] = {} if ramp_probability is None else {"ramp_probability": float(ramp_probability)}
        self._pending: list[Any] = []  # the missions the next reset_worlds starts, in order
        self._draws = np.random.default_rng(seed)
        options: dict[str, Any] = dict(
            decision_interval=decision_interval,
            reward=reward,
            scenario_seed=seed,
            num_agents=num_agents,
            coordination="policy",
            autoreset=False,
        )
        twin: dict[str, Any] = dict(options, base=BaselinePool, shield=SHIELD.get(setup, False))
        if setup in STRUCTURED:  # the learner's worlds set bilevel's escape decisions (LearningVecEnv's build, on its batch)
            from gymnasium import spaces

            from uavspoof_env.agents.escape_structured import EscapeBatch

            self.batch = b = EscapeBatch(n_worlds, "random", self._next, structure=structure, **options)
            self.worlds = b.batch
            self._open(spaces.Box(*b.observation_bounds(), dtype=np.float32), b.action_dim)
            twin["shield"] = False  # the twin: bilevel alone (a zero correction)
        else:
            super().__init__(n_worlds=n_worlds, scenario="random", scenario_sampler=self._next, **twin)
        self.world.seed(list(range(n_worlds)))  # one generator per world; each mission reseeds its own
        self._twin = LearningBatch(1, "random", self._next, **twin)
        self._twin.world.seed([0])
        self._baseline = [np.zeros((0, num_agents))] * n_worlds  # the twin's reward at each decision
        self._t = np.zeros(n_worlds, dtype=np.int64)
        self.noise_seeds = [0] * n_worlds  # each world's noise generator seed for its current mission

    def _next(self, rng: np.random.Generator):
        return self._pending.pop(0)

    @staticmethod
    def _reseed(world, e: int, noise: int) -> None:
        assert world.rngs is not None and world.rss_rngs is not None
        world.rngs[e] = np.random.default_rng(noise)
        world.rss_rngs[e] = np.random.default_rng([noise, RSS_STREAM])

    def _twin_rewards(self, mission, noise: int) -> np.ndarray:
        """The baseline alone on ``mission`` with noise ``noise``: its reward at every decision ``(T, N)``."""
        twin = self._twin
        self._reseed(twin.world, 0, noise)
        self._pending.append(mission)
        twin.reset_worlds([0])
        zeros, rewards = np.zeros((twin.num_envs, twin.action_dim)), []
        while True:
            out = twin.step(zeros)
            rewards.append(out["reward"][0])
            if out["terminated"][0] or out["truncated"][0]:
                return np.array(rewards)

    def _start(self, ids: np.ndarray) -> np.ndarray:
        """New missions in the worlds ``ids``; the features of every world."""
        draws = []
        for e in ids.tolist():
            mission = random_scenario(int(self._draws.integers(*TRAIN_SEEDS)), num_agents=self.n_agents, **self._mission_options)
            noise = int(self._draws.integers(2**63))
            self._reseed(self.world, e, noise)
            self.noise_seeds[e] = noise
            draws.append((e, mission, noise))
        self._pending.extend(m for _, m, _ in draws)
        features = self.batch.reset_worlds(ids)
        for e, mission, noise in draws:
            self._baseline[e] = self._twin_rewards(mission, noise)
            self._t[e] = 0
        return features

    def seed(self, seed: int | None = None):
        """Reseed the missions and their noise (the worlds keep a generator each)."""
        self._draws = np.random.default_rng(seed)
        return [seed] * self.num_envs

    def reset(self) -> np.ndarray:
        if self._seeds[0] is not None:
            self._draws = np.random.default_rng(self._seeds[0])
        self._reset_seeds()
        return self._start(np.arange(self.n_worlds))

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait(): no actions to step with; call step_async(actions) first")
        out = self.batch.step(self._actions)
        self._actions = None
        E, N = self.n_worlds, self.n_agents
        done = out["terminated"] | out["truncated"]
        taken = np.zeros((E, N))
        for e in range(E):
            b, t = self._baseline[e], int(self._t[e])
            taken[e] = b[t:].sum(axis=0) if done[e] else b[t] if t < len(b) else 0.0
            self._t[e] += 1
        reward = (out["reward"] - taken).reshape(-1).astype(np.float32)
        features = out["features"]
        infos = [
            {"cost": c, "cost_zone": z, "cost_estimation": est, "control_periods": p, "baseline_reward": r, "corrected": a}
            for c, z, est, p, r, a in zip(
                out["cost"].reshape(-1).tolist(),
                out["cost_zone"].reshape(-1).tolist(),
                out["cost_estimation"].reshape(-1).tolist(),
                np.repeat(out["control_periods"], N).tolist(),
                taken.reshape(-1).tolist(),
                out["corrected"].reshape(-1).tolist(),
            )
        ]
        ended = np.flatnonzero(done)
        if len(ended):
            last = features.reshape(E, N, -1)[ended].copy()
            features = self._start(ended)
            trunc = out["truncated"]
            for j, e in enumerate(ended.tolist()):
                for i in range(N):
                    infos[e * N + i]["terminal_observation"] = last[j, i]
                    infos[e * N + i]["TimeLimit.truncated"] = bool(trunc[e])
        return features, reward, np.repeat(done, N), infos

    # a checkpoint's part of this layer (uavspoof_env.agents.envs.training_env_state keeps the worlds and batches)
    _STATE = ("_draws", "_baseline", "_t", "noise_seeds", "_actions", "_seeds", "_options")

    def get_state(self) -> dict:
        return {k: getattr(self, k) for k in self._STATE}

    def set_state(self, state: dict) -> None:
        for k in self._STATE:
            setattr(self, k, state[k])


def paired_layer(env) -> PairedVecEnv | None:
    """The :class:`PairedVecEnv` inside a wrapped vector env, if there is one."""
    while env is not None and not isinstance(env, PairedVecEnv):
        env = getattr(env, "venv", None)
    return env


def corrected_only_callback():
    """An SB3 callback for PPO (built with ``normalize_advantage=False``) whose policy gradient
    comes only from the decisions where the correction acted (``info["corrected"]`` of
    :class:`PairedVecEnv`): once a rollout's advantages are computed, those decisions' are
    normalised among themselves and every other decision's is set to 0. With the engaged set-up a
    correction outside the engaged periods changes nothing, so its decisions' advantages are
    credit that leaked from later decisions; the value function still learns from every decision."""
    from stable_baselines3.common.callbacks import BaseCallback

    class CorrectedOnly(BaseCallback):
        model: Any  # an on-policy algorithm: it has a rollout buffer

        def _on_rollout_start(self) -> None:
            buf = self.model.rollout_buffer
            self.mask = np.zeros((buf.buffer_size, buf.n_envs), dtype=bool)

        def _on_step(self) -> bool:  # before the rollout buffer adds this step, at its position
            self.mask[self.model.rollout_buffer.pos] = [info["corrected"] for info in self.locals["infos"]]
            return True

        def _on_rollout_end(self) -> None:
            adv, m = self.model.rollout_buffer.advantages, self.mask
            if m.any():
                a = adv[m]
                adv[m] = (a - a.mean()) / (a.std() + 1e-8)
            adv[~m] = 0.0
            self.logger.record("paired/corrected_fraction", float(m.mean()))

    return CorrectedOnly()
