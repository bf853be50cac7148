"""Reference MAPPO result through BenchMARL: train on the ``paper`` task, evaluate on the ``paper`` suite.

    pip install -e ".[clients]" torch==2.13.0   # torch pinned on the same line (docs/integrations.md#install)
    python benchmarks/benchmarl_mappo.py --frames 300000          # about 10 min on 2 cores

BenchMARL's own ``Experiment`` trains MAPPO (its yaml defaults for the algorithm and the MLPs,
``examples/benchmarl_task.py`` for the task) on one batched world of ``--n-envs`` missions of the
``paper`` scenario (``"batched": True``). The deterministic policy is then flown on the ``paper``
suite of ``uavspoof evaluate`` (the paper mission, ``r_effect`` cycling through 15-70 m) by the same
``run_episode`` as every other policy, next to the scripted baselines, and summarised by the same
code. Writes ``results/benchmarl_mappo.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "examples"), str(Path(__file__).resolve().parent)]

from _results import write  # noqa: E402
from benchmarl.experiment.callback import Callback  # noqa: E402

from baselines.policy import Policy  # noqa: E402


def returns(exp) -> list[list[float]]:
    """``[iteration, mean episode return]`` rows of BenchMARL's csv log (scaled rewards), where episodes ended."""
    rows = []
    for f in Path(exp.folder_name).rglob("collection_uav_reward_episode_reward_mean.csv"):
        rows += [[float(x) for x in line.split(",")] for line in f.read_text().split()]
    return rows


class BenchMARLPolicy(Policy):
    """A BenchMARL policy module (``experiment.policy``) under the project's policy interface."""

    name = "benchmarl_mappo"

    def __init__(self, env, module, obs_scale: np.ndarray | None = None):
        super().__init__(env)
        self.module = module
        self.obs_scale = obs_scale  # the task's ObservationNorm ("normalize"), which lives in the env, not the policy

    def act_array(self, obs: np.ndarray) -> np.ndarray:
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        n = len(self.agents)
        if self.obs_scale is not None:
            obs = obs / self.obs_scale
        td = TensorDict({"uav": TensorDict({"observation": torch.as_tensor(obs, dtype=torch.float32)}, [n])}, [])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return self.module(td)["uav", "action"].numpy().astype(float)


class LastFinitePolicy(Callback):
    """Keeps a copy of the policy's parameters after every iteration that left them finite."""

    def __init__(self):
        super().__init__()
        self.state, self.iteration = None, -1

    def on_train_end(self, training_td, group: str):
        params = list(self.experiment.policy.parameters())
        if all(bool(torch.isfinite(p).all()) for p in params):
            self.state = copy.deepcopy(self.experiment.policy.state_dict())
            self.iteration = self.experiment.n_iters_performed

    def __getstate__(self):  # BenchMARL pickles its callbacks with the config
        return {}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=300_000, help="env-steps (of all missions) to train for (default 300000)")
    p.add_argument("--n-envs", type=int, default=32, help="missions in the batched world (default 32)")
    p.add_argument("--frames-per-batch", type=int, default=6000, help="frames per iteration (default 6000, BenchMARL's)")
    p.add_argument(
        "--epochs", type=int, default=4, help="passes over each batch (BenchMARL's on_policy_n_minibatch_iters; default 4)"
    )
    p.add_argument("--minibatch", type=int, default=1000, help="minibatch size in frames (default 1000)")
    p.add_argument("--episodes", type=int, default=10, help="evaluation episodes of the paper suite (default 10)")
    p.add_argument(
        "--lr", type=float, default=None, help="learning rate (default BenchMARL's, 5e-5; 3e-4 collapsed the policy std to NaN)"
    )
    p.add_argument(
        "--coordination",
        default=None,
        choices=["policy", "env"],
        help="who sets z: the learner (default) or the env's consensus law",
    )
    p.add_argument("--seed", type=int, default=0, help="default 0")
    p.add_argument("--out", default="runs/benchmarl_mappo", help="BenchMARL's logs (default runs/benchmarl_mappo)")
    a = p.parse_args()

    from benchmarl_task import LossLog, experiment_config, observation_scale, run

    from agents.evaluate import markdown, suite_episode, summarise
    from baselines import make_policy
    from baselines.rollout import run_episode
    from uavspoof_env import uav_spoof_v0

    torch.set_num_threads(1)
    cfg = experiment_config(a.frames, a.out, a.frames_per_batch, a.n_envs)
    cfg.on_policy_n_minibatch_iters = a.epochs
    cfg.on_policy_minibatch_size = a.minibatch
    if a.lr is not None:
        cfg.lr = a.lr
    settings = {} if a.coordination is None else {"coordination": a.coordination}
    log, keep = LossLog(), LastFinitePolicy()
    t0 = time.perf_counter()
    failure = None
    try:
        exp = run("mappo", seed=a.seed, config=cfg, callbacks=[log, keep], batched=True, **settings)
    except ValueError as err:  # the batched env refuses NaN actions: the policy diverged
        failure = f"{type(err).__name__}: {err}"
        exp = keep.experiment
        exp.policy.load_state_dict(keep.state)  # evaluate the last policy whose parameters were finite
    train_s = time.perf_counter() - t0

    episodes = []
    for spec in ("benchmarl_mappo", "bilevel", "pd_only"):
        for i in range(a.episodes):
            ep = suite_episode("paper", i)
            env = uav_spoof_v0.parallel_env(
                scenario=ep["scenario"], **ep["overrides"], **(settings if spec == "benchmarl_mappo" else {})
            )
            if spec == "benchmarl_mappo":
                pol = BenchMARLPolicy(env, exp.policy, observation_scale(env.config) if exp.task.config["normalize"] else None)
            else:
                pol = make_policy(spec, env)
            res = run_episode(env, pol, ep["seed"])
            res.pop("policy_stats", None)
            res.update({"policy": spec, "suite": "paper", "index": i})
            episodes.append(res)
    summary = summarise(episodes)
    data = {
        "algorithm": f"BenchMARL MAPPO (yaml defaults), lr {cfg.lr}, task normalize=True (fixed observation scales, rewards x 0.1)",
        "versions": {name: version(name) for name in ("benchmarl", "torchrl", "tensordict", "torch")},
        "frames": exp.total_frames,
        "iterations": exp.n_iters_performed,
        "settings": settings,
        "n_envs": a.n_envs,
        "frames_per_batch": a.frames_per_batch,
        "epochs": a.epochs,
        "minibatch": a.minibatch,
        "train_wall_s": train_s,
        "frames_per_s": exp.total_frames / train_s,
        "last_mean_return": float(exp.mean_return),
        "failure": failure,
        "evaluated_policy_iteration": keep.iteration,
        "episode_return_mean_per_iteration": returns(exp),
        "losses_last": log.losses[-1] if log.losses else {},
        "suite": "paper",
        "episodes": a.episodes,
        "summary": summary,
    }
    note = (
        f" Training stopped by `{failure}` after {exp.total_frames:,} frames; evaluated: the policy after iteration {keep.iteration}."
        if failure
        else ""
    )
    rows = [
        f"BenchMARL MAPPO, {exp.total_frames:,} frames ({a.n_envs} missions batched, {exp.n_iters_performed} iterations) "
        f"in {train_s:.0f} s ({exp.total_frames / train_s:,.0f} frames/s); `paper` suite, {a.episodes} episodes each.{note}",
        "",
        *markdown(summary).splitlines(),
    ]
    write("benchmarl_mappo", data, rows)


if __name__ == "__main__":
    main()
