"""``uavspoof reproduce``: the sub-command of this package (registered in the entry point group
``uavspoof_env.commands``), and the options and resume hint it shares with ``uavspoof evaluate``.

Nothing heavy is imported until the command runs, so ``uavspoof --help`` stays fast.
"""

from __future__ import annotations

import argparse
from typing import Any

# printed after an interruption (Ctrl-C, SIGTERM): the episode store (uavspoof_env.harness.store) keeps them
EPISODES_KEPT = "the finished episodes are kept in {out}/episodes.jsonl; run the same command again to resume (they are reused)"


def backend_options(p: argparse.ArgumentParser) -> None:
    """Where episodes run: ``--workers``, ``--backend``, ``--address`` (:mod:`uavspoof_env.harness.backends`)."""
    p.add_argument("--workers", type=int, default=2, help="processes (process backend) or CPUs of a local Ray instance")
    p.add_argument("--backend", choices=("process", "ray"), default="process", help="where episodes run (ray: the ray extra)")
    p.add_argument("--address", default=None, help="Ray cluster address (ray backend; default: start a local instance)")


def _reproduce(args: argparse.Namespace) -> int:
    from uavspoof_env.harness import reproduce

    return reproduce.main(args)


def add_reproduce(sub: Any) -> None:
    """Add ``uavspoof reproduce`` to argparse's sub-parsers ``sub``."""
    p = sub.add_parser(
        "reproduce",
        help="the paper's simulation section with the bi-level baseline",
        description="Fly bilevel, pd_only and pd_detect on the paper preset for every spoofer radius and write "
        "episodes.jsonl, metrics.json, metrics.md and the figures to --out; finished episodes are reused.",
    )
    p.add_argument("--out", default="results", help="folder for episodes.jsonl, metrics and figures")
    p.add_argument("--quick", action="store_true", help="one seed per case")
    p.add_argument("--seeds", type=int, default=20, help="seeds per policy and radius")
    backend_options(p)
    p.set_defaults(func=_reproduce, resume_hint=EPISODES_KEPT)
