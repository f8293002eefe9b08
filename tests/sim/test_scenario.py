"""Scenario TOML files: strict keys and values, defaults, shipped scenarios, random streams, pose sampling."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from quickgrasp.gripper import get_gripper
from sim.perception.camera import d455_intrinsics, optical_pose
from sim.perception.completion import CompletionConfig
from sim.perception.depth_noise import DepthNoise
from sim.scenario import (
    DEFAULT_EYE_OFFSET,
    STREAM_NAMES,
    ScenarioError,
    camera_mount,
    load_scenario,
    parse_scenario,
    sample_object_pose,
    scenario_digest,
    streams,
)
from sim.world.objects import make_object
from sim.world.scene import SceneSpec

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SHIPPED = ("box", "bottle", "ellipsoid", "ycb_mustard")
GRIPPER_OPENING = get_gripper("2f85").max_opening  # the planner's 2F-85 stroke [m]


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_minimal_scenario_takes_every_default_from_code():
    """seed + object kind/size is a full scenario; every other table holds the dataclass defaults."""
    sc = parse_scenario({"seed": 4, "object": {"kind": "box", "size": [0.05, 0.05, 0.1]}}, label="mini.toml")
    assert sc.name == "mini"
    assert sc.scene == SceneSpec()
    assert sc.camera.noise == DepthNoise()
    assert sc.completion == CompletionConfig()
    assert sc.object.size == (0.05, 0.05, 0.1)


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.ycb) if n.startswith("ycb") else n for n in SHIPPED]
)
def test_shipped_scenarios_load_and_their_objects_fit_the_2f85(name):
    """Each shipped scenario parses, names itself, and its object is narrower than 85 mm across some horizontal axis."""
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    assert sc.name == name
    obj = make_object(sc.object)
    lo, hi = obj.visual.bounds
    horizontal = (hi - lo)[:2]
    assert horizontal.min() < GRIPPER_OPENING - 0.01
    assert hi[2] - lo[2] > 0.04  # tall enough to pinch above the table


def test_the_real_world_trio_has_the_papers_sizes():
    """Box 60 x 50 x 120 mm, a 65 mm / 500 ml-class bottle, an ellipsoid of semi-axes 45, 35, 25 mm."""
    box = make_object(load_scenario(SCENARIOS / "box.toml").object)
    np.testing.assert_allclose(box.extents, [0.06, 0.05, 0.12], atol=1e-9)
    bottle = make_object(load_scenario(SCENARIOS / "bottle.toml").object)
    assert bottle.extents[:2] == pytest.approx([0.065, 0.065], abs=1e-3)
    assert 0.45e-3 < bottle.visual.volume < 0.75e-3  # m^3: a 500 ml bottle's outer volume
    ell = make_object(load_scenario(SCENARIOS / "ellipsoid.toml").object)
    assert sorted(ell.extents) == pytest.approx([0.05, 0.07, 0.09], abs=2e-3)


def test_unknown_key_names_the_file_the_key_and_the_allowed_keys(tmp_path):
    """The message reads 'scenario box.toml: unknown key [object].colour; allowed: kind, size, ...'."""
    path = write(tmp_path, 'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\ncolour = "red"\n', "box.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value).startswith("scenario box.toml: unknown key [object].colour; allowed: kind, size, ycb_id,")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n[trial]\nn = 3\n',
            "unknown key [trial]; allowed: seed, object, name, description, scene, pose, camera, completion",
        ),
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n[camera.noise]\nsigma = 0.1\n',
            "unknown key [camera.noise].sigma; allowed: enabled, subpixel, baseline",
        ),
        ('[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n', "missing key seed"),
        ('seed = "one"\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n', 'seed = "one" is not an integer'),
        ('seed = -1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n', "seed must be an integer in [0"),
        ("seed = 1\n[object]\nsize = [0.05, 0.05, 0.1]\n", "missing key [object].kind"),
        ('seed = 1\n[object]\nkind = "pyramid"\n', "use one of box, cylinder, ellipsoid, bottle, mug, ycb"),
        ('seed = 1\n[object]\nkind = "box"\nsize = 0.05\n', "[object].size = 0.05 is not an array of numbers"),
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n[camera]\npreset = "640x480"\n',
            "[camera].preset = '640x480' is unknown; allowed: 848x480, 1280x720",
        ),
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n[camera]\neye = [1.0, 2.0]\n',
            "[camera].eye = [1.0, 2.0] is not an array of 3 numbers",
        ),
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n[completion]\nmethod = "mcc"\n',
            "completion method 'mcc' is unknown; allowed: none, oracle, multiview, mirror",
        ),
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n[pose]\nx = [0.1, -0.1]\n',
            "[pose].x = [0.1, -0.1] must be two finite numbers with low <= high",
        ),
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n[pose]\ny = [-0.1, 0.9]\n',
            "[pose].y = [-0.1, 0.9] leaves the table",
        ),
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n[scene]\ntimestep = 0.01\n',
            "[scene]: SceneSpec.timestep must be in (0, 0.002]",
        ),
        (
            'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n[camera.noise]\nbaseline = true\n',
            "[camera.noise].baseline = true is not a number",
        ),
        ('seed = 1\n[object\nkind = "box"\n', "not valid TOML"),
    ],
)
def test_bad_keys_and_values_are_errors_naming_them(tmp_path, text, expected):
    """Each malformed scenario raises ScenarioError with a message naming the key and what is allowed."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text))
    message = str(info.value)
    assert message.startswith("scenario case.toml: ")
    assert expected in message
    assert "\n" not in message


def test_a_missing_scenario_file_is_an_error_naming_it(tmp_path):
    """A path that does not exist gives a ScenarioError naming the path."""
    with pytest.raises(ScenarioError, match="nosuch.toml not found"):
        load_scenario(tmp_path / "nosuch.toml")


def test_streams_repeat_per_seed_and_trial_and_differ_otherwise():
    """Same (seed, trial): identical draws; another trial or seed: different; streams differ from each other."""
    a, b = streams(7, 0), streams(7, 0)
    for name in STREAM_NAMES:
        np.testing.assert_array_equal(getattr(a, name).random(5), getattr(b, name).random(5))
    first = streams(7, 0).pose.random(5)
    assert not np.array_equal(first, streams(7, 1).pose.random(5))
    assert not np.array_equal(first, streams(8, 0).pose.random(5))
    draws = [getattr(streams(7, 0), name).random(5) for name in STREAM_NAMES]
    assert len({d.tobytes() for d in draws}) == len(STREAM_NAMES)
    # The trial's sequence is the trial-th child of SeedSequence(seed).spawn().
    child = np.random.SeedSequence(7).spawn(3)[2].spawn(len(STREAM_NAMES))[0]
    np.testing.assert_array_equal(np.random.default_rng(child).random(5), streams(7, 2).pose.random(5))


def test_sampled_poses_stay_in_range_and_rest_on_the_table():
    """Sampled object centres lie inside the offset ranges, yaw inside its range, the box bottom on the table."""
    sc = load_scenario(SCENARIOS / "box.toml")
    obj = make_object(sc.object)
    rng = np.random.default_rng(0)
    cx, cy = sc.scene.table_center
    for _ in range(20):
        pose = sample_object_pose(sc, obj, rng)
        # Box mesh is centred in x, y: the frame origin is the bounding-box centre.
        assert sc.pose.x[0] <= pose[0] - cx <= sc.pose.x[1]
        assert sc.pose.y[0] <= pose[1] - cy <= sc.pose.y[1]
        assert pose[2] == pytest.approx(sc.scene.table_top_z + sc.pose.clearance, abs=1e-9)
        yaw = math.degrees(2 * math.atan2(pose[6], pose[3]))
        assert sc.pose.yaw_deg[0] - 1e-9 <= yaw <= sc.pose.yaw_deg[1] + 1e-9
    np.testing.assert_array_equal(
        sample_object_pose(sc, obj, np.random.default_rng(3)), sample_object_pose(sc, obj, np.random.default_rng(3))
    )


@pytest.mark.ycb
def test_ycb_poses_place_the_bounding_box_centre_not_the_mesh_origin():
    """The mustard mesh origin is off-centre; a fixed zero offset puts its bounding-box centre at the table centre."""
    sc = load_scenario(SCENARIOS / "ycb_mustard.toml")
    fixed = parse_scenario(
        {
            "seed": 1,
            "object": {"kind": "ycb", "ycb_id": "006_mustard_bottle"},
            "pose": {"x": [0.0, 0.0], "y": [0.0, 0.0], "yaw_deg": [90.0, 90.0]},
        }
    )
    obj = make_object(sc.object)
    pose = sample_object_pose(fixed, obj, np.random.default_rng(0))
    lo, hi = obj.visual.bounds
    centre = 0.5 * (lo + hi)
    world_centre_xy = pose[:2] + np.array([-centre[1], centre[0]])  # yaw 90 deg: (x, y) -> (-y, x)
    np.testing.assert_allclose(world_centre_xy, fixed.scene.table_center, atol=1e-9)


def test_camera_mount_defaults_to_the_documented_mount_and_honours_eye_and_target():
    """Default: DEFAULT_EYE_OFFSET from 5 cm above the table centre; explicit eye/target and the HD preset are used."""
    sc = parse_scenario({"seed": 1, "object": {"kind": "box", "size": [0.05, 0.05, 0.1]}})
    mount = camera_mount(sc)
    target = np.array([*sc.scene.table_center, sc.scene.table_top_z + 0.05])
    np.testing.assert_allclose(mount.pos, target + DEFAULT_EYE_OFFSET)
    axis = optical_pose(mount.pos, mount.quat)[:3, 2]
    np.testing.assert_allclose(axis, (target - mount.pos) / np.linalg.norm(target - mount.pos), atol=1e-12)
    assert (mount.width, mount.height, mount.fovy) == (848, 480, 58.0)
    assert np.linalg.norm(target - mount.pos) > DepthNoise().min_range_for(1280) + 0.1
    hd = parse_scenario(
        {
            "seed": 1,
            "object": {"kind": "box", "size": [0.05, 0.05, 0.1]},
            "camera": {"preset": "1280x720", "eye": [1.0, -0.5, 1.2], "target": [0.5, 0.0, 0.8]},
        }
    )
    m2 = camera_mount(hd)
    assert m2.pos == (1.0, -0.5, 1.2)
    assert (m2.width, m2.height) == (d455_intrinsics("1280x720").width, 720)


def test_digest_ignores_comments_key_order_and_written_out_defaults():
    """Two files that resolve to the same scenario have one digest; a changed value changes it."""
    plain = 'seed = 1\n[object]\nkind = "box"\nsize = [0.05, 0.05, 0.1]\n'
    same = (
        "# the same box, written differently\n"
        f"seed = 1\n[scene]\ntimestep = {SceneSpec().timestep!r}  # the default, written out\n"
        '[object]\nsize = [0.05, 0.05, 0.1]\nkind = "box"\n'
    )
    other = plain.replace("seed = 1", "seed = 2")
    digest = {name: scenario_digest(parse_scenario(tomllib.loads(text))) for name, text in
              {"plain": plain, "same": same, "other": other}.items()}  # fmt: skip
    assert digest["plain"] == digest["same"] != digest["other"]
    assert len(digest["plain"]) == 16 and int(digest["plain"], 16) >= 0
