"""The policy interface, :class:`uavspoof_env.policy.Policy` (it lives next to the environment,
which flies policies by name; kept importable from here)."""

from __future__ import annotations

from uavspoof_env.policy import Policy

__all__ = ["Policy"]
