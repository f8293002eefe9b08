"""The command-line contract's usage errors: one line on stderr, exit status 2, naming the
(sub-)command whose --help to read."""

from __future__ import annotations

import pytest

from quickgrasp.exitcodes import EXIT_BAD_INPUT
from quickgrasp.usage import OneLineParser


def _parser() -> OneLineParser:
    parser = OneLineParser(prog="tool")
    parser.add_argument("--level", type=int, default=0)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = sub.add_parser("run")
    run.add_argument("scenario")
    run.add_argument("--trials", type=int, default=1)
    return parser


@pytest.mark.parametrize(
    "argv, line",
    [
        (["run"], "tool run: error: the following arguments are required: scenario (see 'tool run --help')"),
        (["run", "a.toml", "--trials", "x"], "tool run: error: argument --trials: invalid int value: 'x'"),
        # An argument nobody knows is the sub-command's to explain, not the top level's.
        (["run", "a.toml", "--bogus"], "tool run: error: unrecognized arguments: --bogus (see 'tool run --help')"),
        (["fly"], "tool: error: argument COMMAND: invalid choice: 'fly'"),
        (["--level", "1.5", "run", "a"], "tool: error: argument --level: invalid int value: '1.5'"),
    ],
)
def test_a_usage_error_is_one_line_and_exit_2(argv, line, capsys):
    with pytest.raises(SystemExit) as exit_:
        _parser().parse_args(argv)
    assert exit_.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(line), err


def test_good_arguments_parse_as_argparse_would():
    ns = _parser().parse_args(["--level", "2", "run", "a.toml", "--trials", "3"])
    assert (ns.level, ns.command, ns.scenario, ns.trials) == (2, "run", "a.toml", 3)
