"""The ``uavspoof`` sub-commands that other packages register (entry point group
``uavspoof_env.commands``, :mod:`uavspoof_env.registry`): this project's ``baselines`` adds
``reproduce`` and ``detection``, ``agents`` adds ``train``, ``evaluate`` and ``reference-runs``.

A provider's ``add(subparsers)`` adds its parser with ``set_defaults(func=handler)``, the handler
importing what it needs when it runs, so ``--help`` stays fast; ``set_defaults(resume_hint=...)``
is printed after an interruption, with ``{out}`` (the ``--out`` folder) and ``{command}`` (the
command line without ``--resume``) filled in.
"""

from __future__ import annotations

from typing import Any

from uavspoof_env import registry


def add_commands(sub: Any, taken: tuple[str, ...] = ()) -> None:
    """Add every registered sub-command to argparse's sub-parsers ``sub``, in registration order;
    ``taken`` are the names defined by the environment itself (a provider may not redefine them)."""
    for name, add in registry.commands().items():
        if name in taken:
            raise ValueError(f"command {name!r}: defined by uavspoof_env itself; a provider cannot register it again")
        add(sub)


def epilog() -> str:
    """The help's note on where the other sub-commands come from."""
    names = registry.command_names()
    if names:
        return ""
    return "No other sub-commands are registered. " + registry.COMMAND_HINT
