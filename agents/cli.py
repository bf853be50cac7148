"""``uavspoof train`` and ``uavspoof evaluate``: the sub-commands of this package (registered in the
entry point group ``uavspoof_env.commands``).

Nothing heavy is imported until a command runs (torch only for learned policies), so
``uavspoof --help`` stays fast and ``evaluate`` runs the scripted policies on the base install.
"""

from __future__ import annotations

import argparse
from typing import Any

from baselines.cli import EPISODES_KEPT, backend_options

CHECKPOINTS_KEPT = "the checkpoints in {out}/checkpoints are kept; go on with: {command} --resume"


def _train(args: argparse.Namespace) -> int:
    if args.algo == "rllib-ppo":
        from agents import rllib

        return rllib.main(args)
    from agents import train

    return train.main(args)


def _evaluate(args: argparse.Namespace) -> int:
    from agents import evaluate

    return evaluate.main(args)


def add_train(sub: Any) -> None:
    """Add ``uavspoof train`` to argparse's sub-parsers ``sub``."""
    p = sub.add_parser("train", help="train a learned policy (stable-baselines3)")
    p.add_argument(
        "--algo", choices=("ppo", "sac", "rllib-ppo"), default="ppo", help="stable-baselines3 PPO/SAC, or RLlib multi-agent PPO"
    )
    p.add_argument("--setup", choices=("end_to_end", "residual"), default="end_to_end", help="what the policy outputs")
    p.add_argument("--timesteps", type=int, default=200_000, help="agent-steps of training")
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--out", required=True, help="run folder (model.zip, settings.json, logs, checkpoints)")
    p.add_argument("--n-worlds", type=int, default=16, help="worlds in the training vector env")
    p.add_argument("--checkpoint-every", type=int, default=50_000, help="agent-steps between checkpoints")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue from the newest readable checkpoint in --out (same result as no interruption)",
    )
    p.add_argument("--env-runners", type=int, default=1, help="RLlib env runners (rllib-ppo)")
    p.add_argument("--address", default=None, help="Ray cluster address (rllib-ppo; default: a local instance)")
    p.set_defaults(func=_train, resume_hint=CHECKPOINTS_KEPT)


def add_evaluate(sub: Any) -> None:
    """Add ``uavspoof evaluate`` to argparse's sub-parsers ``sub``."""
    p = sub.add_parser("evaluate", help="evaluate policies on a fixed suite")
    p.add_argument("--policy", action="append", required=True, help="bilevel | pd_only | pd_detect | PATH (repeatable)")
    p.add_argument("--suite", choices=("heldout", "paper"), default="heldout", help="episode suite")
    p.add_argument("--episodes", type=int, default=20, help="episodes per policy")
    p.add_argument("--out", required=True, help="folder for episodes.jsonl and results")
    backend_options(p)
    p.set_defaults(func=_evaluate, resume_hint=EPISODES_KEPT)
