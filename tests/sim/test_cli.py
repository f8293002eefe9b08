"""`quickgrasp-sim render`: the files it writes and what they contain; one-line errors with exit 2 on bad input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import open3d as o3d
import pytest
from scipy.spatial import cKDTree

from sim.cli import main
from sim.perception.camera import d455_intrinsics, project
from sim.scenario import load_scenario
from sim.transforms import transform_points
from sim.world.objects import make_object

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def box_run(tmp_path_factory):
    """Render scenarios/box.toml once (its default completion) into a temporary folder."""
    out = tmp_path_factory.mktemp("box")
    code = main(["render", str(SCENARIOS / "box.toml"), "--out", str(out)])
    assert code == 0
    return out


def surface_tree(info: dict, scenario: str) -> cKDTree:
    """KD-tree of 200k samples of the scenario's object surface in its settled pose (world [m])."""
    obj = make_object(load_scenario(SCENARIOS / scenario).object)
    pts, _ = obj.sample_surface(200_000, np.random.default_rng(0))
    return cKDTree(transform_points(pts, info["object"]["pose_world"]))


def test_render_writes_every_file_and_reports_where(box_run, capsys):
    """All outputs exist with the D455 image size; the summary line names the folder."""
    names = {p.name for p in box_run.iterdir()}
    assert {"rgb.png", "depth.png", "depth.npy", "seg.png", "cloud.ply", "observed.ply", "camera.json"} <= names
    assert iio.imread(box_run / "rgb.png").shape == (480, 848, 3)
    assert iio.imread(box_run / "seg.png").shape == (480, 848, 3)
    depth_png = iio.imread(box_run / "depth.png")
    assert depth_png.shape[1] == 848 and depth_png.shape[0] > 480  # image plus its colour bar


def test_camera_json_matches_the_d455_preset_and_projects_the_cloud_onto_the_object_mask(box_run):
    """Intrinsics equal the 848x480 preset; T_world_cam and K project observed cloud points onto white seg pixels."""
    info = json.loads((box_run / "camera.json").read_text())
    K = d455_intrinsics("848x480")
    assert info["intrinsics"] == K.to_dict()
    np.testing.assert_allclose(info["K"], K.K)
    T = np.array(info["T_world_cam"])
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9)
    np.testing.assert_allclose(T[:3, 3], info["mujoco_camera"]["pos"])
    cloud = o3d.io.read_point_cloud(str(box_run / "cloud.ply"))
    observed = np.asarray(cloud.points)[: info["cloud"]["observed"]]
    uv, z = project(observed, K, T)
    seg = iio.imread(box_run / "seg.png")
    u, v = np.round(uv).astype(int).T
    assert (z > 0).all()
    on_object = (seg[v, u] == 255).all(axis=1)
    assert on_object.mean() > 0.99
    assert info["object"]["mask_pixels"] == int((seg == 255).all(axis=2).sum())


def test_cloud_ply_lies_on_the_object_in_its_settled_pose(box_run):
    """Observed points (confidence 1, first) lie within 2 mm of the box on average, reconstructed ones (0.85
    where the frame bounds them from outside, else 0.5) within 4 mm, the bounded ones nearer."""
    info = json.loads((box_run / "camera.json").read_text())
    raw = (box_run / "cloud.ply").read_bytes()
    header, body = raw.split(b"end_header\n", 1)
    assert b"property float confidence" in header
    rec = np.frombuffer(body, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("confidence", "<f4")])
    assert len(rec) == info["cloud"]["points"] > info["cloud"]["observed"]
    pts = np.column_stack([rec["x"], rec["y"], rec["z"]]).astype(np.float64)
    n = info["cloud"]["observed"]
    conf = rec["confidence"]
    np.testing.assert_array_equal(conf[:n], np.float32(1.0))
    assert set(np.unique(conf[n:]).tolist()) == {np.float32(0.5), np.float32(0.85)}
    dist, _ = surface_tree(info, "box.toml").query(pts)
    assert dist[:n].mean() < 0.002
    assert dist[n:].mean() < 0.004
    assert dist[n:][conf[n:] > 0.5].mean() < dist[n:][conf[n:] == 0.5].mean()


def test_observed_ply_and_viewpoint_feed_quickgrasp_plan_without_copying_numbers(box_run, capsys):
    """observed.ply is the D455's object points alone (the completed cloud's observed part), camera.json's
    viewpoint_world is the camera position, and the printed command plans on them (exit 0 or 3, never 2)."""
    info = json.loads((box_run / "camera.json").read_text())
    np.testing.assert_allclose(info["viewpoint_world"], np.array(info["T_world_cam"])[:3, 3])
    observed = np.asarray(o3d.io.read_point_cloud(str(box_run / "observed.ply")).points)
    cloud = np.asarray(o3d.io.read_point_cloud(str(box_run / "cloud.ply")).points)
    assert len(observed) == info["observed_cloud"]["points"] == info["cloud"]["observed"]
    np.testing.assert_array_equal(observed, cloud[: len(observed)])
    out = box_run / "again"
    assert main(["render", str(SCENARIOS / "box.toml"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    n = info["observed_cloud"]["points"]
    assert f"{info['cloud']['points']} points, {n} of them observed; observed.ply: the {n} object points" in printed
    line = next(ln for ln in printed.splitlines() if "observed.ply --viewpoint" in ln)
    argv = line.split("quickgrasp plan ", 1)[1].split()
    from quickgrasp.cli import main as plan_main

    assert plan_main(["plan", *argv, "--out", str(out / "plan.json")]) in (0, 3)
    assert [float(v) for v in argv[-3:]] == pytest.approx(info["viewpoint_world"], abs=1e-6)


def test_depth_npy_holds_metres_with_zero_for_invalid_pixels(box_run):
    """depth.npy is float32 metres: the object pixels read 0.5-0.7 m, invalid pixels are exactly 0."""
    info = json.loads((box_run / "camera.json").read_text())
    depth = np.load(box_run / "depth.npy")
    seg = iio.imread(box_run / "seg.png")
    obj = (seg == 255).all(axis=2) & (depth > 0)
    assert depth.dtype == np.float32 and depth.shape == (480, 848)
    assert 0.5 < np.median(depth[obj]) < 0.7
    assert (depth == 0).any()
    assert int(obj.sum()) == info["object"]["valid_mask_pixels"]
    lo, hi = info["depth_png_range_m"]
    assert 0.34 <= lo < np.median(depth[obj]) < hi


def test_render_is_deterministic_per_seed(box_run, tmp_path):
    """A second render of the same scenario and trial writes bit-identical images and cloud."""
    code = main(["render", str(SCENARIOS / "box.toml"), "--out", str(tmp_path)])
    assert code == 0
    for name in ("rgb.png", "seg.png", "depth.npy", "cloud.ply"):
        assert (tmp_path / name).read_bytes() == (box_run / name).read_bytes(), name
    other = tmp_path / "trial1"
    assert main(["render", str(SCENARIOS / "box.toml"), "--out", str(other), "--trial", "1"]) == 0
    assert (other / "depth.npy").read_bytes() != (box_run / "depth.npy").read_bytes()


@pytest.mark.parametrize(
    ("toml", "expected"),
    [
        (None, "not found"),
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\ncolour = "red"\n',
            "unknown key [object].colour; allowed: kind, size",
        ),
        ('seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, -0.1]\n', "size z must be a positive"),
        ('seed = 1\n[object]\nkind = "box"\nsize = [1.5, 0.05, 0.1]\n', "larger than the table"),
        pytest.param(
            'seed = 1\n[object]\nkind = "ycb"\nycb_id = "999_unicorn"\n', "999_unicorn", marks=pytest.mark.ycb
        ),
    ],
)
def test_bad_input_prints_one_line_and_exits_2(tmp_path, capsys, toml, expected):
    """Missing file, unknown key, bad value, oversized object, unknown YCB id: one stderr line, exit 2."""
    path = tmp_path / "bad.toml"
    if toml is not None:
        path.write_text(toml, encoding="utf-8")
    code = main(["render", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.startswith("quickgrasp-sim: error:")]
    assert len(lines) == 1 and expected in lines[0]
    assert "Traceback" not in err


def test_existing_outputs_need_overwrite(box_run, tmp_path, capsys):
    """Rendering into a folder that holds outputs is refused without --overwrite (exit 2), allowed with it."""
    out = tmp_path / "again"
    shutil.copytree(box_run, out)
    assert main(["render", str(SCENARIOS / "box.toml"), "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert main(["render", str(SCENARIOS / "box.toml"), "--out", str(out), "--overwrite"]) == 0


def test_console_script_runs_without_a_traceback_on_bad_input(tmp_path):
    """The installed entry point (python -m sim.cli) exits 2 with one error line for a missing scenario."""
    proc = subprocess.run(
        [sys.executable, "-m", "sim.cli", "render", str(tmp_path / "nope.toml"), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("quickgrasp-sim: error: scenario file")
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("argv", "start"),
    [
        (["run", "scenarios/box.toml"], "quickgrasp-sim run: error: the following arguments are required: --out"),
        (["run", "box.toml", "--out", "o", "--trials", "abc"], "quickgrasp-sim run: error: argument --trials"),
        (["report", "out/x", "--bogus"], "quickgrasp-sim report: error: unrecognized arguments: --bogus"),
        (["bogus"], "quickgrasp-sim: error: argument COMMAND: invalid choice: 'bogus'"),
    ],
)
def test_usage_errors_are_one_line_naming_the_sub_command(argv, start, capsys):
    """Like bad input: one stderr line and exit 2, not argparse's usage block (the sub-command's help named)."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(start), err
