"""Exceptions raised by the planner; every message names the problem and the fix."""

from __future__ import annotations


class QuickGraspError(Exception):
    """Base class of every error QuickGrasp raises on purpose."""


class InputError(QuickGraspError, ValueError):
    """The caller's cloud, file or option is unusable (the message says how to fix it)."""


class ConfigError(QuickGraspError, ValueError):
    """A planner or gripper configuration value is out of range or unknown."""
