"""Exceptions raised by the planner; every message names the problem and the fix."""

from __future__ import annotations

__all__ = [
    "QuickGraspError",
    "InputError",
    "InputTypeError",
    "OutputError",
    "ConfigError",
    "ConfigTypeError",
    "MissingDependencyError",
]


class QuickGraspError(Exception):
    """Base class of every error QuickGrasp raises on purpose."""


class InputError(QuickGraspError, ValueError):
    """The caller's cloud, file or option is unusable (the message says how to fix it)."""


class InputTypeError(InputError, TypeError):
    """An argument of the wrong type (a complex or string array, ``com=None`` where a
    3-vector is wanted, a config that is not a ``PlannerConfig``)."""


class OutputError(InputError):
    """An output path that cannot be written (found before any work is done)."""


class ConfigError(QuickGraspError, ValueError):
    """A planner or gripper configuration value is out of range or unknown."""


class ConfigTypeError(ConfigError, TypeError):
    """A configuration value of the wrong type (``up = 5``, ``friction = "high"``)."""


class MissingDependencyError(QuickGraspError, ImportError):
    """An optional dependency a feature needs is not installed (the message names the extra to install)."""
