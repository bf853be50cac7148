"""``uavspoof train`` and ``uavspoof evaluate``: the sub-commands of this package (registered in the
entry point group ``uavspoof_env.commands``).

Nothing heavy is imported until a command runs (torch only for learned policies), so
``uavspoof --help`` stays fast and ``evaluate`` runs the scripted policies on the base install.
"""

from __future__ import annotations

import argparse
from typing import Any

from uavspoof_env.harness.cli import EPISODES_KEPT, backend_options

CHECKPOINTS_KEPT = "the checkpoints in {out}/checkpoints are kept; go on with: {command} --resume"


def _train(args: argparse.Namespace) -> int:
    if args.algo == "rllib-ppo":
        from uavspoof_env.agents import rllib

        return rllib.main(args)
    if args.algo in ("mappo", "ippo", "masac"):
        from uavspoof_env.agents import benchmarl

        return benchmarl.main(args)
    from uavspoof_env.agents import train

    return train.main(args)


def _evaluate(args: argparse.Namespace) -> int:
    from uavspoof_env.agents import evaluate

    return evaluate.main(args)


def add_train(sub: Any) -> None:
    """Add ``uavspoof train`` to argparse's sub-parsers ``sub``."""
    p = sub.add_parser(
        "train",
        help="train a learned policy on the learning interface (SB3, BenchMARL or RLlib)",
        description="Train on the learning interface (uav_spoof_v1: a decision every --decision-interval control "
        "periods, order-one features, a bounded reward) and write a run folder that uavspoof_env.agents.load_policy and "
        "uavspoof evaluate --policy DIR read.",
    )
    p.add_argument(
        "--algo",
        choices=("ppo", "ppo-lagrangian", "sac", "mappo", "ippo", "masac", "rllib-ppo"),
        default="ppo",
        help="ppo, ppo-lagrangian, sac: stable-baselines3 (train extra); mappo, ippo, masac: BenchMARL (clients extra); "
        "rllib-ppo: RLlib multi-agent PPO (ray extra)",
    )
    p.add_argument(
        "--setup",
        choices=("end_to_end", "residual", "shielded", "engaged", "escape_structured"),
        default="end_to_end",
        help="end_to_end: the policy flies the UAVs; residual: it corrects the bi-level baseline's acceleration; "
        "shielded: the same, only where the baseline's safety level is clear; engaged: only where it is engaged; "
        "escape_structured: the baseline flies, and the policy sets its escape's margin, hold, dash heading and "
        "walk-round side where an escape is decided (SB3 and BenchMARL)",
    )
    p.add_argument(
        "--escape",
        action="append",
        metavar="KEY=VALUE",
        help="a setting of the escape_structured action's mapping: margin_low, margin_high (m), max_dash_offset_deg, "
        "band (repeatable; SB3 and BenchMARL; otherwise the shipped mapping)",
    )
    p.add_argument("--timesteps", type=int, default=200_000, help="agent-steps of training (decisions of every UAV)")
    p.add_argument("--decision-interval", type=int, default=5, help="control periods per decision")
    p.add_argument(
        "--coordination",
        choices=("policy", "env"),
        default="policy",
        help="who sets the coordination input z: policy, the learner; env, the paper's law Eq. (5) (not with a residual set-up)",
    )
    p.add_argument("--cost-budget", type=float, default=10.0, help="episodic cost per UAV that ppo-lagrangian aims under")
    p.add_argument(
        "--lambda-max",
        type=float,
        default=100.0,
        help="upper bound of ppo-lagrangian's Lagrange multiplier, where the budget is below the cost it can reach",
    )
    p.add_argument(
        "--reward",
        action="append",
        metavar="KEY=VALUE",
        help="a weight of the learning reward, e.g. w_zone=10 (repeatable; SB3; default: the task's)",
    )
    p.add_argument(
        "--log-std-init",
        type=float,
        default=None,
        help="initial log standard deviation of the PPO policy (SB3; default -1.5 over the baseline, -1 end to end)",
    )
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--out", required=True, help="run folder (model.zip, settings.json, logs, checkpoints)")
    p.add_argument("--n-worlds", type=int, default=16, help="worlds in the training vector env")
    p.add_argument("--num-agents", type=int, default=3, help="UAVs per training mission, 2 to 6 (SB3)")
    p.add_argument(
        "--paired",
        action="store_true",
        help="reward the gain over the baseline alone on the same mission and noise (PPO over the baseline)",
    )
    p.add_argument(
        "--corrected-only",
        action="store_true",
        help="with --paired: PPO's policy gradient from the decisions where the correction acted only",
    )
    p.add_argument(
        "--ramp-probability",
        type=float,
        default=None,
        help="with --paired: the share of training missions whose bias ramps in (default 0.3)",
    )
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
    p = sub.add_parser(
        "evaluate",
        help="evaluate policies on a fixed suite",
        description="Fly each --policy (a scripted baseline by name, a run folder of uavspoof train or a module:callable) "
        "on the same suite of missions and write the episodes and a results table to --out; finished episodes are reused.",
    )
    p.add_argument(
        "--policy",
        action="append",
        required=True,
        help="bilevel, pd_only, pd_detect, a run folder of uavspoof train, or module:callable (callable(env) returns "
        "a policy; the module is imported from the working directory) (repeatable)",
    )
    p.add_argument(
        "--suite",
        default="heldout",
        help="missions: the validation suites heldout (paper and random missions of 3 and 5 UAVs), hard (5-6 UAVs, "
        "ramping biases) and paper; the powered suites heldout_power and hard_power (500 missions each; hard_power with "
        "1-3 spoofers); the sealed test split test_heldout and test_hard (only with --unseal); random:FIRST-LAST (the "
        "random generator's scenario seeds FIRST to LAST, team sizes from --team-sizes), or a TOML file of [[missions]] "
        "tables (default: heldout)",
    )
    p.add_argument(
        "--unseal",
        metavar="AIMS.toml",
        help="fly a suite of the sealed test split: an aims file committed to git and unchanged since, with an [[aim]] "
        "whose suites name the suite (recorded with its commit in results.json)",
    )
    p.add_argument(
        "--team-sizes",
        type=int,
        nargs="+",
        help="team sizes of a random:FIRST-LAST suite, taken in turn (default: 3)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        help="missions per policy (default: 20 of a validation suite, every mission of a powered or sealed suite, seed "
        "range or file)",
    )
    p.add_argument("--out", required=True, help="folder for episodes.jsonl and results")
    backend_options(p)
    p.set_defaults(func=_evaluate, resume_hint=EPISODES_KEPT)


def _reference_runs(args: argparse.Namespace) -> int:
    from uavspoof_env.agents import reference

    return reference.main(args)


def add_reference_runs(sub: Any) -> None:
    """Add ``uavspoof reference-runs`` to argparse's sub-parsers ``sub``."""
    from uavspoof_env.agents.reference import CONFIG

    p = sub.add_parser(
        "reference-runs",
        help="retrain and re-evaluate the reference learning results (every row and seed of a config)",
        description="Train every row and seed of the reference config that has no finished model in --out (SB3 runs "
        "resume), then write the learning curves with bands over seeds, the evaluation on the held-out suite and its "
        "hard tier, and the table over seeds (IQM, probability of improvement over bilevel).",
    )
    p.add_argument("--out", required=True, help="folder of the runs and results (e.g. reference/learning)")
    p.add_argument(
        "--config",
        default=str(CONFIG),
        help="the rows, budgets and seeds (default: the shipped uavspoof_env/agents/configs/reference.toml)",
    )
    p.add_argument("--row", action="append", help="only this row (repeatable; default: every row)")
    p.add_argument("--episodes", type=int, default=100, help="held-out suite episodes")
    p.add_argument("--hard-episodes", type=int, default=50, help="hard-tier episodes")
    p.add_argument("--paper-episodes", type=int, default=10, help="paper-suite episodes")
    p.add_argument("--workers", type=int, default=2, help="evaluation processes")
    p.add_argument("--skip-training", action="store_true", help="use the finished models only")
    p.add_argument("--skip-evaluation", action="store_true", help="train and plot the curves only")
    p.set_defaults(func=_reference_runs)
