"""Scenes: compile, hold the robot at home, let every object settle and stay put, no MuJoCo warnings."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from sim import constants as C
from sim.errors import ConfigError, SceneError
from sim.execution.stepping import check_warnings, settle
from sim.transforms import look_at
from sim.world.objects import ObjectSpec, SimObject, make_object
from sim.world.scene import (
    CameraMount,
    Scene,
    SceneSpec,
    build_scene,
    resting_pose,
)
from sim.world.ycb import ycb_dir, ycb_ids

PROCEDURAL = [
    ObjectSpec("box", (0.05, 0.07, 0.1)),
    ObjectSpec("cylinder", (0.033, 0.12)),
    ObjectSpec("ellipsoid", (0.05, 0.04, 0.03)),  # resting on its shortest axis: a stable pose
    ObjectSpec("bottle", (0.033, 0.21), mass=0.5),
]
MUG = ObjectSpec("mug", (0.04, 0.1), mass=0.3)
XY = (0.55, 0.05)
D455 = CameraMount(
    C.D455_CAMERA, pos=(0.55, -0.55, 1.3), quat=look_at((0.55, -0.55, 1.3), (0.55, 0.05, 0.78))[1],
    fovy=58.0, width=848, height=480,
)  # fmt: skip


@pytest.fixture(scope="session")
def hull_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("hull_cache")


@pytest.fixture(scope="module")
def box_scene() -> Scene:
    obj = make_object(PROCEDURAL[0])
    return build_scene(obj, object_pose=resting_pose(obj, xy=XY), cameras=[D455])


def _angle_deg(q1: np.ndarray, q2: np.ndarray) -> float:
    return math.degrees(2 * math.acos(min(1.0, abs(float(np.dot(q1, q2))))))


def _assert_settles_and_stays(obj: SimObject) -> None:
    """Build the object resting on the table, settle <= 2 s, then 1 s more must move it < 0.5 mm and < 0.5 deg."""
    scene = build_scene(obj, object_pose=resting_pose(obj, xy=XY))
    start = scene.object_pose()
    settle(scene, duration=2.0)
    rested = scene.object_pose()
    assert np.linalg.norm(rested[:3] - start[:3]) < 5e-3, "object moved more than 5 mm while settling"
    for _ in range(int(1.0 / scene.model.opt.timestep)):
        mujoco.mj_step(scene.model, scene.data)
    check_warnings(scene)
    end = scene.object_pose()
    assert np.linalg.norm(end[:3] - rested[:3]) < 5e-4
    assert _angle_deg(end[3:], rested[3:]) < 0.5
    # on the table: the lowest collision vertex is at the table top within 2 mm
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, end[3:])
    lowest = min(((h.vertices @ rot.reshape(3, 3).T)[:, 2] + end[2]).min() for h in obj.hulls)
    assert lowest == pytest.approx(scene.table_top_z, abs=2e-3)


@pytest.mark.parametrize("spec", PROCEDURAL, ids=lambda s: s.kind)
def test_procedural_object_settles_on_the_table_and_stays_put(spec: ObjectSpec, hull_cache: Path) -> None:
    _assert_settles_and_stays(make_object(spec, cache_dir=hull_cache))


@pytest.mark.slow
@pytest.mark.ci
def test_mug_decomposed_by_coacd_settles_on_the_table_and_stays_put(hull_cache: Path) -> None:
    """The mug runs CoACD from a cold cache (15-40 s on 2 cores), so it is slow, but it still runs in CI."""
    obj = make_object(MUG, cache_dir=hull_cache)
    assert len(obj.hulls) > 1
    cavity = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, 0.09]])
    assert not any(h.contains(cavity).any() for h in obj.hulls), "the hulls fill the mug's cavity"
    _assert_settles_and_stays(obj)


@pytest.mark.skipif(not ycb_dir().is_dir(), reason="no YCB meshes (set QUICKGRASP_YCB)")
@pytest.mark.parametrize("object_id", ycb_ids(ycb_dir()) if ycb_dir().is_dir() else ())
def test_ycb_object_settles_on_the_table_and_stays_put(object_id: str) -> None:
    """One model per YCB object, robot present, about 3 s of simulated time each."""
    _assert_settles_and_stays(make_object(ObjectSpec("ycb", ycb_id=object_id)))


def test_scene_steps_one_second_without_warnings_and_the_arm_holds_home(box_scene: Scene) -> None:
    """From `home`, 1 s of physics: no warning counter is raised and the arm drifts < 1e-4 rad (gravcomp)."""
    box_scene.reset()
    model, data = box_scene.model, box_scene.data
    for _ in range(int(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert all(data.warning[i].number == 0 for i in range(len(data.warning)))
    arm = [model.jnt_qposadr[model.joint(j).id] for j in C.ARM_JOINTS]
    np.testing.assert_allclose(data.qpos[arm], C.ARM_HOME_QPOS, atol=1e-4)
    assert np.all(np.isfinite(data.qpos))


def test_home_keyframe_holds_arm_home_open_gripper_and_object_pose(box_scene: Scene) -> None:
    model, data = box_scene.model, box_scene.data
    box_scene.reset()
    key = box_scene.home_key_id
    arm = [model.jnt_qposadr[model.joint(j).id] for j in C.ARM_JOINTS]
    np.testing.assert_array_equal(model.key_qpos[key, arm], C.ARM_HOME_QPOS)
    np.testing.assert_array_equal(model.key_ctrl[key, [model.actuator(a).id for a in C.ARM_ACTUATORS]], C.ARM_HOME_QPOS)
    assert model.key_ctrl[key, model.actuator(C.GRIPPER_ACTUATOR).id] == C.GRIPPER_CTRL_OPEN
    np.testing.assert_allclose(box_scene.object_pose(), resting_pose(box_scene.obj, xy=XY), atol=1e-12)
    # at home nothing touches except the object resting on the table
    pairs = {(model.geom(c.geom1).name, model.geom(c.geom2).name) for c in data.contact[: data.ncon]}
    assert all(C.TABLE_GEOM in p for p in pairs)
    # the gripper hangs over the table, pointing down (pinch +z = approach = world -z)
    pinch = data.site(C.PINCH_SITE)
    assert pinch.xmat.reshape(3, 3)[:, 2] @ [0, 0, -1] > 0.999
    assert pinch.xpos[2] > box_scene.table_top_z + 0.2


def test_options_and_names_a_rollout_needs_are_in_the_model(box_scene: Scene) -> None:
    model = box_scene.model
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and model.opt.impratio == 10.0
    assert model.actuator(C.GRIPPER_ACTUATOR).ctrlrange.tolist() == list(C.GRIPPER_CTRL_RANGE)
    for name in C.ARM_JOINTS + C.GRIPPER_DRIVER_JOINTS + (C.OBJECT_JOINT,):
        model.joint(name)
    for name in C.GRIPPER_PAD_GEOMS + (C.TABLE_GEOM, C.OBJECT_VISUAL_GEOM):
        model.geom(name)
    model.site(C.PINCH_SITE)
    assert all(model.body_gravcomp[model.body(b).id] == 1.0 for b in C.ARM_BODIES + C.GRIPPER_PAD_BODIES)
    assert model.body_gravcomp[box_scene.object_body_id] == 0.0
    ids = box_scene.object_geom_ids
    assert set(model.geom_bodyid[ids]) == {box_scene.object_body_id}
    assert len(ids) == 1 + len(box_scene.obj.hulls)


def test_cameras_are_fixed_with_the_given_pose_and_the_buffer_fits_them(box_scene: Scene) -> None:
    model, data = box_scene.model, box_scene.data
    cam = model.camera(C.D455_CAMERA)
    np.testing.assert_allclose(data.cam(C.D455_CAMERA).xpos, D455.pos, atol=1e-12)
    np.testing.assert_allclose(cam.quat, D455.quat, atol=1e-9)
    assert cam.fovy[0] == pytest.approx(58.0)
    model.camera(C.OVERVIEW_CAMERA)
    assert model.vis.global_.offwidth >= 848 and model.vis.global_.offheight >= 480
    # the D455 looks at the object: the object's centre projects in front of the camera, near the optical axis
    rot = data.cam(C.D455_CAMERA).xmat.reshape(3, 3)
    v = rot.T @ (data.xipos[box_scene.object_body_id] - data.cam(C.D455_CAMERA).xpos)
    assert v[2] < 0 and math.degrees(math.atan2(math.hypot(v[0], v[1]), -v[2])) < 10


def _box_in_closed_gripper(mass: float) -> Scene:
    """A 4 cm cube of ``mass`` at the home pinch site, the gripper closed on it (closed with gravity off)."""
    obj = make_object(ObjectSpec("box", (0.04, 0.04, 0.04), mass=mass))
    probe = build_scene(obj, object_pose=resting_pose(obj, xy=XY))
    pinch = probe.data.site(C.PINCH_SITE).xpos.copy()
    scene = build_scene(obj, object_pose=[pinch[0], pinch[1], pinch[2] - 0.02, 1, 0, 0, 0])
    model, data = scene.model, scene.data
    gravity = model.opt.gravity.copy()
    model.opt.gravity[:] = 0
    data.ctrl[model.actuator(C.GRIPPER_ACTUATOR).id] = C.GRIPPER_CTRL_CLOSED
    for _ in range(500):
        mujoco.mj_step(model, data)
    model.opt.gravity[:] = gravity
    return scene


def _object_in_tcp(scene: Scene) -> np.ndarray:
    """(3,) object origin in the pinch-site frame [m]."""
    site = scene.data.site(C.PINCH_SITE)
    return site.xmat.reshape(3, 3).T @ (scene.object_pose()[:3] - site.xpos)


def test_gripper_closed_on_a_box_holds_it_against_gravity() -> None:
    """0.2 kg cube held 1 s with gravity: slip < 1 mm, both pads touch it, no warning."""
    scene = _box_in_closed_gripper(0.2)
    model, data = scene.model, scene.data
    rel0 = _object_in_tcp(scene)
    for _ in range(500):
        mujoco.mj_step(model, data)
    check_warnings(scene)
    assert np.linalg.norm(_object_in_tcp(scene) - rel0) < 1e-3
    pads = {model.geom(n).id for n in C.GRIPPER_PAD_GEOMS}
    touching = {c.geom1 for c in data.contact[: data.ncon]} | {c.geom2 for c in data.contact[: data.ncon]}
    assert {model.geom("gripper/left_pad1").id, model.geom("gripper/right_pad1").id} <= touching & pads


def test_grasp_survives_a_lift_and_a_shake_without_slipping() -> None:
    """0.5 kg cube: lift (shoulder 0.3 rad in 0.5 s) then a 2 Hz wrist shake for 1.5 s: slip < 2 mm, lifted > 10 cm."""
    scene = _box_in_closed_gripper(0.5)
    model, data = scene.model, scene.data
    for _ in range(250):
        mujoco.mj_step(model, data)
    rel0, z0 = _object_in_tcp(scene), scene.object_pose()[2]
    lift, wrist = model.actuator("shoulder_lift").id, model.actuator("wrist_1").id
    for k in range(1000):
        t = k * model.opt.timestep
        data.ctrl[lift] = C.ARM_HOME_QPOS[1] - 0.3 * min(t / 0.5, 1.0)
        data.ctrl[wrist] = C.ARM_HOME_QPOS[3] + (0.15 * math.sin(4 * math.pi * t) if t > 0.5 else 0.0)
        mujoco.mj_step(model, data)
    check_warnings(scene)
    assert scene.object_pose()[2] - z0 > 0.1
    assert np.linalg.norm(_object_in_tcp(scene) - rel0) < 2e-3


def test_same_inputs_give_bit_identical_trajectories() -> None:
    obj = make_object(ObjectSpec("ellipsoid", (0.03, 0.04, 0.05)))
    pose = resting_pose(obj, xy=XY, clearance=0.01)
    runs = []
    for _ in range(2):
        scene = build_scene(obj, object_pose=pose)
        for _ in range(300):
            mujoco.mj_step(scene.model, scene.data)
        runs.append(scene.data.qpos.copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_object_larger_than_the_table_is_a_scene_error() -> None:
    obj = make_object(ObjectSpec("box", (0.5, 0.5, 0.1)))
    with pytest.raises(SceneError, match="larger than the table"):
        build_scene(obj, object_pose=resting_pose(obj, xy=XY), spec=SceneSpec(table_size=(0.4, 1.0)))


def test_object_over_the_edge_or_inside_the_table_is_a_scene_error() -> None:
    obj = make_object(ObjectSpec("box", (0.05, 0.05, 0.05)))
    with pytest.raises(SceneError, match="hangs over the table edge"):
        build_scene(obj, object_pose=resting_pose(obj, xy=(0.55, 0.49)))
    sunk = resting_pose(obj, xy=XY)
    sunk[2] -= 0.01
    with pytest.raises(SceneError, match="inside the table"):
        build_scene(obj, object_pose=sunk)


@pytest.mark.parametrize(
    ("pose", "message"),
    [([0.5, 0, 0.8], "7 finite numbers"), ([0.5, 0, 0.8, 1, 1, 0, 0], "unit quaternion")],
)
def test_bad_object_pose_is_a_scene_error(pose: list[float], message: str) -> None:
    obj = make_object(ObjectSpec("box", (0.05, 0.05, 0.05)))
    with pytest.raises(SceneError, match=message):
        build_scene(obj, object_pose=pose)


def test_bad_camera_and_scene_specs_are_rejected() -> None:
    with pytest.raises(ConfigError, match="reserved"):
        CameraMount(C.OVERVIEW_CAMERA, (0, 0, 1), (1, 0, 0, 0), 58.0, 848, 480)
    with pytest.raises(ConfigError, match="fovy"):
        CameraMount("c", (0, 0, 1), (1, 0, 0, 0), 190.0, 848, 480)
    with pytest.raises(ConfigError, match="timestep"):
        SceneSpec(timestep=0.01)


def test_resting_pose_puts_the_lowest_point_of_a_turned_object_on_the_table() -> None:
    """A 0.05 x 0.07 x 0.1 box turned 90 deg about x rests with its 7 cm side vertical: origin at z = top + 0.035."""
    obj = make_object(ObjectSpec("box", (0.05, 0.07, 0.1)))
    quat = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
    pose = resting_pose(obj, xy=XY, quat=quat, clearance=0.002)
    assert pose[2] == pytest.approx(SceneSpec().table_top_z + 0.035 + 0.002, abs=1e-12)
    np.testing.assert_allclose(pose[3:], quat, atol=1e-15)


def test_look_at_points_the_camera_minus_z_at_the_target_with_y_up() -> None:
    eye, target = np.array([1.0, -1.0, 1.5]), np.array([0.5, 0.0, 0.8])
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.array(look_at(eye, target)[1]))
    rot = rot.reshape(3, 3)
    forward = (target - eye) / np.linalg.norm(target - eye)
    np.testing.assert_allclose(-rot[:, 2], forward, atol=1e-12)
    assert rot[2, 1] > 0 and abs(rot[2, 0]) < 1e-12  # image up has a world-up component, x stays horizontal
