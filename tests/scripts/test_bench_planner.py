"""scripts/bench_planner.py refuses bad arguments before any work: one stderr line, exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from quickgrasp.exitcodes import EXIT_BAD_INPUT

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    "argv, names",
    [
        (["--grippers", "9f"], "invalid choice: '9f'"),
        (["--repeats", "0"], "--repeats must be at least 1"),
        (["--ycb", "/nonexistent"], "no YCB meshes under /nonexistent"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(argv, names, tmp_path):
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "bench_planner.py"), "--out", str(tmp_path), *argv],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == EXIT_BAD_INPUT
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("bench_planner.py: error: "), proc.stderr
    assert names in proc.stderr and proc.stdout == ""
