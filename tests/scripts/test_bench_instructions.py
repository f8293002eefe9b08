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
    """Run as the script runs it (without valgrind), counting the planner's calls: "plan" plans each
    object with each gripper, "none" loads and samples them without a plan."""
    script = _script()
    count = "import quickgrasp.planner as _p\n_plan, _calls = _p.plan, []\n"
    count += "def _counted(*a, **k):\n    _calls.append(1)\n    return _plan(*a, **k)\n_p.plan = _counted\n"
    child = count + script.CHILD + "\nprint(len(_calls))"
    for mode, plans in (("plan", 4), ("none", 0)):
        out = subprocess.run(
            [sys.executable, "-c", child, str(ycb_root()), mode, "3000", f"{OBJECT},056_tennis_ball", "2f85,3f-pinch"],
            capture_output=True,
            text=True,
            check=True,
        )
        assert out.stdout.strip() == str(plans)


@pytest.mark.slow
@needs_ycb
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
def test_instruction_counts_repeat(tmp_path):
    """Two counts of the same plan agree to 1 % (measured: 0.4 % for this one small plan, the
    arrays' alignment moving NumPy's loops; wall times on this host differ by 20 %)."""
    script = _script()
    counts = []
    for run in range(2):
        out = tmp_path / str(run)
        assert script.main(["--objects", OBJECT, "--grippers", "2f85", "--points", "3000", "--out", str(out)]) == 0
        counts.append(json.loads((out / "bench_instructions.json").read_text())["instructions_per_plan"])
    assert counts[0] > 1e6
    assert abs(counts[0] - counts[1]) <= 1e-2 * counts[0]
