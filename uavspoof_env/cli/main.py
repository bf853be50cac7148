"""``uavspoof``: command-line tools.

- ``uavspoof escape-time``: the escape time of a sensor set-up (Definition 1), on its own.
- ``uavspoof observation-table``: the observation layout as a Markdown table.
- ``uavspoof reproduce``: the paper's simulation section with the bi-level baseline (main job).
- ``uavspoof train`` / ``uavspoof evaluate``: learned policies (stable-baselines3, BenchMARL or
  RLlib).

Only ``escape-time`` and ``observation-table`` are defined here; the others are registered by the
packages that own them (entry point group ``uavspoof_env.commands``, :mod:`uavspoof_env.cli.commands`).
The help is plain text (:data:`DESCRIPTION`, not this docstring), and a file system error of a
command (an unwritable ``--out``, a full disk) ends in one line naming the path, exit status 1.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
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


def _observation_table(args) -> int:
    from uavspoof_env.sim.observation import markdown_table

    if args.agents < 2:
        raise ValueError(f"--agents: at least 2 UAVs, got {args.agents}")
    print(markdown_table(args.agents))
    return 0


OWN_COMMANDS = ("escape-time", "observation-table")  # defined here; a provider may not register them

DESCRIPTION = """\
Command-line tools of uavspoof-env, GPS-spoofing-resilient multi-UAV time coordination. The main
job is "uavspoof reproduce --out results": the paper's simulation section with the bi-level
baseline. Each sub-command's --help lists its options."""


class _HelpFormatter(argparse.HelpFormatter):
    """Adds "(default: X)" to an option's help where it tells the reader something: not for flags,
    required options or a default of None, and not where the help already speaks of its default."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            not action.option_strings
            or action.required
            or default is None
            or default is False
            or default is argparse.SUPPRESS
            or "default" in text
        ):
            return text
        return f"{text} (default: %(default)s)"


def _plain_help(sub) -> None:
    """Every sub-command's --help with :class:`_HelpFormatter` (a provider's parser included)."""
    add = sub.add_parser
    sub.add_parser = lambda *a, **k: add(*a, formatter_class=_HelpFormatter, **k)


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


# errors of the user's paths (an unwritable --out, a path under a file, a missing --policy folder)
_PATH_ERRNOS = {errno.EACCES, errno.EPERM, errno.ENOTDIR, errno.EEXIST, errno.EISDIR, errno.ENOENT, errno.ENAMETOOLONG}
# a full disk or a failing device: write() names no path, so the message names --out
_DEVICE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO}


def _file_error(err: OSError, out: str | None) -> str | None:
    """One line for an error of the file system (the path and what went wrong); None for any other
    OSError (a refused connection, a bad file descriptor), whose traceback a bug report needs."""
    reason = err.strerror or str(err)
    if err.errno in _PATH_ERRNOS | _DEVICE_ERRNOS and err.filename is not None:
        where = f"{err.filename} -> {err.filename2}" if err.filename2 is not None else str(err.filename)
        return f"{where}: {reason}"
    if err.errno in _DEVICE_ERRNOS:
        return f"writing under {out}: {reason}" if out else reason
    return None


TRAIN_EXTRA = ("stable_baselines3", "torch", "supersuit", "tensorboard", "rich")  # the `train` extra's packages


def build_parser() -> argparse.ArgumentParser:
    """The ``uavspoof`` parser with every registered sub-command (what ``--help`` shows)."""
    from uavspoof_env.cli import commands as cli_commands

    parser = argparse.ArgumentParser(
        prog="uavspoof",
        description=DESCRIPTION,
        epilog=cli_commands.epilog() or None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _plain_help(sub)

    p = sub.add_parser(
        "escape-time",
        help="escape time from the steady-state covariance",
        description="The escape time k_esc (Definition 1) of a scenario's GPS and IMU set-up, from the steady-state "
        "covariance of the estimator: the steps a UAV that drops GPS keeps its IMU-only estimate within --zeta at significance --alpha.",
    )
    p.add_argument("--scenario", default="paper", help="preset name (paper, paper_literal, random) or a TOML file")
    p.add_argument("--zeta", type=float, default=None, help="tolerance per component (m); default: the scenario's")
    p.add_argument("--alpha", type=float, default=None, help="significance; default: the scenario's (0.01)")
    p.add_argument(
        "--test",
        choices=("position", "full"),
        default=None,
        help="position: the position components only; full: position and velocity; default: the scenario's",
    )
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(func=_escape_time)

    p = sub.add_parser(
        "observation-table",
        help="the observation layout as a Markdown table",
        description="Print the index, name and meaning of every observation field (raw SI units) of a UAV on the "
        "complete graph of --agents UAVs, as the environment card shows it.",
    )
    p.add_argument("--agents", type=int, default=3, help="number of UAVs (sets the neighbour slots)")
    p.set_defaults(func=_observation_table)

    cli_commands.add_commands(sub, taken=OWN_COMMANDS)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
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
    except OSError as err:
        message = _file_error(err, getattr(args, "out", None))
        if message is None:
            raise
        print(f"uavspoof: error: {message}", file=sys.stderr)
        return 1
    except ModuleNotFoundError as err:
        if err.name and err.name.split(".")[0] == "ray":
            print(
                'uavspoof: error: ray is not installed; the ray backend and rllib-ppo need: pip install -e ".[ray]"',
                file=sys.stderr,
            )
            return 2
        if err.name and err.name.split(".")[0] in TRAIN_EXTRA:
            print(
                f"uavspoof: error: {err.name} is not installed; stable-baselines3 training and learned policies need: "
                'pip install -e ".[train]" (BenchMARL: ".[clients]", RLlib: ".[ray]")',
                file=sys.stderr,
            )
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
