"""Policies and ``uavspoof`` sub-commands by name, filled by the packages built on the environment.

The environment package imports none of the packages that fly it: they register what they add
under a name, as entry points in their ``pyproject.toml``, and this module finds them with
:func:`importlib.metadata.entry_points`, importing a provider only when one of its names is used
(``import uavspoof_env`` stays light).

- ``uavspoof_env.policies`` (:data:`POLICY_GROUP`): ``name = "module:factory"``, a factory
  ``(env, **options) -> Policy`` (:class:`uavspoof_env.policy.Policy`); used by
  :func:`make_policy` and by ``others="name"`` of ``UAVSpoof-SingleAgent-v0``. This project's
  ``baselines`` package registers ``bilevel``, ``pd_only`` and ``pd_detect``.
- ``uavspoof_env.commands`` (:data:`COMMAND_GROUP`): ``name = "module:add"``, a function
  ``add(subparsers)`` that adds the sub-command ``uavspoof name`` to argparse's sub-parsers (its
  handler in ``set_defaults(func=...)``, optionally a ``resume_hint``, see :mod:`uavspoof_env.cli`).
  ``baselines`` registers ``reproduce`` and ``detection``, ``agents`` ``train``, ``evaluate`` and
  ``reference-runs``.

Entry points are read from the installed metadata, so the project must be installed
(``pip install -e .``, again after an entry point is added). At run time,
:func:`register_policy` and :func:`register_command` add (or, with ``replace=True``, override)
a name for the current process.

>>> from uavspoof_env import registry
>>> registry.register_policy("hover", lambda env, **kw: Hover(env, **kw))
>>> env = gymnasium.make("UAVSpoof-SingleAgent-v0", others="hover")
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from importlib import metadata
from typing import Any

POLICY_GROUP = "uavspoof_env.policies"
COMMAND_GROUP = "uavspoof_env.commands"

# what an unknown name's error says: who provides this project's names, and how to add one
POLICY_HINT = (
    "The project's baselines package registers bilevel, pd_only and pd_detect when the project is "
    "installed (pip install -e .); add another with uavspoof_env.registry.register_policy(name, factory)"
)
COMMAND_HINT = (
    "The project's baselines package registers reproduce and detection, and agents train, evaluate and "
    "reference-runs, when the "
    "project is installed (pip install -e .); add another with uavspoof_env.registry.register_command(name, add)"
)
_HINTS = {POLICY_GROUP: POLICY_HINT, COMMAND_GROUP: COMMAND_HINT}


@functools.cache
def _entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    """The installed entry points of ``group`` by name (the first distribution on ``sys.path`` wins)."""
    found: dict[str, metadata.EntryPoint] = {}
    for ep in metadata.entry_points(group=group):
        found.setdefault(ep.name, ep)
    return found


class _Names:
    """One group: entry points (loaded on first use) and names registered at run time."""

    def __init__(self, group: str, what: str):
        self.group, self.what = group, what
        self._added: dict[str, Callable[..., Any]] = {}  # at run time, in front of the entry points
        self._loaded: dict[str, Callable[..., Any]] = {}

    def names(self) -> list[str]:
        """Installed names in their metadata order, then the ones added at run time."""
        return list(dict.fromkeys([*_entry_points(self.group), *self._added]))

    def get(self, name: str, label: str) -> Callable[..., Any]:
        if not isinstance(name, str):
            raise TypeError(f"{label}: expected a {self.what} name (str), got {name!r}")
        if name in self._added:
            return self._added[name]
        if name not in self._loaded:
            ep = _entry_points(self.group).get(name)
            if ep is None:  # installed since the names were read (a pip install in a running notebook)?
                refresh()
                ep = _entry_points(self.group).get(name)
            if ep is None:
                raise ValueError(f"{label}: unknown {self.what} {name!r}; registered: {self.names()}. {_HINTS[self.group]}")
            obj = ep.load()
            if not callable(obj):
                raise TypeError(f"{label}: the entry point {ep.name} = {ep.value!r} of {self.group!r} is not callable")
            self._loaded[name] = obj
        return self._loaded[name]

    def add(self, name: str, obj: Callable[..., Any], replace: bool) -> None:
        if not isinstance(name, str) or not name:
            raise TypeError(f"name: expected a non-empty str, got {name!r}")
        if not callable(obj):
            raise TypeError(f"{name}: expected a callable {self.what} factory, got {obj!r}")
        if not replace and name in self.names():
            raise ValueError(f"{name}: a {self.what} of this name is already registered; pass replace=True to override it")
        self._added[name] = obj

    def remove(self, name: str) -> None:
        if name not in self._added:
            raise ValueError(f"{name}: no {self.what} of this name was registered at run time (installed ones stay)")
        del self._added[name]


_policies = _Names(POLICY_GROUP, "policy")
_commands = _Names(COMMAND_GROUP, "command")


# policies ----------------------------------------------------------------------------------------
def policy_names() -> list[str]:
    """The policy names :func:`make_policy` (and ``others=``) accept."""
    return _policies.names()


def policy_factory(name: str, label: str = "policy") -> Callable[..., Any]:
    """The factory ``(env, **options) -> Policy`` registered as ``name`` (its provider imported now).

    Raises ValueError, starting with ``label``, for an unknown name."""
    return _policies.get(name, label)


def make_policy(name: str, env: Any, **options: Any) -> Any:
    """The policy ``name`` for ``env`` (anything with ``config`` and ``possible_agents``), built by
    its registered factory with ``options``."""
    return policy_factory(name)(env, **options)


def register_policy(name: str, factory: Callable[..., Any], *, replace: bool = False) -> None:
    """Register ``factory(env, **options) -> Policy`` as ``name`` for this process (a
    :class:`~uavspoof_env.policy.Policy` subclass is a factory). An installed or earlier name is
    refused unless ``replace=True``."""
    _policies.add(name, factory, replace)


def unregister_policy(name: str) -> None:
    """Forget a policy registered with :func:`register_policy` (an installed one comes back)."""
    _policies.remove(name)


# commands ----------------------------------------------------------------------------------------
def command_names() -> list[str]:
    return _commands.names()


def commands() -> dict[str, Callable[[Any], None]]:
    """``{name: add(subparsers)}`` of every registered sub-command (their providers imported now)."""
    return {name: _commands.get(name, "command") for name in _commands.names()}


def register_command(name: str, add: Callable[[Any], None], *, replace: bool = False) -> None:
    """Register ``add(subparsers)``, which adds the sub-command ``name``, for this process."""
    _commands.add(name, add, replace)


def unregister_command(name: str) -> None:
    _commands.remove(name)


def refresh() -> None:
    """Read the installed entry points again (after a ``pip install`` in the running process; a
    lookup of an unknown name does it before it gives up)."""
    _entry_points.cache_clear()
    _policies._loaded.clear()
    _commands._loaded.clear()
