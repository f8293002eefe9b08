"""Exceptions raised by the testbed; every message names the problem and the fix."""

from __future__ import annotations


class SimError(Exception):
    """Base class of every error the testbed raises on purpose."""


class AssetError(SimError):
    """A mesh, model file or asset folder is missing, unreadable or unusable."""


class SceneError(SimError):
    """A scene cannot be composed, compiled or simulated as asked (e.g. object larger than the table)."""


class DownloadError(SimError):
    """Fetching or verifying a downloaded archive failed (network, size, integrity, contents)."""


class UnstableError(SceneError):
    """The physics blew up: a MuJoCo warning (bad contact, NaN, overflow) or a non-finite state."""


class ScenarioError(SimError):
    """A scenario file is missing, unreadable, or has an unknown key or a bad value."""


def exit_code(exc: BaseException) -> int:
    """The exit code of a command or script that stopped on ``exc`` (quickgrasp.exitcodes).

    Bad input (a scenario, an asset, a scene that cannot be built as asked, or the planner's
    QuickGraspError) is EXIT_BAD_INPUT; any other SimError is a failure of the run, EXIT_FAILURE.
    """
    from quickgrasp.errors import QuickGraspError
    from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_FAILURE

    if isinstance(exc, (ScenarioError, AssetError, SceneError, QuickGraspError)):
        return EXIT_BAD_INPUT
    return EXIT_FAILURE
