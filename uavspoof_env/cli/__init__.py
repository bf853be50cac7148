"""The ``uavspoof`` command line (:mod:`~uavspoof_env.cli.main`) and the sub-commands other parts
register (:mod:`~uavspoof_env.cli.commands`)."""

from uavspoof_env.cli.main import main

__all__ = ["main"]
