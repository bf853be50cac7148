"""Sub-commands that live in the other packages (imported when run, so ``--help`` stays fast)."""

from __future__ import annotations

# printed after an interruption (Ctrl-C, SIGTERM)
EPISODES_KEPT = "the finished episodes are kept in {out}/episodes.jsonl; run the same command again to resume (they are reused)"


def _backend_options(p) -> None:
    p.add_argument("--workers", type=int, default=2, help="processes (process backend) or CPUs of a local Ray instance")
    p.add_argument("--backend", choices=("process", "ray"), default="process", help="where episodes run (ray: the ray extra)")
    p.add_argument("--address", default=None, help="Ray cluster address (ray backend; default: start a local instance)")


def add_commands(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper's simulation section with the bi-level baseline")
    p.add_argument("--out", default="results", help="folder for episodes.jsonl, metrics and figures")
    p.add_argument("--quick", action="store_true", help="one seed per case")
    p.add_argument("--seeds", type=int, default=20, help="seeds per policy and radius")
    _backend_options(p)
    p.set_defaults(func=lambda a: __import__("baselines.reproduce", fromlist=["main"]).main(a), resume_hint=EPISODES_KEPT)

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
    p.set_defaults(
        func=lambda a: __import__("agents.rllib" if a.algo == "rllib-ppo" else "agents.train", fromlist=["main"]).main(a),
        resume_hint="the checkpoints in {out}/checkpoints are kept; go on with: {command} --resume",
    )

    p = sub.add_parser("evaluate", help="evaluate policies on a fixed suite")
    p.add_argument("--policy", action="append", required=True, help="bilevel | pd_only | pd_detect | PATH (repeatable)")
    p.add_argument("--suite", choices=("heldout", "paper"), default="heldout", help="episode suite")
    p.add_argument("--episodes", type=int, default=20, help="episodes per policy")
    p.add_argument("--out", required=True, help="folder for episodes.jsonl and results")
    _backend_options(p)
    p.set_defaults(func=lambda a: __import__("agents.evaluate", fromlist=["main"]).main(a), resume_hint=EPISODES_KEPT)
