"""Process exit codes of every command and script of both packages (one owner; the README lists them)."""

from __future__ import annotations

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILURE", "EXIT_INTERRUPTED", "EXIT_NO_GRASP", "EXIT_OK"]

#: Success.
EXIT_OK = 0
#: The run itself failed (a download, the testbed, results that differ): the input was fine.
EXIT_FAILURE = 1
#: Bad input or usage: exactly one line on stderr, ``<prog>: error: ...``, naming the fix.
EXIT_BAD_INPUT = 2
#: ``quickgrasp plan``: no grasp exists (the JSON says why).
EXIT_NO_GRASP = 3
#: Stopped by SIGINT (the shell's 128 + 2).
EXIT_INTERRUPTED = 130
