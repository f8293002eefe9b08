"""argparse with the command-line contract's usage errors (:mod:`quickgrasp.exitcodes`): one line on
stderr, ``<prog>: error: <problem> (see '<prog> --help')``, exit status 2, instead of argparse's usage
block. Every command and script of both packages parses its arguments with :class:`OneLineParser`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import NoReturn

from quickgrasp.exitcodes import EXIT_BAD_INPUT

__all__ = ["OneLineParser"]


class OneLineParser(argparse.ArgumentParser):
    """An ``argparse.ArgumentParser`` whose usage errors are one line (sub-commands made with
    ``add_subparsers`` are of the same class). An argument no parser knows is reported by the
    innermost sub-command given, whose ``--help`` is the one to read (argparse does not say where
    on the line the argument stood)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")

    def parse_args(  # type: ignore[override]  # the one signature the commands use
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> argparse.Namespace:
        ns, extra = self.parse_known_args(args, namespace)
        if extra:
            self.command_parser(ns).error(f"unrecognized arguments: {' '.join(extra)}")
        return ns

    def command_parser(self, ns: argparse.Namespace) -> argparse.ArgumentParser:
        """The innermost (sub-)command parser that ``ns`` was parsed by."""
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):  # the one way argparse exposes them
                chosen = action.choices.get(getattr(ns, action.dest, None) or "")
                if isinstance(chosen, OneLineParser):
                    return chosen.command_parser(ns)
                if chosen is not None:
                    return chosen
        return self
