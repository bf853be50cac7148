"""``uavspoof train --algo rllib-ppo``: multi-agent PPO on RLlib, one policy shared by every UAV.

RLlib (new API stack) samples :class:`TrainingMissions` through its ``ParallelPettingZooEnv``
wrapper on ``--env-runners`` remote env runners, on a local Ray instance or the cluster at
``--address``. The env is the learning interface (``uav_spoof_v1``: the same features, reward and
decision interval as the SB3 and BenchMARL paths), the missions are drawn from the same training
distribution (:data:`uavspoof_env.agents.envs.TRAIN_SEEDS`), and the network is the same size (two hidden
layers of 64).

Writes to ``--out``: ``settings.json``, ``checkpoints/iter_<n>/`` (RLlib checkpoints, written to a
temporary folder and renamed, the two newest kept; ``--resume`` continues from the newest
readable one), ``logs/progress.csv`` and TensorBoard events (a resumed run drops the rows after its
checkpoint, so no point repeats), and ``model/`` (the final checkpoint) that
:func:`uavspoof_env.agents.policy.load_policy` loads for ``uavspoof evaluate``. Needs the ``ray`` extra, which
runs in its own virtual environment (Ray pins gymnasium 1.2.2).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from uavspoof_env import uav_spoof_v1
from uavspoof_env.agents.envs import training_sampler
from uavspoof_env.harness.backends import ray_session

ENV_NAME = "uavspoof_training_missions"
POLICY_ID = "shared"
LOG_KEYS = ("iteration", "env_steps", "agent_steps", "episode_return_mean", "episode_len_mean", "time_s")


class TrainingMissions(BaseParallelWrapper):
    """The learning interface (``uav_spoof_v1``) with a new mission from the training distribution
    at every reset (drawn from a generator seeded by ``reset(seed=...)``)."""

    def __init__(self, num_agents: int = 3, decision_interval: int = 5, **overrides):
        self._rng = np.random.default_rng(0)
        self._sample = training_sampler(num_agents)
        super().__init__(
            uav_spoof_v1.parallel_env(scenario=self._sample(self._rng), decision_interval=decision_interval, **overrides)
        )

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        env = self.env
        mission = dataclasses.replace(self._sample(self._rng), z_max=env.config.z_max, coordination=env.config.coordination)
        env.par.world.set_mission(mission)
        env.par.config = env.config = mission
        return env.reset(seed=None if seed is None else int(self._rng.integers(2**31)), options=options)

    def step(self, actions):
        return self.env.step(actions)


def _make_env(env_config: dict):
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(TrainingMissions(**env_config))


def algorithm_config(seed: int, env_runners: int, num_agents: int = 3, batch: int = 4000, minibatch: int = 500, epochs: int = 5):
    """PPO with one policy for every agent; the hyper-parameters mirror :func:`uavspoof_env.agents.train._hyper`."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    register_env(ENV_NAME, _make_env)
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config={"num_agents": num_agents})
        .multi_agent(policies={POLICY_ID}, policy_mapping_fn=lambda agent_id, *a, **k: POLICY_ID)
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(rl_module_specs={POLICY_ID: RLModuleSpec()}),
            model_config=DefaultModelConfig(fcnet_hiddens=[64, 64], fcnet_activation="tanh"),
        )
        # RLlib drops an env runner's samples after 60 s by default, and on a busy machine records an
        # iteration of 0 steps: wait for them instead, so every iteration trains on its full batch
        .env_runners(num_env_runners=env_runners, rollout_fragment_length="auto", sample_timeout_s=None)
        .training(
            lr=3e-4,
            gamma=0.99,
            lambda_=0.95,
            clip_param=0.2,
            entropy_coeff=0.0,
            train_batch_size_per_learner=batch,
            minibatch_size=minibatch,
            num_epochs=epochs,
        )
        .debugging(seed=seed)
    )


# checkpoints ----------------------------------------------------------------------------------------
def checkpoints(out: Path) -> list[tuple[int, Path]]:
    """``(iteration, folder)`` of the complete checkpoints in ``out/checkpoints``, oldest first."""
    root = out / "checkpoints"
    found = []
    for p in root.glob("iter_*") if root.exists() else ():
        if p.name[5:].isdigit() and (p / "rllib_checkpoint.json").exists():
            found.append((int(p.name[5:]), p))
    return sorted(found)


def _save(algo, out: Path, iteration: int, keep: int = 2) -> Path:
    final = out / "checkpoints" / f"iter_{iteration:05d}"
    tmp = final.with_name(final.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    algo.save_to_path(str(tmp.resolve()))
    os.replace(tmp, final)  # a kill leaves a .tmp folder, never a half checkpoint under its name
    for _, old in checkpoints(out)[:-keep]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def _restore(out: Path):
    """The newest checkpoint that loads (older ones when it does not), and its iteration."""
    from ray.rllib.algorithms.algorithm import Algorithm

    for iteration, path in reversed(checkpoints(out)):
        try:
            return Algorithm.from_checkpoint(str(path.resolve())), iteration
        except Exception as err:  # a damaged checkpoint: say so and fall back
            print(f"resume: {path} does not load ({type(err).__name__}: {err}); trying an older one")
    return None, 0


# logs -------------------------------------------------------------------------------------------------
def _log_rows(path: Path, upto: int) -> list[dict]:
    if not path.exists():
        return []
    with path.open() as fh:
        return [r for r in csv.DictReader(fh) if int(r["iteration"]) <= upto]


def _write_log(path: Path, rows: list[dict]) -> None:
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, LOG_KEYS)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def _tensorboard(path: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard not installed: CSV only
        return None
    return SummaryWriter(str(path))


def train(
    timesteps: int,
    seed: int = 0,
    out: str | Path = "runs/rllib_ppo",
    resume: bool = False,
    env_runners: int = 1,
    address: str | None = None,
    num_agents: int = 3,
    batch: int = 4000,
    minibatch: int = 500,
    epochs: int = 5,
) -> Path:
    """Train until ``timesteps`` agent-steps (the SB3 trainer's unit: env steps x UAVs) are
    sampled, in whole iterations of ``batch`` env steps; returns ``out``."""
    import ray

    out = Path(out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    settings = {
        "algo": "rllib-ppo",
        "setup": "end_to_end",
        "interface": "uav_spoof_v1",
        "decision_interval": 5,
        "num_agents": num_agents,
        "seed": seed,
        "timesteps": timesteps,
        "env_runners": env_runners,
        "batch": batch,
        "minibatch": minibatch,
        "epochs": epochs,
        "ray": ray.__version__,
    }
    (out / "settings.json").write_text(json.dumps(settings, indent=2))
    with ray_session(address, max(2, env_runners + 1)):
        algo, iteration = _restore(out) if resume else (None, 0)
        if algo is None:
            if resume:
                print("resume: no checkpoint in", out / "checkpoints", "- starting afresh")
            algo = algorithm_config(seed, env_runners, num_agents, batch, minibatch, epochs).build_algo()
        log = out / "logs" / "progress.csv"
        rows = _log_rows(log, iteration)
        tb = _tensorboard(out / "logs")
        steps = int(rows[-1]["env_steps"]) if rows else 0
        t0 = time.perf_counter()
        while steps * num_agents < timesteps:
            r = algo.train()
            iteration += 1
            runners = r.get("env_runners", {})
            steps = int(runners.get("num_env_steps_sampled_lifetime", steps))
            row = {
                "iteration": iteration,
                "env_steps": steps,
                "agent_steps": steps * num_agents,
                "episode_return_mean": runners.get("episode_return_mean", float("nan")),
                "episode_len_mean": runners.get("episode_len_mean", float("nan")),
                "time_s": round(time.perf_counter() - t0, 2),
            }
            rows.append(row)
            _write_log(log, rows)
            if tb is not None:
                for key in ("episode_return_mean", "episode_len_mean"):
                    if np.isfinite(float(row[key])):
                        tb.add_scalar(f"rollout/{key}", float(row[key]), steps)
            _save(algo, out, iteration)
            print(
                f"iteration {iteration}: {steps * num_agents:,}/{timesteps:,} agent-steps, return {row['episode_return_mean']}",
                flush=True,
            )
        final = out / "model"
        shutil.rmtree(final, ignore_errors=True)
        shutil.copytree(checkpoints(out)[-1][1], final)
        plot_curve(rows, out / "training_curve.png")
        if tb is not None:
            tb.close()
        algo.stop()
    return out


def plot_curve(rows: list[dict], path: Path) -> None:
    """Mean episode return against agent-steps (the SB3 trainer's ``training_curve.png``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [int(r["agent_steps"]) for r in rows]
    y = [float(r["episode_return_mean"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(x, y)
    ax.set_xlabel("agent-steps")
    ax.set_ylabel("mean episode return (team)")
    ax.set_title("RLlib multi-agent PPO, shared policy")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(args) -> int:
    """``uavspoof train --algo rllib-ppo`` (``--setup end_to_end`` only)."""
    if args.setup != "end_to_end":
        raise ValueError(f"setup: rllib-ppo trains the end_to_end set-up only, got {args.setup!r}")
    out = train(args.timesteps, args.seed, args.out, args.resume, args.env_runners, args.address)
    print(f"wrote {out}/ (settings.json, checkpoints/, logs/progress.csv, model/)")
    return 0


# the trained policy under the project's interface ----------------------------------------------------
def rllib_predict(path: str | Path):
    """The deterministic action (the mean of its Gaussian) of the shared RLlib module saved in
    ``path`` (a run's ``model/``), for features ``(N, F)``; :class:`uavspoof_env.agents.policy.LearnedPolicy`
    flies it."""
    import torch
    from ray.rllib.core.rl_module.rl_module import RLModule

    module = RLModule.from_checkpoint(str(Path(path, "learner_group", "learner", "rl_module", POLICY_ID).resolve()))

    def predict(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            dist = module.forward_inference({"obs": torch.from_numpy(x)})["action_dist_inputs"].numpy()
        return dist[:, : dist.shape[1] // 2]

    return predict
