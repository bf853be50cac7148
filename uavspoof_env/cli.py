"""``uavspoof``: command-line tools.

- ``uavspoof escape-time``: the escape time of a sensor set-up (Definition 1), on its own.
- ``uavspoof reproduce``: the paper's simulation section with the bi-level baseline (main job).
- ``uavspoof train`` / ``uavspoof evaluate``: learned policies.

Only ``escape-time`` is defined here; the others are registered by the packages that own them
(entry point group ``uavspoof_env.commands``, :mod:`uavspoof_env.cli_commands`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shlex
import signal
import sys
import threading
from typing import Any

import numpy as np


def escape_time_report(
    scenario: str = "paper", zeta: float | None = None, alpha: float | None = None, test: str | None = None
) -> dict:
    """Escape time from the steady-state GPS+IMU covariance of ``scenario``."""
    from uavspoof_env.config import make_scenario
    from uavspoof_env.core import escape, estimator, model

    overrides: dict[str, Any] = {}
    if alpha is not None:
        overrides["alpha"] = alpha
    if test is not None:
        overrides["escape_test"] = test
    if zeta is not None:
        overrides["zeta"] = (zeta,) * (2 if (test or "position") == "position" else 4)
    cfg = make_scenario(scenario, **overrides)
    m = model.system_matrices(cfg.dt)
    Sw = cfg.array("Sigma_w")
    Sy = cfg.Sigma_y
    P_ss = estimator.steady_state_covariance(m["A"], m["C"], m["D"], Sw, Sy, P0=cfg.array("P0"))
    k = int(escape.escape_time(P_ss, np.asarray(cfg.zeta), cfg.alpha, m["A"], m["C"], m["D"], Sw, Sy, test=cfg.escape_test))
    return {
        "scenario": cfg.name,
        "zeta": list(cfg.zeta),
        "alpha": cfg.alpha,
        "test": cfg.escape_test,
        "k_esc_steps": k,
        "k_esc_seconds": round(k * cfg.dt, 10),
        "P_steady_diag": np.diag(P_ss).round(6).tolist(),
    }


def _escape_time(args) -> int:
    rep = escape_time_report(args.scenario, args.zeta, args.alpha, args.test)
    if args.json:
        print(json.dumps(rep))
    else:
        print(
            f"escape time ({rep['scenario']}, zeta={rep['zeta']} m, alpha={rep['alpha']}, {rep['test']} test): "
            f"{rep['k_esc_steps']} steps = {rep['k_esc_seconds']:.1f} s"
        )
    return 0


def _show_defaults(sub) -> None:
    """Every sub-command's ``--help`` shows its defaults."""
    add = sub.add_parser
    sub.add_parser = lambda *a, **k: add(*a, formatter_class=argparse.ArgumentDefaultsHelpFormatter, **k)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def _sigterm_interrupts():
    """SIGTERM stops a command as Ctrl-C does (``KeyboardInterrupt``: pools stopped, files closed,
    how to resume printed), while the command runs (signals are the main thread's)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


TRAIN_EXTRA = ("stable_baselines3", "torch", "supersuit", "tensorboard", "rich")  # the `train` extra's packages


def main(argv: list[str] | None = None) -> int:
    from uavspoof_env import cli_commands

    parser = argparse.ArgumentParser(
        prog="uavspoof",
        description=__doc__,
        epilog=cli_commands.epilog() or None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _show_defaults(sub)

    p = sub.add_parser("escape-time", help="escape time from the steady-state covariance")
    p.add_argument("--scenario", default="paper")
    p.add_argument("--zeta", type=float, default=None, help="tolerance per component (m), default the scenario's")
    p.add_argument("--alpha", type=float, default=None, help="significance, default the scenario's (0.01)")
    p.add_argument("--test", choices=("position", "full"), default=None)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_escape_time)

    cli_commands.add_commands(sub, taken=("escape-time",))
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    try:
        with _sigterm_interrupts():
            return args.func(args)
    except KeyboardInterrupt:
        hint = getattr(args, "resume_hint", None)
        command = shlex.join(["uavspoof", *(a for a in argv if a != "--resume")])
        more = "; " + hint.format(out=getattr(args, "out", ""), command=command) if hint else ""
        print(f"uavspoof: interrupted{more}", file=sys.stderr)
        return 130
    except (ValueError, TypeError) as err:
        print(f"uavspoof: error: {err}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as err:
        if err.name and err.name.split(".")[0] == "ray":
            print(
                'uavspoof: error: ray is not installed; the ray backend and rllib-ppo need: pip install -e ".[ray]"',
                file=sys.stderr,
            )
            return 2
        if err.name and err.name.split(".")[0] in TRAIN_EXTRA:
            print(
                f'uavspoof: error: {err.name} is not installed; learned policies need: pip install -e ".[train]"', file=sys.stderr
            )
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
