"""scripts/completion_accuracy.py: bad arguments are one stderr line and exit 2; a run measures a batch's
completed clouds against the true surface, the same on every run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_OK

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "completion_accuracy.py"


def _run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *argv], capture_output=True, text=True, timeout=600, cwd=REPO)


@pytest.mark.parametrize(
    "argv, names",
    [
        (["scenarios/nonexistent_batch.toml"], "nonexistent_batch.toml"),
        (["scenarios/trio_batch.toml", "--poses", "0"], "--poses must be >= 1"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(argv, names, tmp_path):
    proc = _run(*argv, "--out", str(tmp_path / "out"))
    assert proc.returncode == EXIT_BAD_INPUT
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("completion_accuracy.py: error: "), proc.stderr
    assert names in proc.stderr and proc.stdout == ""


def test_the_trio_completed_from_one_view_lies_near_its_surface_and_repeats(tmp_path):
    """trio_batch's first pose of the box, the bottle and the ellipsoid, completed by the superquadric: the
    reconstructed points lie within a few mm of the true surface (90th percentile below 6 mm) and cover most of
    it; a second run gives the same rows."""
    rows = []
    for run in ("a", "b"):
        out = tmp_path / run
        proc = _run("scenarios/trio_batch.toml", "--out", str(out), "--poses", "1", "--no-progress")
        assert proc.returncode == EXIT_OK, proc.stderr
        rows.append(json.loads((out / "accuracy.json").read_text())["rows"])
        assert (out / "accuracy.png").stat().st_size > 0 and "| box |" in (out / "accuracy.md").read_text()
    assert rows[0] == rows[1]
    assert len(rows[0]) == 3
    for row in rows[0]:
        assert row["completion"] == "superquadric" and row["poses"] == 1
        assert row["reconstructed_p90_mm"] < 6.0, row
        assert row["coverage"] > 0.8, row
