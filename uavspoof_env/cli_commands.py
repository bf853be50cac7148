"""Sub-commands that live in the other packages (imported when run, so ``--help`` stays fast)."""

from __future__ import annotations


def add_commands(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper's simulation section with the bi-level baseline")
    p.add_argument("--out", default="results", help="folder for episodes.jsonl, metrics and figures")
    p.add_argument("--quick", action="store_true", help="one seed per case")
    p.add_argument("--seeds", type=int, default=20, help="seeds per policy and radius")
    p.add_argument("--workers", type=int, default=2, help="processes")
    p.set_defaults(func=lambda a: __import__("baselines.reproduce", fromlist=["main"]).main(a))

    p = sub.add_parser("train", help="train a learned policy (stable-baselines3)")
    p.add_argument("--algo", choices=("ppo", "sac"), default="ppo", help="stable-baselines3 algorithm")
    p.add_argument("--setup", choices=("end_to_end", "residual"), default="end_to_end", help="what the policy outputs")
    p.add_argument("--timesteps", type=int, default=200_000, help="agent-steps of training")
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--out", required=True, help="run folder (model.zip, settings.json, logs, checkpoints)")
    p.add_argument("--n-worlds", type=int, default=16, help="worlds in the training vector env")
    p.add_argument("--checkpoint-every", type=int, default=50_000, help="agent-steps between checkpoints")
    p.add_argument("--resume", action="store_true", help="continue from the newest checkpoint in --out")
    p.set_defaults(func=lambda a: __import__("agents.train", fromlist=["main"]).main(a))

    p = sub.add_parser("evaluate", help="evaluate policies on a fixed suite")
    p.add_argument("--policy", action="append", required=True, help="bilevel | pd_only | pd_detect | PATH (repeatable)")
    p.add_argument("--suite", choices=("heldout", "paper"), default="heldout", help="episode suite")
    p.add_argument("--episodes", type=int, default=20, help="episodes per policy")
    p.add_argument("--out", required=True, help="folder for episodes.jsonl and results")
    p.add_argument("--workers", type=int, default=2, help="processes")
    p.set_defaults(func=lambda a: __import__("agents.evaluate", fromlist=["main"]).main(a))
