"""Atomic writes and output-path checks: a reader never sees a partial file; bad outputs fail first."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from quickgrasp import shapes
from quickgrasp.cli import EXIT_BAD_INPUT, main
from quickgrasp.errors import OutputError
from quickgrasp.fileio import atomic_open, atomic_path, atomic_write_bytes, atomic_write_text, check_output_path
from quickgrasp.io import save_ply

REPO = Path(__file__).resolve().parents[2]


def test_atomic_write_replaces_the_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "sub" / "a.json"
    atomic_write_text(target, "one")
    atomic_write_bytes(target, b"two", fsync=True)
    assert target.read_bytes() == b"two"
    assert sorted(p.name for p in target.parent.iterdir()) == ["a.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask


def test_a_failed_write_keeps_the_old_file_and_removes_the_temporary(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_open(target, "w") as handle:
        handle.write("half")
        raise RuntimeError("writer died")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_atomic_path_keeps_the_suffix_for_writers_that_detect_formats(tmp_path):
    with atomic_path(tmp_path / "pic.png") as temp:
        assert temp.suffix == ".png" and temp.parent == tmp_path
        temp.write_bytes(b"\x89PNG")
    assert (tmp_path / "pic.png").read_bytes() == b"\x89PNG"


def test_a_symlinked_output_updates_the_file_it_names(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("old")
    (tmp_path / "link.json").symlink_to(real)
    atomic_write_text(tmp_path / "link.json", "new")
    assert (tmp_path / "link.json").is_symlink() and real.read_text() == "new"


def _touch(path: Path) -> None:
    path.write_text("")


@pytest.mark.parametrize(
    "make, kwargs, match",
    [
        (lambda d: (_touch(d / "f"), d / "f" / "plan.json")[1], {}, "is a file, so no folder"),
        (lambda d: (_touch(d / "f"), d / "f" / "a" / "b.json")[1], {}, "is a file, so no folder"),
        (lambda d: d, {}, "is a folder; give a file name"),
        (lambda d: (_touch(d / "f"), d / "f")[1], {"folder": True}, "a folder is wanted"),
        (lambda d: "", {}, "empty path"),
        (lambda d: d / ("x" * 300 + ".json"), {}, "too long"),
    ],
    ids=["folder-under-a-file", "deep-under-a-file", "folder-for-a-file", "file-for-a-folder", "empty", "long-name"],
)
def test_unusable_output_paths_are_refused_with_the_reason(tmp_path, make, kwargs, match):
    with pytest.raises(OutputError, match=match):
        check_output_path(make(tmp_path), **kwargs)
    assert check_output_path(tmp_path / "new" / "deeper" / "plan.json") == tmp_path / "new" / "deeper" / "plan.json"
    assert not (tmp_path / "new").exists()  # checking creates nothing


def test_an_output_that_is_an_input_is_refused_through_symlinks_and_hard_links(tmp_path):
    cloud = tmp_path / "cloud.ply"
    cloud.write_text("x")
    (tmp_path / "sym.ply").symlink_to(cloud)
    os.link(cloud, tmp_path / "hard.ply")
    for out in (cloud, tmp_path / "sym.ply", tmp_path / "hard.ply", tmp_path / "." / "cloud.ply"):
        with pytest.raises(OutputError, match="is the input file"):
            check_output_path(out, inputs=[cloud])
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    with pytest.raises(OutputError, match="symlink loop"):
        check_output_path(tmp_path / "loop")


def test_missing_write_permission_is_refused(tmp_path, monkeypatch):
    """A folder without write permission (simulated: the tests may run as root)."""
    real_access = os.access
    locked = tmp_path / "locked"
    locked.mkdir()
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == locked else real_access(p, mode))
    with pytest.raises(OutputError, match="no write permission"):
        check_output_path(locked / "plan.json")
    with pytest.raises(OutputError, match="no write permission"):
        check_output_path(locked / "new" / "plan.json")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes everywhere")
def test_a_read_only_folder_is_refused_for_real(tmp_path):
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="no write permission"):
            check_output_path(locked / "plan.json")
    finally:
        locked.chmod(0o700)


@pytest.fixture(scope="module")
def box_ply(tmp_path_factory):
    return save_ply(tmp_path_factory.mktemp("box") / "box.ply", shapes.box((0.06, 0.05, 0.12), n=3000).points)


@pytest.mark.parametrize("out", ["file/plan.json", "dir", "box", "same-as-png"])
def test_output_paths_are_checked_before_any_planning(box_ply, tmp_path, capsys, monkeypatch, out):
    """An unusable --out fails at once: the planner is never called, nothing is written."""
    import quickgrasp.planner

    def never(*args, **kwargs):
        raise AssertionError("planned before the output path was checked")

    monkeypatch.setattr(quickgrasp.planner, "plan_with_details", never)
    (tmp_path / "file").write_text("")
    (tmp_path / "dir").mkdir()
    args = {
        "file/plan.json": ["--out", str(tmp_path / "file" / "plan.json")],
        "dir": ["--out", str(tmp_path / "dir")],
        "box": ["--out", str(box_ply)],
        "same-as-png": ["--out", str(tmp_path / "p"), "--png", str(tmp_path / "p")],
    }[out]
    before = box_ply.read_bytes()
    assert main(["plan", str(box_ply), *args]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("quickgrasp: error: --")
    assert box_ply.read_bytes() == before
    assert main(["segment", str(box_ply), "--out", str(box_ply)]) == EXIT_BAD_INPUT
    assert "input file" in capsys.readouterr().err and box_ply.read_bytes() == before


def test_demo_refuses_a_file_as_its_folder_before_any_work(tmp_path, capsys):
    (tmp_path / "f").write_text("keep")
    assert main(["demo", "--out", str(tmp_path / "f")]) == EXIT_BAD_INPUT
    assert "a folder is wanted" in capsys.readouterr().err
    assert (tmp_path / "f").read_text() == "keep"


_WRITER = """
import contextlib, io, sys
from quickgrasp.cli import main
cloud, out, rounds, gripper = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
for _ in range(rounds):
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(["plan", cloud, "--out", out, "--gripper", gripper])
    assert code in (0, 3), code
"""


def test_two_writers_of_one_out_always_leave_one_complete_plan(box_ply, tmp_path):
    """Two processes plan into one --out over many rounds while this one reads it: every read
    is a whole, parseable plan from one of the two writers (never empty, never mixed)."""
    out = tmp_path / "plan.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    writers = [
        subprocess.Popen(
            [sys.executable, "-c", _WRITER, str(box_ply), str(out), "25", g], env=env, stderr=subprocess.PIPE
        )
        for g in ("2f85", "3f-pinch")
    ]
    reads, grippers = 0, set()
    deadline = time.monotonic() + 120
    while any(w.poll() is None for w in writers) and time.monotonic() < deadline:
        if out.exists():
            text = out.read_text()
            plan = json.loads(text)  # raises on a partial or interleaved file
            assert text.endswith("}\n") and plan["status"] in ("ok", "no_grasp")
            grippers.add(plan["gripper"])
            reads += 1
    for w in writers:
        _, err = w.communicate(timeout=120)
        assert w.returncode == 0, err.decode()
    assert reads > 20
    final = json.loads(out.read_text())
    assert final["gripper"] in ("2f85", "3f-pinch")
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]  # no temporary left behind
    assert np.isfinite(final["timing_ms"]["total"])
