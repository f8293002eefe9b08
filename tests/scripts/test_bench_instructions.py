"""scripts/bench_instructions.py: its child plans what it is given, the count repeats (callgrind is
deterministic where the wall clock is not), and a machine without valgrind gets a clear error."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from quickgrasp.exitcodes import EXIT_BAD_INPUT
from quickgrasp.ycb import ycb_objects, ycb_root

REPO = Path(__file__).resolve().parents[2]
OBJECT = "061_foam_brick"

needs_ycb = pytest.mark.skipif(
    not {OBJECT, "056_tennis_ball"} <= set(ycb_objects()), reason="YCB meshes not found (set QUICKGRASP_YCB)"
)


def _script():
    spec = importlib.util.spec_from_file_location("bench_instructions", REPO / "scripts" / "bench_instructions.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_without_valgrind_the_error_says_what_to_install(monkeypatch, capsys):
    script = _script()
    monkeypatch.setattr(script.shutil, "which", lambda name: None)
    assert script.main(["--out", "unused"]) == EXIT_BAD_INPUT
    assert "valgrind not found; install it" in capsys.readouterr().err


@needs_ycb
def test_the_child_plans_each_object_with_each_gripper():
    """Run as the script runs it, without valgrind ("uncounted": no callgrind_control), counting
    the planner's calls: each object with each gripper, once, in that order."""
    script = _script()
    count = "import quickgrasp.planner as _p\n_plan, _calls = _p.plan, []\n"
    count += "def _counted(*a, **k):\n    _calls.append(k['gripper'])\n    return _plan(*a, **k)\n_p.plan = _counted\n"
    child = count + script.CHILD + "\nprint(_calls)"
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            child,
            str(ycb_root()),
            "3000",
            f"{OBJECT},056_tennis_ball",
            "2f85,3f-pinch",
            "uncounted",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    lines = out.stdout.strip().splitlines()
    assert lines[:4] == [f"{OBJECT} 2f85", "056_tennis_ball 2f85", f"{OBJECT} 3f-pinch", "056_tennis_ball 3f-pinch"]
    assert lines[4] == "['2f85', '2f85', '3f-pinch', '3f-pinch']"


@pytest.mark.slow
@needs_ycb
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
def test_instruction_counts_repeat(tmp_path):
    """Two counts of the same plans agree to 0.1 % (measured: 0.01 %, counting only inside plan();
    wall times on this host differ by 20 %), and a pinch plan is counted apart from a 2F-85 one."""
    script = _script()
    counts = []
    for run in range(2):
        out = tmp_path / str(run)
        argv = ["--objects", OBJECT, "--grippers", "2f85", "3f-pinch", "--points", "3000", "--out", str(out)]
        assert script.main(argv) == 0
        record = json.loads((out / "bench_instructions.json").read_text())
        counts.append({p["gripper"]: p["instructions"] for p in record["plans"]})
    for g in ("2f85", "3f-pinch"):
        assert counts[0][g] > 1e7
        assert abs(counts[0][g] - counts[1][g]) <= 1e-3 * counts[0][g]
    assert counts[0]["2f85"] != counts[0]["3f-pinch"]
