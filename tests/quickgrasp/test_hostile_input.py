"""Files, configs and arguments that lie: each class is refused with one line naming the problem."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import quickgrasp as qg
from quickgrasp import shapes
from quickgrasp.cli import EXIT_BAD_INPUT, EXIT_OK, main
from quickgrasp.io import load_cloud, save_ply

XYZ = "property float x\nproperty float y\nproperty float z\n"


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, err.getvalue()


def _refused(argv, match):
    code, err = _run(argv)
    assert code == EXIT_BAD_INPUT, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("quickgrasp: error: "), err
    assert match.lower() in lines[0].lower(), lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    return save_ply(tmp_path_factory.mktemp("box") / "box.ply", shapes.box((0.06, 0.05, 0.12), n=3000).points)


def _npy(header: str, body: bytes) -> bytes:
    header += " " * (117 - len(header)) + "\n"
    return b"\x93NUMPY\x01\x00" + np.uint16(len(header)).tobytes() + header.encode() + body


def _npz_bytes(tmp_path, **arrays) -> bytes:
    np.savez_compressed(tmp_path / "z.npz", **arrays)
    return (tmp_path / "z.npz").read_bytes()


PCD = "VERSION 0.7\nFIELDS {f}\nSIZE {s}\nTYPE {t}\nCOUNT {c}\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA ascii\n"

FILES = {
    "pcd-count-on-x.pcd": (PCD.format(f="x y z", s="4 4 4", t="F F F", c="3 1 1", n=1) + "0 0 0 0 0\n", "COUNT 3"),
    "pcd-repeated-field.pcd": (
        PCD.format(f="x y z x", s="4 4 4 4", t="F F F F", c="1 1 1 1", n=1) + "0 0 0 0\n",
        "given twice",
    ),
    "pcd-points-vs-width.pcd": (
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 5\n"
        "HEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 0\n",
        "WIDTH x HEIGHT",
    ),
    "pcd-missing-value.pcd": (
        PCD.format(f="x y z", s="4 4 4", t="F F F", c="1 1 1", n=2) + "0 0\n0 0 0 1\n",
        "row 0 holds 2",
    ),
    "ply-negative.ply": ("ply\nformat ascii 1.0\nelement vertex -5\n" + XYZ + "end_header\n0 0 0\n", "negative"),
    "ply-smaller.ply": (
        "ply\nformat ascii 1.0\nelement vertex 2\n" + XYZ + "end_header\n0 0 0\n1 1 1\n2 2 2\n",
        "more than the 2",
    ),
    "ply-larger.ply": (
        "ply\nformat ascii 1.0\nelement vertex 4\n" + XYZ + "end_header\n0 0 0\n1 1 1\n",
        "promises 4 vertices",
    ),
    "ply-missing-value.ply": (
        "ply\nformat ascii 1.0\nelement vertex 2\n" + XYZ + "end_header\n0 0\n1 1 1 1\n",
        "row 0 holds 2 values",
    ),
    "ply-binary-smaller.ply": (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 1\n"
        + XYZ.encode()
        + b"end_header\n"
        + np.ones(6, "<f4").tobytes(),
        "bytes follow",
    ),
    "ply-duplicate-x.ply": (
        "ply\nformat ascii 1.0\nelement vertex 1\n" + XYZ + "property float x\nend_header\n0 0 0 0\n",
        "declared twice",
    ),
    "npy-huge.npy": (
        _npy("{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000000, 3), }", b"\0" * 96),
        "claims shape",
    ),
    "npy-damaged.npy": (_npy("{'descr': '<f8', 'fortran_order': False, 'shape': (4, 3", b"\0" * 96), "damaged"),
    "npy-objects.npy": (
        _npy("{'descr': '|O', 'fortran_order': False, 'shape': (4, 3), }", b"\0" * 96),
        "Python objects",
    ),
    "random.npz": (bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8)), "not a valid .npz"),
    "stl-count.stl": (b"\0" * 80 + np.uint32(10**6).tobytes() + b"\0" * 100, "declares 1000000 triangles"),
    "obj-bad-index.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "does not exist"),
}


@pytest.mark.parametrize("name", sorted(FILES))
def test_files_that_lie_exit_2_with_one_line(tmp_path, name):
    content, match = FILES[name]
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    line = _refused(["plan", path], match)
    assert name in line and "allow_pickle" not in line


def test_a_corrupt_compressed_npz_member_and_a_broken_zip_header_exit_2(tmp_path):
    data = bytearray(_npz_bytes(tmp_path, points=np.random.default_rng(0).random((500, 3))))
    member = data.index(b"points.npy") + 40
    data[member : member + 20] = b"\xff" * 20
    (tmp_path / "member.npz").write_bytes(bytes(data))
    _refused(["plan", tmp_path / "member.npz"], "unreadable")
    data = bytearray(_npz_bytes(tmp_path, points=np.zeros((5, 3))))
    central = data.rindex(b"PK\x01\x02")
    data[central : central + 30] = b"\0" * 30
    (tmp_path / "dir.npz").write_bytes(bytes(data))
    _refused(["plan", tmp_path / "dir.npz"], ".npz")


def test_a_npy_file_named_npz_says_to_rename_it(tmp_path):
    np.save(tmp_path / "a.npy", np.zeros((5, 3)))
    (tmp_path / "a.npz").write_bytes((tmp_path / "a.npy").read_bytes())
    _refused(["plan", tmp_path / "a.npz"], "rename it to .npy")


@pytest.mark.parametrize(
    "toml, match",
    [
        ("up = 5\n", "PlannerConfig.up"),
        ("planner = 5\n", "must be a table"),
        ("friction = inf\n", "friction"),
        ("torsion = nan\n", "torsion"),
        ("torque_length = nan\n", "torque_length"),
        ("confidence_weight = nan\n", "confidence_weight"),
        ("force_magnitude = 1e308\n", "force_magnitude"),
        ("svd_threshold = -0.1\n", "svd_threshold"),
        ("support_margin = -0.001\n", "support_margin"),
        ("min_overlap_area = -1e-5\n", "min_overlap_area"),
        ("cone_facets = 200000\n", "cone_facets"),
        ("approach_steps = 1000000\n", "approach_steps"),
        ("min_patch_points = 1\n", "min_patch_points"),
        ("max_grasps = 2.5\n", "max_grasps must be an integer"),
        ('friction = "high"\n', "friction must be a number"),
        ("cost = 3\n", "cost must be a string"),
        ("frction = 0.4\n[planner]\nfriction = 0.4\n", "outside the [planner] table"),
        ("[planner]\nfrction = 0.4\n", "did you mean friction"),
    ],
)
def test_configs_that_lie_exit_2_naming_the_key(box, tmp_path, toml, match):
    (tmp_path / "c.toml").write_text(toml)
    _refused(["plan", box, "--config", tmp_path / "c.toml"], match)


def test_a_config_that_is_not_utf8_exits_2(box, tmp_path):
    (tmp_path / "c.toml").write_bytes(b"friction = 0.4 # \xff\xfe\n")
    _refused(["plan", box, "--config", tmp_path / "c.toml"], "not UTF-8")


def test_a_nan_setting_never_reaches_the_json(box, tmp_path):
    """Valid configs only, so the plan JSON is always standard (a strict parser reads it)."""
    (tmp_path / "c.toml").write_text("confidence_weight = 0.25\n")
    code, _ = _run(["plan", box, "--config", tmp_path / "c.toml", "--out", tmp_path / "p.json"])
    assert code == EXIT_OK

    def strict(token):
        raise ValueError(f"non-standard JSON token {token}")

    json.loads((tmp_path / "p.json").read_text(), parse_constant=strict)


def test_bounded_work_settings_finish_quickly_on_a_noisy_cloud():
    """The smallest allowed patches on a noisy cloud: the patch-pair budget bounds the work."""
    import time

    rng = np.random.default_rng(0)
    pts = shapes.box((0.06, 0.05, 0.12), n=30000, rng=rng).points
    noisy = pts + rng.normal(0, 0.002, pts.shape)
    t0 = time.perf_counter()
    plan = qg.plan(
        noisy, config=qg.PlannerConfig(min_patch_points=3, contacts_per_pair=100, cone_facets=256, approach_steps=360)
    )
    assert time.perf_counter() - t0 < 10.0
    assert plan.status in (qg.Status.OK, qg.Status.NO_GRASP)


# ---------------------------------------------------------------- messages that mislead


def test_nan_normals_are_reported_as_normals_not_points():
    pts = shapes.box(n=3000).points
    with pytest.raises(qg.InputError, match="every normal is NaN"):
        qg.plan(pts, normals=np.full(pts.shape, np.nan))


def test_one_far_outlier_is_reported_as_an_outlier_with_the_fix():
    pts = np.vstack([shapes.box(n=3000).points, [[1e6, 0.0, 0.0]]])
    with pytest.raises(qg.InputError, match="far from the rest.*Remove them") as info:
        qg.plan(pts)
    assert "millimetres" not in str(info.value)
    with pytest.raises(qg.InputError, match="millimetres"):  # a whole cloud in mm is still a unit error
        qg.plan(shapes.box(n=3000).points * 1000)


def test_a_symlink_loop_and_a_dangling_symlink_say_what_they_are(tmp_path):
    (tmp_path / "a.ply").symlink_to(tmp_path / "b.ply")
    (tmp_path / "b.ply").symlink_to(tmp_path / "a.ply")
    _refused(["plan", tmp_path / "a.ply"], "symlink loop")
    (tmp_path / "d.ply").symlink_to(tmp_path / "gone.ply")
    _refused(["plan", tmp_path / "d.ply"], "which does not exist")
    (tmp_path / "c.toml").symlink_to(tmp_path / "c.toml")
    _refused(["plan", tmp_path / "d.ply", "--config", tmp_path / "c.toml"], "symlink loop")


@pytest.mark.parametrize(
    "argv, match",
    [
        (["plan"], "required: CLOUD"),
        (["plan", "x.ply", "--gripper", "2f140"], "unknown gripper '2f140'"),
        (["plan", "x.ply", "--com", "1", "2"], "expected 3 arguments"),
        (["plan", "x.ply", "--bogus"], "unrecognized arguments"),
        (["fly"], "invalid choice"),
        ([], "required"),
        (["plan", ""], "empty path"),
        (["plan", "x.ply", "--mesh-points", "10"], "outside 100..1000000"),
    ],
)
def test_usage_errors_are_one_line(argv, match):
    _refused(argv, match)


def test_no_warning_or_progress_line_precedes_the_error(tmp_path, caplog):
    """A numpy overflow and a log warning during a failing run leave only the error line."""
    big = np.vstack([shapes.box(n=3000).points, [[1e308, -1e308, 1e308]]])
    np.save(tmp_path / "big.npy", big)
    code, err = _run(["plan", tmp_path / "big.npy"])
    assert code == EXIT_BAD_INPUT and err.count("\n") == 1 and "Warning" not in err


def test_nothing_on_stdout_precedes_a_bad_input_error(tmp_path):
    """A cloud in millimetres passes the reader but not the planner: the error is all the run prints."""
    np.save(tmp_path / "mm.npy", 1000.0 * shapes.box(n=2000).points)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["plan", str(tmp_path / "mm.npy")])
    assert code == EXIT_BAD_INPUT and "millimetres" in err.getvalue()
    assert out.getvalue() == ""


def test_a_png_picture_needs_a_png_name(box, tmp_path):
    _refused(["plan", box, "--png", tmp_path / "plan.jpg"], "ending in .png")
    assert not (tmp_path / "plan.jpg").exists()


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
def test_an_output_nothing_can_be_written_to_is_refused_before_planning(box):
    """/proc takes no new files, whatever its permission bits tell root: refused before any work,
    as a file under it and as an output folder."""
    from quickgrasp.errors import OutputError
    from quickgrasp.fileio import check_output_path

    _refused(["plan", box, "--out", "/proc/quickgrasp-probe/plan.json"], "/proc")
    with pytest.raises(OutputError, match="/proc"):
        check_output_path("/proc", folder=True, what="--out")


def test_a_reader_that_goes_away_does_not_lose_the_outputs(box, tmp_path):
    """`quickgrasp plan ... | head -1`: stdout closes early; plan.json is written, the status is the run's."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "quickgrasp.cli", "plan", str(box), "--out", str(tmp_path / "plan.json")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before the run prints anything: the reader has gone
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == EXIT_OK, err
    assert err == ""
    assert json.loads((tmp_path / "plan.json").read_text())["status"] == "ok"


# ---------------------------------------------------------------- the Python API's own errors


@pytest.mark.parametrize(
    "call, error",
    [
        (lambda p: qg.plan(p, com=[0, 0]), qg.InputError),
        (lambda p: qg.plan(p, config=None), qg.ConfigError),
        (lambda p: qg.plan(p, gripper=5), qg.ConfigError),
        (lambda p: qg.PlannerConfig(up=5), qg.ConfigError),
        (lambda p: qg.plan(p.astype(complex)), qg.InputError),
        (lambda p: qg.plan(p.astype(str)), qg.InputError),
        (lambda p: qg.plan(None), qg.InputError),
        (lambda p: qg.plan(p, normals=np.ones(p.shape, complex)), qg.InputError),
    ],
    ids=["com-2", "config-None", "gripper-int", "up-5", "complex", "strings", "None", "complex-normals"],
)
def test_wrong_argument_types_raise_the_packages_errors(call, error):
    pts = shapes.box(n=3000).points
    with pytest.raises(error) as info:
        call(pts)
    assert isinstance(info.value, qg.QuickGraspError)
    assert isinstance(info.value, (ValueError, TypeError))


def test_type_errors_are_also_type_errors():
    with pytest.raises(TypeError):
        qg.plan(shapes.box(n=3000).points, config=None)
    with pytest.raises(TypeError):
        qg.plan(np.zeros((10, 3), complex))


# ---------------------------------------------------------------- meshes


def _box_mesh():
    corners = np.array([[x, y, z] for x in (0, 0.06) for y in (0, 0.05) for z in (0, 0.12)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = np.array([(q[0], q[k], q[k + 1]) for q in quads for k in (1, 2)])
    return corners, quads, tris


def test_meshes_are_sampled_and_planned_deterministically(tmp_path):
    corners, quads, tris = _box_mesh()
    (tmp_path / "box.obj").write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in corners)
        + "".join("f " + " ".join(f"{i + 1}/1" for i in q) + "\n" for q in quads)
    )
    rows = np.zeros(len(tris), dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rows["v"] = corners[tris]
    (tmp_path / "box.stl").write_bytes(b"\0" * 80 + np.uint32(len(tris)).tobytes() + rows.tobytes())
    facets = "".join(
        "facet normal 0 0 0\nouter loop\n"
        + "".join(f"vertex {x} {y} {z}\n" for x, y, z in corners[t])
        + "endloop\nendfacet\n"
        for t in tris
    )
    (tmp_path / "ascii.stl").write_text(f"solid box\n{facets}endsolid box\n")
    faces = "".join(f"3 {a} {b} {c}\n" for a, b, c in tris)
    (tmp_path / "box.ply").write_text(
        f"ply\nformat ascii 1.0\nelement vertex 8\n{XYZ}element face {len(tris)}\n"
        "property list uchar int vertex_indices\nend_header\n"
        + "".join(f"{x} {y} {z}\n" for x, y, z in corners)
        + faces
    )
    clouds = {}
    for name in ("box.obj", "box.stl", "ascii.stl", "box.ply"):
        cloud = load_cloud(tmp_path / name, mesh_points=4000)
        assert len(cloud) == 4000
        assert np.all(cloud.points >= -1e-6) and np.all(cloud.points <= corners.max(axis=0) + 1e-6)
        clouds[name] = cloud.points
        code, _ = _run(["plan", tmp_path / name, "--mesh-points", "4000", "--out", tmp_path / f"{name}.json"])
        assert code == EXIT_OK
    np.testing.assert_array_equal(load_cloud(tmp_path / "box.obj", mesh_points=4000).points, clouds["box.obj"])
    # Same triangles in the same order: the same seeded samples, whatever the format.
    np.testing.assert_allclose(clouds["box.stl"], clouds["ascii.stl"], atol=1e-7)
    a = json.loads((tmp_path / "box.obj.json").read_text())
    b = json.loads((tmp_path / "box.ply.json").read_text())
    assert a["grasps"][0]["width"] == pytest.approx(b["grasps"][0]["width"], abs=1e-9)
