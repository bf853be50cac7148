"""Benchmarks that ship as commands: the detection benchmark (``uavspoof detection``,
:mod:`~uavspoof_env.benchmarks.detection`). The measurement scripts of the performance pages are
in the repository's ``benchmarks/`` folder."""

from uavspoof_env._lazy import submodules

__getattr__ = submodules(__name__)
