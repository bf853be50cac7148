"""``uavspoof train``: stable-baselines3 on the project's vector env (parameter sharing).

Writes to ``--out``: ``settings.json`` (everything needed to rebuild and load), ``checkpoints/``
every ``--checkpoint-every`` steps (``--resume`` continues from the newest, so an interruption
loses at most one interval), ``logs/run_<step>/`` (CSV and TensorBoard), ``model.zip`` and
``training_curve.png`` at the end.
"""

from __future__ import annotations

import json
import platform
import re
import time
from pathlib import Path

ALGOS = ("ppo", "sac")


def _algo(name: str):
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[name]


def _hyper(algo: str, seed: int) -> dict:
    if algo == "ppo":
        return dict(
            n_steps=256,
            batch_size=2048,
            n_epochs=5,
            learning_rate=3e-4,
            gamma=0.99,
            gae_lambda=0.95,
            clip_range=0.2,
            ent_coef=0.0,
            policy_kwargs=dict(net_arch=[64, 64], log_std_init=-1.0),
            seed=seed,
            verbose=0,
        )
    return dict(
        buffer_size=200_000,
        batch_size=256,
        learning_starts=5_000,
        train_freq=(1, "step"),
        gradient_steps=2,
        learning_rate=3e-4,
        gamma=0.99,
        policy_kwargs=dict(net_arch=[64, 64]),
        seed=seed,
        verbose=0,
    )


def latest_checkpoint(out: Path) -> tuple[Path | None, int]:
    best, steps = None, 0
    for p in (out / "checkpoints").glob("model_*_steps.zip"):
        n = int(re.search(r"model_(\d+)_steps", p.name).group(1))
        if n > steps:
            best, steps = p, n
    return best, steps


def train(
    algo: str,
    setup: str,
    timesteps: int,
    seed: int,
    out: str | Path,
    n_worlds: int = 16,
    checkpoint_every: int = 50_000,
    resume: bool = False,
    progress_bar: bool = True,
) -> Path:
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.envs import make_training_env

    if algo not in ALGOS:
        raise ValueError(f"algo: must be one of {ALGOS}, got {algo!r}")
    if setup not in ("end_to_end", "residual"):
        raise ValueError(f"setup: must be 'end_to_end' or 'residual', got {setup!r}")
    torch.set_num_threads(1)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = {
        "algo": algo,
        "setup": setup,
        "timesteps": timesteps,
        "seed": seed,
        "n_worlds": n_worlds,
        "checkpoint_every": checkpoint_every,
        "num_agents": 3,
        "hyperparameters": _hyper(algo, seed),
        "machine": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
    }
    settings_path = out / "settings.json"
    if resume and settings_path.exists():
        saved = json.loads(settings_path.read_text())
        if (saved["algo"], saved["setup"]) != (algo, setup):
            raise ValueError(f"resume: {out} holds a {saved['algo']}/{saved['setup']} run, not {algo}/{setup}")
        settings["wall_s"] = saved.get("wall_s", 0.0)
    # returns are O(1e3) over 2000-step episodes: normalise rewards for the value function (the
    # features are already scaled, and VecMonitor below it still logs the raw returns)
    env = VecNormalize(VecMonitor(make_training_env(setup, n_worlds, seed)), norm_obs=False, norm_reward=True, gamma=0.99)
    ckpt, done = latest_checkpoint(out) if resume else (None, 0)
    cls = _algo(algo)
    if ckpt is not None:
        model = cls.load(ckpt, env=env)
        buffer = out / "checkpoints" / f"model_replay_buffer_{done}_steps.pkl"
        if algo == "sac" and buffer.exists():
            model.load_replay_buffer(buffer)
        print(f"resuming from {ckpt.name} ({done} steps)")
    else:
        model = cls("MlpPolicy", env, **_hyper(algo, seed))
    model.set_logger(configure(str(out / "logs" / f"run_{done}"), ["csv", "tensorboard"]))
    settings_path.write_text(json.dumps(settings, indent=2))
    callback = CheckpointCallback(
        max(checkpoint_every // env.num_envs, 1), str(out / "checkpoints"), name_prefix="model", save_replay_buffer=algo == "sac"
    )
    t0 = time.perf_counter()
    remaining = max(timesteps - done, 0)
    if remaining:
        model.learn(remaining, callback=callback, reset_num_timesteps=ckpt is None, progress_bar=progress_bar)
    settings["wall_s"] = settings.get("wall_s", 0.0) + time.perf_counter() - t0
    settings["env_steps_per_s"] = remaining / max(time.perf_counter() - t0, 1e-9)
    model.save(out / "model.zip")
    settings_path.write_text(json.dumps(settings, indent=2))
    plot_training_curve(out)
    return out / "model.zip"


def plot_training_curve(out: Path) -> None:
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs, ys = [], []
    for f in sorted((out / "logs").glob("run_*/progress.csv"), key=lambda p: int(p.parent.name.split("_")[1])):
        with f.open() as fh:
            for row in csv.DictReader(fh):
                if row.get("rollout/ep_rew_mean") and row.get("time/total_timesteps"):
                    xs.append(float(row["time/total_timesteps"]))
                    ys.append(float(row["rollout/ep_rew_mean"]))
    if not xs:
        return
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(xs, ys)
    ax.set_xlabel("environment steps (agent-steps, shared policy)")
    ax.set_ylabel("mean episode return per UAV")
    ax.set_title(out.name)
    fig.savefig(out / "training_curve.png", dpi=120, bbox_inches="tight")
    plt.close(fig)


def main(args) -> int:
    train(args.algo, args.setup, args.timesteps, args.seed, args.out, args.n_worlds, args.checkpoint_every, args.resume)
    print(f"saved {args.out}/model.zip")
    return 0
