"""Exceptions raised by the testbed; every message names the problem and the fix."""

from __future__ import annotations

from typing import Any

import numpy as np


class SimError(Exception):
    """Base class of every error the testbed raises on purpose."""


class SimTypeError(SimError, TypeError):
    """An argument of the wrong type (e.g. a seed or ``np.random.RandomState`` where a Generator is needed)."""


def check_generator(rng: Any, what: str) -> np.random.Generator:
    """``rng`` if it is a ``numpy.random.Generator``; else SimTypeError naming ``what`` and the fix."""
    if not isinstance(rng, np.random.Generator):
        raise SimTypeError(
            f"{what} needs an explicit numpy.random.Generator (e.g. np.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    return rng


class AssetError(SimError):
    """A mesh, model file or asset folder is missing, unreadable or unusable."""


class SceneError(SimError):
    """A scene cannot be composed, compiled or simulated as asked (e.g. object larger than the table)."""


class OutputError(SimError):
    """An output folder is unusable (a file, not writable) or already holds results (pass --overwrite)."""


class DownloadError(SimError):
    """Fetching or verifying a downloaded archive failed (network, size, integrity, contents)."""


class UnstableError(SceneError):
    """The physics blew up: a MuJoCo warning (bad contact, NaN, overflow) or a non-finite state."""


class ScenarioError(SimError):
    """A scenario file is missing, unreadable, or has an unknown key or a bad value."""


class ConfigError(ScenarioError):
    """A configuration dataclass (ObjectSpec, SceneSpec, CameraMount, CompletionConfig, DepthNoise, RolloutConfig,
    Disturbance, IKConfig, MotionLimits) got a bad value: what a scenario table sets, so a ScenarioError."""


def exit_code(exc: BaseException) -> int:
    """The exit code of a command or script that stopped on ``exc`` (quickgrasp.exitcodes).

    Bad input (a scenario, an asset, a scene that cannot be built as asked, an output folder, or the planner's
    QuickGraspError) is EXIT_BAD_INPUT; any other SimError is a failure of the run, EXIT_FAILURE.
    """
    from quickgrasp.errors import QuickGraspError
    from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_FAILURE

    if isinstance(exc, (ScenarioError, AssetError, SceneError, OutputError, QuickGraspError)):
        return EXIT_BAD_INPUT
    return EXIT_FAILURE
