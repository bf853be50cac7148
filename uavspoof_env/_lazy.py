"""Submodules on first use: ``uavspoof_env.views.gymnasium_vector.UAVSpoofVectorEnv(...)`` after
a plain ``import uavspoof_env``, without importing every module (and torch, casadi) up front."""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from typing import Any


def submodules(package: str) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package`` that imports ``package.NAME`` when it exists."""

    def __getattr__(name: str) -> Any:
        if not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}") is not None:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
