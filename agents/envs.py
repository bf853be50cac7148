"""Training environments: the project's SB3 vector env seen through learning features, for the
end-to-end and the residual set-ups, with missions drawn from the training distribution."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

from agents.features import DIM, features
from uavspoof_env.config import random_scenario
from uavspoof_env.vector import UAVSpoofVecEnv

TRAIN_SEEDS = (0, 10**8)  # scenario seeds training may draw; the held-out suite uses others
RESIDUAL_SCALE = 0.3  # the residual correction is at most 30 % of the action range


def training_sampler(num_agents: int = 3):
    """Random missions for training: scenario seeds in ``TRAIN_SEEDS``."""

    def sample(rng: np.random.Generator):
        return random_scenario(int(rng.integers(*TRAIN_SEEDS)), num_agents=num_agents)

    return sample


class FeatureVecEnv(VecEnvWrapper):
    """Observations replaced by :func:`agents.features.features`. With ``residual`` the learned
    action is a 2-D acceleration correction: the UAV applies ``clip(a_base[:2] + RESIDUAL_SCALE a)``
    and the baseline's own coordination input ``a_base[2]``; ``a_base`` (the bi-level baseline's
    action) is appended to the features."""

    def __init__(self, venv: UAVSpoofVecEnv, residual: bool = False):
        self.residual = residual
        self.n_agents = venv.n_agents
        dim = DIM + (venv.action_space.shape[0] if residual else 0)
        act_space = spaces.Box(-1.0, 1.0, (2,), np.float32) if residual else venv.action_space
        super().__init__(venv, observation_space=spaces.Box(-np.inf, np.inf, (dim,), np.float32), action_space=act_space)
        self._raw = None
        self._base = None
        if residual:
            from agents.residual import BaselinePool

            self.pool = BaselinePool(venv)

    def _obs(self, raw: np.ndarray) -> np.ndarray:
        self._raw = raw
        feats = features(raw, self.n_agents, self.venv.config.max_degree)
        if not self.residual:
            return feats
        self._base = self.pool.act(raw)
        return np.concatenate([feats, self._base], axis=1).astype(np.float32)

    def reset(self):
        raw = self.venv.reset()
        if self.residual:
            self.pool.reset(np.arange(self.venv.n_worlds))
        return self._obs(raw)

    def step_async(self, actions):
        actions = np.asarray(actions, dtype=float)
        if self.residual:
            actions = residual_action(self._base, actions)
        self.venv.step_async(actions)

    def step_wait(self):
        raw, rew, dones, infos = self.venv.step_wait()
        if self.residual and dones.any():
            self.pool.reset(np.flatnonzero(dones.reshape(self.venv.n_worlds, -1).any(axis=1)))
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = features(
                infos[i]["terminal_observation"], self.n_agents, self.venv.config.max_degree
            )
            if self.residual:
                infos[i]["terminal_observation"] = np.concatenate([infos[i]["terminal_observation"], self._base[i]])
        return self._obs(raw), rew, dones, infos


def residual_action(base: np.ndarray, correction: np.ndarray) -> np.ndarray:
    """Baseline action with a bounded acceleration correction; coordination left to the baseline."""
    out = np.array(base, dtype=float, copy=True)
    out[:, :2] = np.clip(out[:, :2] + RESIDUAL_SCALE * np.clip(correction[:, :2], -1, 1), -1, 1)
    return out


def make_training_env(setup: str, n_worlds: int, seed: int, num_agents: int = 3) -> FeatureVecEnv:
    venv = UAVSpoofVecEnv(
        n_worlds=n_worlds,
        scenario="random",
        scenario_seed=seed,
        num_agents=num_agents,
        scenario_sampler=training_sampler(num_agents),
        seed=seed,
    )
    return FeatureVecEnv(venv, residual=setup == "residual")
