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

    venv: UAVSpoofVecEnv  # what it wraps (VecEnvWrapper types it as any VecEnv)

    def __init__(self, venv: UAVSpoofVecEnv, residual: bool = False):
        self.residual = residual
        self.n_agents = venv.n_agents
        dim = DIM + (venv.batch.action_dim if residual else 0)
        act_space = spaces.Box(-1.0, 1.0, (2,), np.float32) if residual else venv.action_space
        super().__init__(venv, observation_space=spaces.Box(-np.inf, np.inf, (dim,), np.float32), action_space=act_space)
        self._raw: np.ndarray | None = None
        self._base: np.ndarray | None = None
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
            assert self._base is not None  # set by reset() and every step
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
                assert self._base is not None
                infos[i]["terminal_observation"] = np.concatenate([infos[i]["terminal_observation"], self._base[i]])
        return self._obs(raw), rew, dones, infos


def residual_action(base: np.ndarray, correction: np.ndarray) -> np.ndarray:
    """Baseline action with a bounded acceleration correction; coordination left to the baseline."""
    out = np.array(base, dtype=float, copy=True)
    out[:, :2] = np.clip(out[:, :2] + RESIDUAL_SCALE * np.clip(correction[:, :2], -1, 1), -1, 1)
    return out


# what each layer of the training stack changes as it runs (its other attributes are settings)
_LAYER_STATE = {
    "VecNormalize": ("obs_rms", "ret_rms", "returns", "old_obs", "old_reward"),
    "VecMonitor": ("episode_returns", "episode_lengths", "episode_count"),
    "FeatureVecEnv": ("_raw", "_base"),
    "UAVSpoofVecEnv": ("_actions", "_seeds", "_options"),
}
_WORLD_NOT_STATE = ("_pool", "_obs_pool", "_out_pool")  # its threads and scratch buffers


def training_env_state(env) -> list[dict]:
    """The running state of a training env stack (``VecNormalize(VecMonitor(FeatureVecEnv))`` or
    any part of it), outermost layer first, for a checkpoint: with :func:`set_training_env_state`
    on a freshly built stack, it steps on exactly as the saved one would. Picklable."""
    layers = []
    while env is not None:
        state = {k: v for k, v in vars(env).items() if k in _LAYER_STATE.get(type(env).__name__, ())}
        if isinstance(env, UAVSpoofVecEnv):  # the batch and its world: every attribute but the few below
            state["batch"] = {k: v for k, v in vars(env.batch).items() if k not in ("world", "sampler")}
            state["world"] = {k: v for k, v in vars(env.world).items() if k not in _WORLD_NOT_STATE}
        if isinstance(env, FeatureVecEnv) and env.residual:
            state["baselines"] = env.pool.get_state()
        layers.append(state)
        env = getattr(env, "venv", None)
    return layers


def set_training_env_state(env, layers: list[dict]) -> None:
    """Put a freshly built stack (the same layers and settings) in the state of
    :func:`training_env_state`."""
    stack = []
    while env is not None:
        stack.append(env)
        env = getattr(env, "venv", None)
    if len(stack) != len(layers):
        raise ValueError(f"env state: saved for {len(layers)} layers, the env has {len(stack)}")
    for env, state in reversed(list(zip(stack, layers))):  # innermost first: the missions before the baselines
        state = dict(state)
        batch, world, baselines = state.pop("batch", None), state.pop("world", None), state.pop("baselines", None)
        for k, v in state.items():
            setattr(env, k, v)
        if batch is not None:
            vars(env.batch).update(batch)
            vars(env.world).update(world)
        if baselines is not None:
            env.pool.set_state(baselines)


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
