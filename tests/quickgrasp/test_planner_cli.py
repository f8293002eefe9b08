"""The quickgrasp CLI: documented JSON, exit codes 0/3/2, one-line errors, reproducible output."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import quickgrasp as qg
from quickgrasp import shapes
from quickgrasp.cli import EXIT_BAD_INPUT, EXIT_NO_GRASP, EXIT_OK, main
from quickgrasp.gripper import get_gripper
from quickgrasp.io import load_cloud, save_ply
from quickgrasp.viz import segment_colors


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("clouds")
    box = shapes.box((0.06, 0.05, 0.12), n=5000)
    paths = {
        "box": save_ply(d / "box.ply", box.points),
        "sphere": save_ply(d / "sphere.ply", shapes.sphere(0.1, n=5000).points),  # 20 cm diameter
    }
    np.save(d / "box_nan.npy", np.vstack([box.points, np.full((20, 3), np.nan), np.full((3, 3), np.inf)]))
    paths["box_nan"] = d / "box_nan.npy"
    return paths


@pytest.fixture(scope="module")
def box_json(files, tmp_path_factory):
    """One CLI run on the box: (exit code, JSON dict, stdout)."""
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    return _run_plan(files["box"], out)


def _run_plan(cloud, out, *extra):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["plan", str(cloud), "--out", str(out), *extra])
    return code, json.loads(Path(out).read_text()), buf.getvalue()


def _bad(capsys, argv):
    """Run argv expecting exit 2; return the stderr text."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT, err
    assert "Traceback" not in err
    return err


def test_plan_on_a_box_exits_0_and_writes_the_documented_json(box_json):
    code, plan, stdout = box_json
    assert code == EXIT_OK
    assert plan["status"] == "ok" and plan["reason"]
    assert {"status", "reason", "grasps", "timing_ms", "gripper", "rejections", "stats"} <= set(plan)
    opening = get_gripper("2f85").max_opening
    assert len(plan["grasps"]) >= 1
    for rank, g in enumerate(plan["grasps"]):
        assert g["rank"] == rank
        contacts, normals = np.array(g["contacts"]), np.array(g["normals"])
        assert contacts.shape == (2, 3) and normals.shape == (2, 3)
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
        assert 0 < g["width"] <= opening
        pose = np.array(g["pose"])
        assert pose.shape == (4, 4)
        np.testing.assert_allclose(pose[3], [0, 0, 0, 1])
        np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-9)
        assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
        assert isinstance(g["cost"], float)
        assert set(g["force_closure"]) == {"nguyen", "hull", "svd"}
        assert all(isinstance(v, bool) for v in g["force_closure"].values())
        # a complete cloud (no confidence given): the 2F-85 approaches 12 mm wider than the grasp
        assert g["opening"] == pytest.approx(min(g["width"] + 0.012, opening), abs=1e-12)
    scores = np.array([g["score"] for g in plan["grasps"]])
    # ranked by score up to the band the plan reports (a grasp never follows one that is
    # worse by more than the band: within it, the geometric tie-break decides); on a clean
    # box the band is PlannerConfig.rank_tolerance
    tol = plan["stats"]["rank_tolerance"]
    assert tol == qg.PlannerConfig().rank_tolerance
    assert all(scores[i] <= scores[j] + tol + 1e-9 for i in range(len(scores)) for j in range(i + 1, len(scores)))
    assert all(g["score"] >= g["cost"] for g in plan["grasps"])
    # the box is 60 x 50 x 120 mm: the best grasp spans one of the two narrow sides
    assert min(abs(plan["grasps"][0]["width"] - w) for w in (0.05, 0.06)) < 0.004
    timing = plan["timing_ms"]
    assert "total" in timing and len(timing) >= 3
    stages = sum(v for k, v in timing.items() if k != "total")
    assert 0 < stages <= timing["total"] * 1.0001
    assert "status: ok" in stdout and "ms total" in stdout and "plan.json" in stdout
    best = plan["grasps"][0]
    assert f"(approached {1e3 * best['opening']:.1f} mm open, contact confidence 1.00)" in stdout


def test_two_cli_runs_give_identical_json_apart_from_timings(files, box_json, tmp_path):
    _, first, _ = box_json
    _, second, _ = _run_plan(files["box"], tmp_path / "again.json")
    first, second = dict(first), dict(second)
    assert first.pop("timing_ms").keys() == second.pop("timing_ms").keys()
    assert json.dumps(first, indent=2) == json.dumps(second, indent=2)


def test_a_20_cm_sphere_exits_3_with_the_reason_in_the_json(files, tmp_path):
    code, plan, stdout = _run_plan(files["sphere"], tmp_path / "sphere.json", "--png", str(tmp_path / "s.png"))
    assert code == EXIT_NO_GRASP
    assert plan["status"] == "no_grasp" and plan["grasps"] == []
    assert "wider" in plan["reason"] and "85 mm" in plan["reason"]
    assert "total" in plan["timing_ms"]
    assert "no_grasp" in stdout
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


def test_the_3f_pinch_spans_what_the_2f85_cannot(files, tmp_path):
    """A 102 mm can: no grasp with the 2F-85, a 3-contact pinch with the 3-finger gripper."""
    can = save_ply(tmp_path / "can.ply", shapes.cylinder(0.051, 0.12, n=5000).points)
    code, plan, _ = _run_plan(can, tmp_path / "can2.json")
    assert code == EXIT_NO_GRASP
    code, plan, _ = _run_plan(can, tmp_path / "can3.json", "--gripper", "3f-pinch")
    assert code == EXIT_OK and plan["gripper"] == "3f-pinch"
    assert np.array(plan["grasps"][0]["contacts"]).shape == (3, 3)


def test_nan_and_inf_points_are_dropped(files, tmp_path):
    code, plan, _ = _run_plan(files["box_nan"], tmp_path / "nan.json")
    assert code == EXIT_OK and plan["stats"]["points_in"] == 5023


def test_com_and_config_options_reach_the_planner(files, tmp_path):
    toml = tmp_path / "planner.toml"
    toml.write_text("[planner]\nmax_grasps = 2\nfriction = 0.4\n")
    code, plan, _ = _run_plan(
        files["box"], tmp_path / "c.json", "--config", str(toml), "--com", "0.001", "-0.002", "0.01"
    )
    assert code == EXIT_OK
    assert 1 <= len(plan["grasps"]) <= 2
    np.testing.assert_allclose(plan["stats"]["com"], [0.001, -0.002, 0.01])


def test_file_normals_confidence_and_viewpoint_reach_the_planner(files, tmp_path, monkeypatch):
    """What the file holds (normals, confidence) and --viewpoint are passed to plan_with_details."""
    import quickgrasp.planner

    box = shapes.box((0.06, 0.05, 0.12), n=3000)
    confidence = np.linspace(0.0, 1.0, len(box.points))
    np.savez(tmp_path / "c.npz", points=box.points, normals=box.normals, confidence=confidence)
    seen = {}
    real = quickgrasp.planner.plan_with_details

    def spy(points, **kwargs):
        seen.update(kwargs, points=points)
        return real(points, **kwargs)

    monkeypatch.setattr(quickgrasp.planner, "plan_with_details", spy)
    code = main(["plan", str(tmp_path / "c.npz"), "--viewpoint", "0.5", "0", "0.3", "--gripper", "3f-pinch"])
    assert code in (EXIT_OK, EXIT_NO_GRASP)
    np.testing.assert_array_equal(seen["points"], box.points)
    np.testing.assert_array_equal(seen["normals"], box.normals)
    np.testing.assert_array_equal(seen["confidence"], confidence)
    assert seen["viewpoint"] == (0.5, 0.0, 0.3) and seen["gripper"] == "3f-pinch" and seen["com"] is None


def test_png_option_writes_a_picture(files, tmp_path):
    png = tmp_path / "pics" / "plan.png"
    code = main(["plan", str(files["box"]), "--png", str(png)])
    assert code == EXIT_OK and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000


def test_segment_writes_patches_coloured_by_the_palette(files, tmp_path, capsys):
    import open3d as o3d

    out = tmp_path / "patches.ply"
    png = tmp_path / "patches.png"
    assert main(["segment", str(files["box"]), "--out", str(out), "--png", str(png)]) == EXIT_OK
    assert "patches:" in capsys.readouterr().out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = out.read_bytes().split(b"end_header\n")[0].decode()
    assert "property int patch" in header and "property uchar red" in header
    n = int(header.split("element vertex ")[1].split()[0])
    body = out.read_bytes().split(b"end_header\n", 1)[1]
    names = [line.split()[-1] for line in header.splitlines() if line.startswith("property")]
    types = {"double": "<f8", "uchar": "u1", "int": "<i4"}
    dtype = [(line.split()[-1], types[line.split()[1]]) for line in header.splitlines() if line.startswith("property")]
    table = np.frombuffer(body, dtype=dtype, count=n)
    assert "nx" in names
    labels = table["patch"]
    assert labels.max() >= 5  # a box has six faces
    rgb = np.c_[table["red"], table["green"], table["blue"]]
    np.testing.assert_array_equal(rgb, segment_colors(labels.astype(np.int64)))
    pcd = o3d.io.read_point_cloud(str(out))
    np.testing.assert_array_equal(np.asarray(pcd.points), load_cloud(out).points)


def test_demo_writes_its_files_and_plan_reproduces_them(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == EXIT_OK
    stdout = capsys.readouterr().out
    for name in ("cloud.ply", "plan.json", "plan.png", "patches.ply", "patches.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0
        assert name in stdout
    demo = json.loads((out / "plan.json").read_text())
    assert demo["status"] == "ok" and demo["gripper"] == "2f85"
    code, again, _ = _run_plan(out / "cloud.ply", tmp_path / "again.json")
    assert code == EXIT_OK
    demo.pop("timing_ms")
    again.pop("timing_ms")
    assert demo == again


# ---------------------------------------------------------------- bad input: exit 2, one line


def test_bad_files_exit_2_with_one_line_and_no_traceback(tmp_path, capsys):
    cases = {
        "empty.ply": (b"", "empty"),
        "mesh.dae": (b"<COLLADA/>\n", "unknown point-cloud format"),
        "points.obj": (b"v 0 0 0\n", "no faces"),
        "corrupt.ply": (
            b"ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
            b"property float z\nend_header\n0 0 0\n",
            "promises 5 vertices",
        ),
        "wrong.npy": (None, r"shape \(N, 3\) or \(N, 6\)"),
        "garbage.pcd": (b"\x00\x01 not a cloud", "not a PCD"),
    }
    np.save(tmp_path / "wrong.npy", np.zeros((100, 2)))
    for name, (content, match) in cases.items():
        path = tmp_path / name
        if content is not None:
            path.write_bytes(content)
        err = _bad(capsys, ["plan", str(path)])
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("quickgrasp: error: "), err
        assert name in lines[0]
        import re

        assert re.search(match, lines[0]), lines[0]
    assert "does not exist" in _bad(capsys, ["plan", str(tmp_path / "missing.ply")])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: np.full((100, 3), np.nan), "NaN"),
        (lambda: shapes.sphere(n=20).points, "at least"),
        (lambda: np.c_[np.random.default_rng(0).random((2000, 2)) * 0.1, np.zeros(2000)], "plane"),
        (lambda: shapes.box(n=3000).points * 1000.0, "millimetres"),
        (lambda: np.c_[np.linspace(0, 0.1, 500), np.linspace(0, 0.1, 500), np.zeros(500)], "line"),
    ],
    ids=["all-nan", "too-few", "one-plane", "millimetres", "line"],
)
def test_unusable_clouds_exit_2_with_the_planners_message(tmp_path, capsys, make, match):
    path = tmp_path / "c.npy"
    np.save(path, make())
    err = _bad(capsys, ["plan", str(path), "--out", str(tmp_path / "never.json")])
    assert err.startswith("quickgrasp: error: ") and match in err and err.count("\n") == 1
    assert not (tmp_path / "never.json").exists()


def test_bad_options_exit_2(files, tmp_path, capsys):
    bad_toml = tmp_path / "bad.toml"
    bad_toml.write_text("friction = -1\n")
    assert "friction" in _bad(capsys, ["plan", str(files["box"]), "--config", str(bad_toml)])
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("frction = 0.4\n")
    assert "unknown key" in _bad(capsys, ["plan", str(files["box"]), "--config", str(unknown)])
    assert "does not exist" in _bad(capsys, ["plan", str(files["box"]), "--config", str(tmp_path / "no.toml")])
    assert "unknown gripper '2f140'" in _bad(capsys, ["plan", str(files["box"]), "--gripper", "2f140"])
    assert "required" in _bad(capsys, ["segment", str(files["box"])])  # --out missing
    _bad(capsys, ["plan", str(files["box"]), "--com", "1", "2"])
    assert "not a finite number" in _bad(capsys, ["plan", str(files["box"]), "--viewpoint", "inf", "0", "0"])
    assert "not a number" in _bad(capsys, ["plan", str(files["box"]), "--com", "0", "x", "0"])
    _bad(capsys, [])


def test_unwritable_output_exits_2(files, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    err = _bad(capsys, ["plan", str(files["box"]), "--out", str(blocker / "plan.json")])
    assert err.startswith("quickgrasp: error: ")


def test_unexpected_errors_keep_their_traceback(files, monkeypatch):
    """Only QuickGraspError/OSError become one-line errors; bugs still surface."""
    import quickgrasp.planner

    def boom(*args, **kwargs):
        raise RuntimeError("bug")

    monkeypatch.setattr(quickgrasp.planner, "plan_with_details", boom)
    with pytest.raises(RuntimeError, match="bug"):
        main(["plan", str(files["box"])])


def test_help_and_version_exit_0(capsys):
    assert main(["--help"]) == 0
    assert "plan" in capsys.readouterr().out
    assert main(["--version"]) == 0
    assert "quickgrasp" in capsys.readouterr().out


def test_console_script_runs_in_a_subprocess(files, tmp_path):
    exe = Path(sys.executable).parent / "quickgrasp"
    assert exe.is_file(), f"console script missing at {exe}; pip install -e ."
    env = dict(os.environ)
    # Import this checkout's package even if the venv's editable install points elsewhere.
    repo = Path(__file__).resolve().parents[2]
    env["PYTHONPATH"] = os.pathsep.join([str(repo), *filter(None, [env.get("PYTHONPATH")])])
    ok = subprocess.run(
        [str(exe), "plan", str(files["box"]), "--out", str(tmp_path / "p.json")],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert ok.returncode == 0, ok.stderr
    assert json.loads((tmp_path / "p.json").read_text())["status"] == "ok"
    bad = subprocess.run(
        [str(exe), "plan", str(tmp_path / "nothing.xyz")], capture_output=True, text=True, env=env, timeout=120
    )
    assert bad.returncode == 2
    assert bad.stderr.strip().count("\n") == 0 and bad.stderr.startswith("quickgrasp: error: ")
    assert "Traceback" not in bad.stderr


REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("preset", ["2f85", "3f-pinch"])
def test_a_presets_gripper_file_plans_exactly_as_its_name(files, tmp_path, preset):
    """assets/grippers/<preset>.toml is the preset field for field, and plans the box to the same JSON."""
    path = REPO / "assets" / "grippers" / f"{preset}.toml"
    assert qg.load_gripper(path) == get_gripper(preset)
    _, by_name, _ = _run_plan(files["box"], tmp_path / "name.json", "--gripper", preset)
    code, by_file, _ = _run_plan(files["box"], tmp_path / "file.json", "--gripper", str(path))
    assert code == EXIT_OK
    by_name.pop("timing_ms"), by_file.pop("timing_ms")
    assert json.dumps(by_file) == json.dumps(by_name)


def _gripper_file(tmp_path, filename="narrow.toml", **changes):
    """The 2F-85's file with ``changes`` (key -> TOML value text) in place of its values."""
    lines = []
    for line in (REPO / "assets" / "grippers" / "2f85.toml").read_text().splitlines():
        key = line.split("=")[0].strip()
        lines.append(f"{key} = {changes.pop(key)}" if key in changes else line)
    lines += [f"{k} = {v}" for k, v in changes.items()]
    path = tmp_path / filename
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_narrower_gripper_file_finds_the_box_too_wide(files, tmp_path):
    """A 45 mm opening on the 60 x 50 x 120 mm box: no grasp, exit 3, the reason names the gripper (the
    file's name), its opening and the box's 50 mm; at 65 mm only the 50 mm faces fit (the 60 mm ones
    leave less than the 5 mm clearance), and every grasp squeezes them."""
    narrow = _gripper_file(tmp_path, "narrow-45.toml", max_opening="0.045", palm_width="0.069")
    code, plan, stdout = _run_plan(files["box"], tmp_path / "n.json", "--gripper", str(narrow))
    assert code == EXIT_NO_GRASP and plan["gripper"] == "narrow-45" and plan["cause"] == "too_wide"
    assert "narrow-45 opening" in plan["reason"] and "50 mm" in plan["reason"] and "45 mm" in plan["reason"]
    wider = _gripper_file(tmp_path, "w65.toml", max_opening="0.065", palm_width="0.089", name='"wide-65"')
    code, plan, _ = _run_plan(files["box"], tmp_path / "w.json", "--gripper", str(wider))
    assert code == EXIT_OK and plan["gripper"] == "wide-65" and len(plan["grasps"]) > 1
    assert all(abs(g["width"] - 0.050) < 0.005 for g in plan["grasps"])


def test_a_gripper_file_without_a_name_takes_its_stem(tmp_path):
    """The templates leave the name to the file: a copy under another name is named after itself."""
    text = (REPO / "assets" / "grippers" / "2f85.toml").read_text()
    assert "\nname =" not in text
    (tmp_path / "hand_x.toml").write_text(text)
    assert qg.load_gripper(tmp_path / "hand_x.toml").name == "hand_x"
    (tmp_path / "named.toml").write_text(text.replace("[gripper]\n", '[gripper]\nname = "hand-y"\n'))
    assert qg.load_gripper(tmp_path / "named.toml").name == "hand-y"


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"max_openin": "0.05"}, r"unknown key\(s\) max_openin \(did you mean max_opening\?\)"),
        ({"max_opening": '"85mm"'}, r"max_opening must be a number \(metres\), got '85mm'"),
        ({"max_opening": "true"}, r"max_opening must be a number"),
        ({"max_opening": "85"}, r"max_opening 85.0 m is implausible for a gripper; lengths are metres"),
        ({"preshape_clearance": '"closed"'}, r"preshape_clearance is a length in metres, or 'open'"),
        ({"contact_model": '"suction"'}, r"contact_model 'suction' is unknown"),
        ({"min_opening": "0.09"}, r"0 <= min_opening < max_opening"),
        ({"clearance": "nan"}, r"clearance must be a finite length in metres, got nan"),
        ({"palm_width": "inf"}, r"palm_width must be a finite length"),
        ({"clearance": "1"}, r"lengths are metres"),
        ({"clearance": "0.2"}, r"clearance must be in \[0, max_opening - min_opening\)"),
        ({"clearance": "-0.05"}, r"clearance must be in"),
        ({"pad_width": "22"}, r"pad_width 22.0 m is implausible for a gripper; lengths are metres"),
        ({"pinch_spacing": "-0.01"}, r"pinch_spacing must be >= 0"),
    ],
)
def test_a_bad_gripper_file_exits_2_naming_the_file_and_key(files, tmp_path, capsys, changes, message):
    import re

    path = _gripper_file(tmp_path, **changes)
    err = _bad(capsys, ["plan", str(files["box"]), "--gripper", str(path)])
    assert re.search(message, err) and str(path) in err and err.count("\n") == 1


def test_planner_settings_in_a_gripper_file_are_refused(files, tmp_path, capsys):
    """A [planner] table beside [gripper] would be ignored: the error says it belongs in its own file."""
    path = _gripper_file(tmp_path)
    path.write_text(path.read_text() + "\n[planner]\nfriction = 0.5\n")
    err = _bad(capsys, ["plan", str(files["box"]), "--gripper", str(path)])
    assert "[planner] does not belong in a gripper file" in err and "give each its own file" in err


def test_a_gripper_file_missing_fields_names_them(files, tmp_path, capsys):
    (tmp_path / "short.toml").write_text("max_opening = 0.05\n")
    err = _bad(capsys, ["plan", str(files["box"]), "--gripper", str(tmp_path / "short.toml")])
    assert "missing min_opening, pad_width" in err
    assert "does not exist" in _bad(capsys, ["plan", str(files["box"]), "--gripper", str(tmp_path / "no.toml")])
    # A path without the suffix is a path too: a folder, a missing file are named as such.
    assert "folder" in _bad(capsys, ["plan", str(files["box"]), "--gripper", str(tmp_path)])
    assert "does not exist" in _bad(capsys, ["plan", str(files["box"]), "--gripper", str(tmp_path / "mine")])
