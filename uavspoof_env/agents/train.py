"""``uavspoof train``: stable-baselines3 on the learning interface's vector env (parameter sharing).

``--algo ppo`` and ``sac`` train on :class:`~uavspoof_env.learning.sb3_vector.LearningVecEnv`;
``ppo-lagrangian`` is PPO on the reward shaped by a PID Lagrange multiplier on the episodic cost
against ``--cost-budget``, kept in ``[0, --lambda-max]`` (:mod:`uavspoof_env.agents.lagrangian`). Every run
logs the episodic cost next to the return (``rollout/ep_cost_mean``; ``lagrangian/lambda`` for
the multiplier).

Writes to ``--out``: ``settings.json`` (everything needed to rebuild and load), ``checkpoints/``
at the first rollout boundary after every ``--checkpoint-every`` steps and at the end, each
written atomically (``--resume`` continues from the newest readable one, so an interruption loses
at most one interval, and the resumed run equals the uninterrupted one bit for bit),
``logs/run_<step>/`` (CSV and TensorBoard; a resumed segment starts where its checkpoint left
off, the later points of earlier segments are dropped), ``model.zip`` and ``training_curve.png``
at the end.
"""

from __future__ import annotations

import copy
import io
import json
import os
import platform
import re
import time
from pathlib import Path
from typing import Any

from uavspoof_env.agents.residual import OVER_BASELINE, STRUCTURED, check_setup

ALGOS = ("ppo", "ppo-lagrangian", "sac")
DECISION_INTERVAL = 5  # control periods per decision in training (the learning interface's default)
COST_BUDGET = 10.0  # episodic cost per UAV that ppo-lagrangian aims under (bilevel's mean on the held-out suite: 12.9, median 0)
# ppo-lagrangian's bound on its multiplier: at lambda = 100 the shaped reward (r - lambda c) / (1 + lambda)
# weighs the cost 100 times the reward, the constraint all but hard; beyond it lambda would only
# grow, rollout after rollout, where the budget is below the cost the policy can reach
LAMBDA_MAX = 100.0


def _algo(name: str):
    from stable_baselines3 import PPO, SAC

    return SAC if name == "sac" else PPO


def parse_reward(items: list[str] | None) -> dict[str, float]:
    """``["w_zone=10", ...]`` (``--reward``) as weights of
    :class:`~uavspoof_env.learning.LearningReward`, checked there."""
    from uavspoof_env.learning import LearningReward

    weights = _key_values("reward", items, sorted(vars(LearningReward())))
    LearningReward(**weights)  # names the field of a weight out of range
    return weights


def _key_values(option: str, items: list[str] | None, fields: list[str]) -> dict[str, float]:
    """``["KEY=VALUE", ...]`` of a repeatable option as numbers by key, each key one of ``fields``."""
    values: dict[str, float] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"{option}: each item must be KEY=VALUE with KEY one of {fields}, got {item!r}")
        try:
            values[key] = float(value)
        except ValueError:
            raise ValueError(f"{option}: {key} must be a number, got {value!r}") from None
    return values


def parse_escape(items: list[str] | None) -> dict[str, float] | None:
    """``["margin_high=30", ...]`` (``--escape``) as fields of
    :class:`~uavspoof_env.agents.escape_structured.EscapeStructure`, checked there; ``None`` for none."""
    from uavspoof_env.agents.escape_structured import EscapeStructure

    if not items:
        return None
    values = _key_values("escape", items, sorted(EscapeStructure().as_dict()))
    EscapeStructure(**values)  # names the field of a value out of range
    return values


def _hyper(algo: str, seed: int, setup: str = "end_to_end", log_std_init: float | None = None) -> dict:
    if algo in ("ppo", "ppo-lagrangian"):
        if log_std_init is None:
            # the residual starts at the baseline (SB3's action head starts near 0) with little noise
            log_std_init = -1.5 if setup in OVER_BASELINE else -1.0
        return dict(
            n_steps=256,
            batch_size=2048,
            n_epochs=5,
            learning_rate=3e-4,
            gamma=0.99,
            gae_lambda=0.95,
            clip_range=0.2,
            ent_coef=0.0,
            max_grad_norm=0.5,
            policy_kwargs=dict(net_arch=[64, 64], log_std_init=log_std_init),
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


def checkpoints(out: Path) -> list[tuple[int, Path]]:
    """``(steps, model zip)`` of every checkpoint in ``out``, newest first."""
    found = []
    for p in (Path(out) / "checkpoints").glob("model_*_steps.zip"):
        m = re.search(r"model_(\d+)_steps", p.name)
        if m is not None:  # the glob's * may hold other than digits
            found.append((int(m.group(1)), p))
    return sorted(found, reverse=True)


def latest_checkpoint(out: Path) -> tuple[Path | None, int]:
    """The newest checkpoint and its step count (``(None, 0)`` if there is none)."""
    found = checkpoints(out)
    return (found[0][1], found[0][0]) if found else (None, 0)


def _state_path(model_zip: Path) -> Path:
    return model_zip.with_name(model_zip.name.replace("model_", "state_").replace(".zip", ".pkl"))


def _atomic_write(path: Path, write) -> None:
    """``write(file)`` into a temporary file, then rename it over ``path``: a kill leaves the old
    file or the new one, never half of one."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def save_checkpoint(model, out: Path) -> Path:
    """Everything a resumed run needs to continue exactly as an uninterrupted one: the SB3 model
    (weights, optimiser, step counters, last observation) in ``model_<n>_steps.zip``, and in
    ``state_<n>_steps.pkl`` what SB3's file lacks: the env stack's state (VecNormalize statistics,
    worlds, generators, missions), the global and action-space RNG states, SAC's replay buffer.
    Taken between rollouts (the rollout buffer is empty then). The state is written first: a zip
    without its state is never the newest complete checkpoint."""
    import pickle
    import random

    import numpy as np
    import torch

    from uavspoof_env.agents.envs import training_env_state
    from uavspoof_env.agents.paired import paired_layer

    steps = model.num_timesteps
    folder = Path(out) / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    state = {
        "steps": steps,
        "env": training_env_state(model.get_env()),
        "rng": {
            "random": random.getstate(),
            "numpy": np.random.get_state(),
            "torch": torch.get_rng_state(),
            "action_space": model.action_space.np_random.bit_generator.state,
        },
        "replay_buffer": None,
    }
    paired = paired_layer(model.get_env())
    if paired is not None:
        state["paired"] = paired.get_state()
    if getattr(model, "replay_buffer", None) is not None:
        buf = io.BytesIO()
        model.save_replay_buffer(buf)
        state["replay_buffer"] = buf.getvalue()
    zip_path = folder / f"model_{steps}_steps.zip"
    _atomic_write(_state_path(zip_path), lambda fh: pickle.dump(state, fh, protocol=pickle.HIGHEST_PROTOCOL))
    _atomic_write(zip_path, model.save)
    return zip_path


def _load_checkpoint(cls, zip_path: Path, env):
    """The model of a checkpoint with its env, RNG and buffer states restored (raises if unreadable)."""
    import pickle
    import random

    import numpy as np
    import torch

    from uavspoof_env.agents.envs import set_training_env_state
    from uavspoof_env.agents.paired import paired_layer

    state_path = _state_path(zip_path)
    state = pickle.loads(state_path.read_bytes()) if state_path.exists() else None
    # force_reset=False: continue from the saved last observation, not a fresh reset
    model = cls.load(zip_path, env=env, force_reset=state is None)
    if state is None:  # a checkpoint of an earlier version: SB3's file only
        print(f"{zip_path.name}: no {state_path.name} (an older checkpoint): the resumed run will not equal an uninterrupted one")
        buffer = zip_path.with_name(zip_path.name.replace("model_", "model_replay_buffer_").replace(".zip", ".pkl"))
        if hasattr(model, "replay_buffer") and buffer.exists():
            model.load_replay_buffer(buffer)
        return model
    # after cls.load, which re-seeds every generator and the env from the run's seed
    set_training_env_state(env, state["env"])
    paired = paired_layer(env)
    if paired is not None:
        paired.set_state(state["paired"])
    random.setstate(state["rng"]["random"])
    np.random.set_state(state["rng"]["numpy"])
    torch.set_rng_state(state["rng"]["torch"])
    model.action_space.np_random.bit_generator.state = state["rng"]["action_space"]
    if state["replay_buffer"] is not None:
        model.load_replay_buffer(io.BytesIO(state["replay_buffer"]))
    return model


def _resume(cls, out: Path, env):
    """``(model, steps)`` from the newest readable checkpoint (``(None, 0)`` if there is none);
    an unreadable one (a kill while it was written by an older version, a full disk) is skipped,
    with a message."""
    for steps, path in checkpoints(out):
        try:
            model = _load_checkpoint(cls, path, env)
        except Exception as err:  # noqa: BLE001  (any damage: fall back to the one before)
            print(f"{path.name} is unreadable ({type(err).__name__}: {err}); falling back to the previous checkpoint")
            continue
        print(f"resuming from {path.name} ({steps} steps)")
        return model, steps
    print(f"no readable checkpoint in {out / 'checkpoints'}: starting from step 0")
    return None, 0


def _callbacks(every: int, out: Path, total: int, progress_bar: bool) -> list:
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        """A checkpoint at the first rollout boundary after every ``every`` steps, and at the end."""

        def _on_training_start(self) -> None:
            self.last = self.model.num_timesteps

        def _on_rollout_start(self) -> None:
            if self.model.num_timesteps // every > self.last // every:
                save_checkpoint(self.model, out)
                self.last = self.model.num_timesteps

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            if self.model.num_timesteps > self.last:
                save_checkpoint(self.model, out)

    class Progress(BaseCallback):
        """A bar over the steps this run really takes (whole rollouts): it ends at its total."""

        def _on_training_start(self) -> None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="step", desc="training")

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return [Checkpoints(), Progress()] if progress_bar else [Checkpoints()]


def rounded_steps(model, steps: int) -> int:
    """The agent-steps ``learn(steps)`` takes: SB3 collects whole rollouts (PPO: ``n_steps`` per
    sub-env; SAC: ``train_freq`` steps), so ``steps`` is rounded up to a multiple of one."""
    per = model.n_steps if hasattr(model, "n_steps") else model.train_freq.frequency
    per *= model.get_env().num_envs
    return -(-steps // per) * per


def trim_logs(out: Path, step: int) -> None:
    """Drop every logged point after ``step`` (the checkpoint a run resumes from) from the CSV and
    TensorBoard logs of earlier segments, so the resumed segment does not log a step twice."""
    import csv

    for f in (out / "logs").glob("run_*/progress.csv"):
        with f.open(newline="") as fh:
            reader = csv.DictReader(fh)
            rows, fields = list(reader), reader.fieldnames or []
        keep = [r for r in rows if float(r.get("time/total_timesteps") or 0) <= step]
        if len(keep) < len(rows):

            def write(fh, keep=keep, fields=fields):
                text = io.StringIO()
                w = csv.DictWriter(text, fields)
                w.writeheader()
                w.writerows(keep)
                fh.write(text.getvalue().encode())

            _atomic_write(f, write)
    events = list((out / "logs").glob("run_*/events.out.tfevents.*"))
    if not events:
        return
    from tensorboard.backend.event_processing.event_file_loader import RawEventFileLoader
    from tensorboard.compat.proto.event_pb2 import Event
    from tensorboard.summary.writer.record_writer import RecordWriter

    for f in events:
        records = list(RawEventFileLoader(str(f)).Load())
        keep = [r for r in records if Event.FromString(r).step <= step]
        if len(keep) < len(records):

            def write_events(fh, keep=keep):
                w = RecordWriter(fh)
                for r in keep:
                    w.write(r)

            _atomic_write(f, write_events)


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
    cost_budget: float = COST_BUDGET,
    lambda_max: float = LAMBDA_MAX,
    decision_interval: int = DECISION_INTERVAL,
    coordination: str = "policy",
    reward: dict[str, float] | None = None,
    log_std_init: float | None = None,
    num_agents: int = 3,
    paired: bool = False,
    ramp_probability: float | None = None,
    corrected_only: bool = False,
    escape_structure: dict[str, float] | None = None,
) -> Path:
    """Train (or, with ``resume``, continue from the newest readable checkpoint: the result is the
    uninterrupted run's, bit for bit) and save ``out/model.zip``. ``timesteps`` counts decisions
    of every UAV (agent-steps of the learning interface); ``reward`` overrides weights of the
    learning reward (:class:`~uavspoof_env.learning.LearningReward`), ``log_std_init`` the PPO
    policy's initial log standard deviation (default -1.5 for a set-up over the baseline, -1
    end to end), ``num_agents`` the team size of the training missions (the features, and so the
    model, do not depend on it), ``lambda_max`` the bound of ppo-lagrangian's multiplier.
    ``paired`` pays the learner its reward less the baseline's on the same mission
    (:class:`uavspoof_env.agents.paired.PairedVecEnv`; a set-up over the baseline), whose training
    missions ramp their bias in with probability ``ramp_probability`` (default: the random
    generator's 0.3, as the other set-ups' missions); ``corrected_only`` (with ``paired``) takes
    PPO's policy gradient from the decisions where the correction acted only
    (:func:`uavspoof_env.agents.paired.corrected_only_callback`). ``escape_structure`` (the
    escape-structured set-up only) sets fields of its action's mapping
    (:class:`uavspoof_env.agents.escape_structured.EscapeStructure`,
    docs/learned-policies.md#the-escape-structured-set-up)."""
    import torch
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from uavspoof_env.agents.envs import make_training_env
    from uavspoof_env.agents.escape_structured import EscapeStructure
    from uavspoof_env.agents.lagrangian import LagrangeMultiplier, LagrangianCallback, LagrangianVecEnv
    from uavspoof_env.agents.paired import PairedVecEnv, corrected_only_callback
    from uavspoof_env.learning import LearningReward
    from uavspoof_env.learning.sb3_vector import LearningVecEnv

    if algo not in ALGOS:
        raise ValueError(f"algo: must be one of {ALGOS}, got {algo!r}")
    check_setup(setup)
    reward = dict(reward or {})
    LearningReward(**reward)  # a bad weight fails here, before any folder is written
    if log_std_init is not None and (algo == "sac" or not -10.0 <= log_std_init <= 2.0):
        raise ValueError(f"log_std_init: a number in [-10, 2] for ppo and ppo-lagrangian, got {log_std_init!r} for {algo}")
    if isinstance(lambda_max, bool) or not isinstance(lambda_max, (int, float)) or not 0.0 < lambda_max < float("inf"):
        raise ValueError(f"lambda_max: the bound of ppo-lagrangian's multiplier, a finite number > 0, got {lambda_max!r}")
    if isinstance(num_agents, bool) or not isinstance(num_agents, int) or not 2 <= num_agents <= 6:
        raise ValueError(f"num_agents: the training missions' team size, an integer in [2, 6], got {num_agents!r}")
    if paired and (setup not in OVER_BASELINE or algo not in ("ppo", "ppo-lagrangian")):
        raise ValueError(f"paired: PPO over the baseline (setup one of {OVER_BASELINE}), got algo {algo!r}, setup {setup!r}")
    structure = None
    if setup in STRUCTURED:
        structure = EscapeStructure.from_settings(escape_structure)  # names a bad field
        if coordination != "policy":
            raise ValueError(
                f"coordination: the escape-structured set-up flies bilevel, which sets z; needs 'policy', got {coordination!r}"
            )
    elif escape_structure is not None:
        raise ValueError(f"escape_structure: only for setup 'escape_structured', got setup {setup!r}")
    if corrected_only and not paired:
        raise ValueError("corrected_only: needs the paired env, which reports where the correction acted; pass paired as well")
    if ramp_probability is not None and not paired:
        raise ValueError("ramp_probability: only the paired env draws its own missions; pass paired as well")
    if ramp_probability is not None and not 0.0 <= ramp_probability <= 1.0:
        raise ValueError(f"ramp_probability: a probability in [0, 1], got {ramp_probability!r}")
    torch.set_num_threads(1)
    hyper = _hyper(algo, seed, setup, log_std_init)
    if corrected_only:  # the callback normalises the advantages of the decisions it keeps
        hyper["normalize_advantage"] = False
    out = Path(out)
    if not resume and checkpoints(out):
        raise ValueError(
            f"out: {out} holds checkpoints of an earlier run; pass --resume to continue it, or choose another folder"
        )
    out.mkdir(parents=True, exist_ok=True)
    settings: dict[str, Any] = {
        "algo": algo,
        "setup": setup,
        "timesteps": timesteps,
        "seed": seed,
        "n_worlds": n_worlds,
        "checkpoint_every": checkpoint_every,
        "num_agents": num_agents,
        "interface": "uav_spoof_v1",
        "decision_interval": decision_interval,
        "coordination": coordination,
        "reward": reward,
        "paired": paired,
        "ramp_probability": ramp_probability,
        "corrected_only": corrected_only,
        "escape_structure": None if structure is None else structure.as_dict(),
        "cost_budget": cost_budget if algo == "ppo-lagrangian" else None,
        "lambda_max": lambda_max if algo == "ppo-lagrangian" else None,
        "hyperparameters": hyper,
        "machine": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
    }
    settings_path = out / "settings.json"
    if resume and settings_path.exists():
        saved = json.loads(settings_path.read_text())
        if (saved["algo"], saved["setup"]) != (algo, setup):
            raise ValueError(f"resume: {out} holds a {saved['algo']}/{saved['setup']} run, not {algo}/{setup}")
        # the env whose state the checkpoints hold, and what the run learns from: a resumed run goes on as it started
        for key in (
            "seed",
            "n_worlds",
            "num_agents",
            "reward",
            "paired",
            "ramp_probability",
            "corrected_only",
            "escape_structure",
            "lambda_max",
            "hyperparameters",
        ):
            if saved.get(key, settings[key]) != json.loads(json.dumps(settings[key])):
                raise ValueError(f"resume: {out} holds a run with {key}={saved[key]!r}, not {settings[key]!r}")
        settings["wall_s"] = saved.get("wall_s", 0.0)
    # the learning reward is bounded but its returns reach a few hundred over 400 decisions:
    # normalise them for the value function (VecMonitor, inside, logs the raw returns); plain PPO
    # has a multiplier fixed at 0 (the shaped reward is then the reward, exactly), so every run
    # logs its episodic cost the same way
    common: dict[str, Any] = dict(num_agents=num_agents, decision_interval=decision_interval, reward=LearningReward(**reward))
    base: LearningVecEnv = (
        PairedVecEnv(setup, n_worlds, seed, ramp_probability=ramp_probability, structure=structure, **common)
        if paired
        else make_training_env(setup, n_worlds, seed, coordination=coordination, structure=structure, **common)
    )
    multiplier = (
        LagrangeMultiplier(budget=cost_budget, ki=0.01, max_value=float(lambda_max))
        if algo == "ppo-lagrangian"
        else LagrangeMultiplier(budget=cost_budget, ki=0.0)
    )
    lagrangian = LagrangianVecEnv(VecMonitor(base), multiplier)
    env = VecNormalize(lagrangian, norm_obs=False, norm_reward=True, gamma=0.99)
    cls = _algo(algo)
    model, done = _resume(cls, out, env) if resume else (None, 0)
    if model is None:
        model = cls("MlpPolicy", env, **copy.deepcopy(hyper))  # SB3 adds keys to policy_kwargs
    trim_logs(out, done)
    model.set_logger(configure(str(out / "logs" / f"run_{done}"), ["csv", "tensorboard"]))
    settings_path.write_text(json.dumps(settings, indent=2))
    t0 = time.perf_counter()
    remaining = rounded_steps(model, max(timesteps - done, 0))
    if remaining:
        if remaining != timesteps - done:
            print(f"training {remaining:,} agent-steps: {timesteps - done:,} rounded up to whole rollouts")
        callbacks = [LagrangianCallback(lagrangian), *_callbacks(checkpoint_every, out, remaining, progress_bar)]
        if corrected_only:
            callbacks.insert(0, corrected_only_callback())
        model.learn(remaining, callback=callbacks, reset_num_timesteps=done == 0)
    settings["trained_steps"] = model.num_timesteps
    settings["wall_s"] = settings.get("wall_s", 0.0) + time.perf_counter() - t0
    settings["env_steps_per_s"] = remaining / max(time.perf_counter() - t0, 1e-9)
    _atomic_write(out / "model.zip", model.save)
    settings_path.write_text(json.dumps(settings, indent=2))
    plot_training_curve(out)
    return out / "model.zip"


def curve_points(out: Path) -> dict[str, list[tuple[float, float]]]:
    """``{"return": [(agent-steps, mean episode return per UAV)], "cost": [...], "lambda": [...]}``
    from the run's CSV logs, segment by segment."""
    import csv

    keys = {"return": "rollout/ep_rew_mean", "cost": "lagrangian/episode_cost", "lambda": "lagrangian/lambda"}
    points: dict[str, list[tuple[float, float]]] = {k: [] for k in keys}
    for f in sorted((out / "logs").glob("run_*/progress.csv"), key=lambda p: int(p.parent.name.split("_")[1])):
        with f.open() as fh:
            for row in csv.DictReader(fh):
                x = row.get("time/total_timesteps")
                for name, key in keys.items():
                    if row.get(key) and x:
                        points[name].append((float(x), float(row[key])))
    return points


def no_episode_message(out: Path) -> str:
    """What a run too short to finish an episode is told (and what the shipped models used)."""
    return (
        f"{out}: no episode finished in this run, so there is no return, cost or learning curve yet (an episode is "
        "200-600 decisions of every UAV); the reference models trained 0.5 M (residual) to 10 M (end to end) "
        "agent-steps, uavspoof_env/agents/configs/reference.toml"
    )


def plot_training_curve(out: Path) -> None:
    """``training_curve.png``: the return, the episodic cost and (PPO-Lagrangian) the multiplier
    against agent-steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = curve_points(out)
    if not points["return"]:
        print(no_episode_message(out))
        return
    panels = [("return", "mean episode return per UAV"), ("cost", "mean episodic cost per UAV")]
    if any(v > 0 for _, v in points["lambda"]):  # ppo-lagrangian: the multiplier's curve too
        panels.append(("lambda", "Lagrange multiplier lambda"))
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3))
    for ax, (name, label) in zip(axes, panels):
        if points[name]:
            xs, ys = zip(*points[name])
            ax.plot(xs, ys)
        ax.set_xlabel("agent-steps (decisions of every UAV)")
        ax.set_ylabel(label)
    fig.suptitle(f"{out.parent.name}/{out.name}" if out.name.startswith("seed_") else out.name)
    fig.savefig(out / "training_curve.png", dpi=120, bbox_inches="tight")
    plt.close(fig)


def main(args) -> int:
    train(
        args.algo,
        args.setup,
        args.timesteps,
        args.seed,
        args.out,
        args.n_worlds,
        args.checkpoint_every,
        args.resume,
        cost_budget=args.cost_budget,
        lambda_max=args.lambda_max,
        decision_interval=args.decision_interval,
        coordination=args.coordination,
        reward=parse_reward(args.reward),
        log_std_init=args.log_std_init,
        num_agents=args.num_agents,
        paired=args.paired,
        ramp_probability=args.ramp_probability,
        corrected_only=args.corrected_only,
        escape_structure=parse_escape(getattr(args, "escape", None)),
    )
    print(f"saved {args.out}/model.zip")
    return 0
