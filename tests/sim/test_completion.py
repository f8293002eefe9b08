"""Completion in the real scene (UR5e, table, procedural box): oracle, none, mirror and multiview clouds."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest
from scipy.spatial import cKDTree

from sim.perception.camera import CameraRenderer, d455_mount, render
from sim.perception.completion import (
    CompletionConfig,
    complete,
    mirror_cloud,
    oracle_cloud,
    partial_cloud,
    voxel_merge,
)
from sim.errors import SimError
from sim.world.objects import ObjectSpec, make_object
from sim.execution.stepping import settle
from sim.transforms import transform_points
from sim.world.scene import SceneSpec, build_scene, resting_pose

BOX = (0.06, 0.05, 0.12)
YAW = 0.6  # rad: the box is turned, so no face looks straight at the camera


@pytest.fixture(scope="module")
def world():
    spec = SceneSpec()
    obj = make_object(ObjectSpec(kind="box", size=BOX))
    quat = (np.cos(YAW / 2), 0.0, 0.0, np.sin(YAW / 2))
    pose = resting_pose(obj, xy=(0.55, 0.02), quat=quat, spec=spec, clearance=0.001)
    target = np.array([0.55, 0.02, spec.table_top_z + 0.05])
    mount = d455_mount(target + (0.35, -0.35, 0.42), target)
    scene = build_scene(obj, object_pose=pose, cameras=[mount], spec=spec)
    settle(scene)
    frame = render(scene, mount, rng=np.random.default_rng(11))
    return scene, obj, mount, frame


def box_distance(points: np.ndarray, scene) -> np.ndarray:
    """Unsigned distance [m] of world points to the box surface (analytic, via the settled pose)."""
    pose = scene.object_pose()
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, pose[3:])
    local = (points - pose[:3]) @ R.reshape(3, 3) - np.array([0.0, 0.0, BOX[2] / 2])
    q = np.abs(local) - np.array(BOX) / 2
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return np.abs(outside + inside)


def coverage(points: np.ndarray, scene, obj, radius: float = 0.005) -> float:
    """Fraction of the object's surface (dense samples) within ``radius`` of the cloud."""
    surface = oracle_cloud(obj, scene.object_pose(), 6000, np.random.default_rng(123))
    return float((cKDTree(points).query(surface)[0] < radius).mean())


def test_oracle_points_lie_on_the_object_surface_and_repeat_per_seed(world):
    """Oracle samples sit on the box in its settled pose (< 1 um) and are bit-identical for one seed."""
    scene, obj, mount, frame = world
    cfg = CompletionConfig(method="oracle", oracle_points=5000)
    a = complete(cfg, scene=scene, frame=frame, camera=mount, obj=obj, rng=np.random.default_rng(5))
    b = complete(cfg, scene=scene, frame=frame, camera=mount, obj=obj, rng=np.random.default_rng(5))
    assert a.points.shape == (5000, 3)
    assert box_distance(a.points, scene).max() < 1e-6
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.confidence, np.ones(5000))
    assert coverage(a.points, scene, obj) > 0.99
    c = complete(cfg, scene=scene, frame=frame, camera=mount, rng=np.random.default_rng(5))  # obj from the scene
    np.testing.assert_array_equal(c.points, a.points)
    with pytest.raises(SimError, match="rng="):
        complete(cfg, scene=scene, frame=frame, camera=mount, obj=obj)


def test_single_view_cloud_lies_on_the_object_surface(world):
    """The segmented, back-projected D455 cloud (with noise) is within 2 mm of the box on average."""
    scene, obj, mount, frame = world
    none = complete(CompletionConfig(method="none"), scene=scene, frame=frame, camera=mount)
    assert len(none.points) > 2000
    np.testing.assert_array_equal(none.confidence, 1.0)
    d = box_distance(none.points, scene)
    assert d.mean() < 0.002
    assert np.percentile(d, 99) < 0.005
    ideal = render(scene, mount)
    d_ideal = box_distance(partial_cloud(ideal, scene.object_geom_ids), scene)
    assert d_ideal.mean() < 0.0005


def test_mirror_completion_nearly_doubles_coverage_with_lower_confidence(world):
    """Mirroring adds one point per observed point at confidence 0.5, on the hidden faces (mean < 3 mm off)."""
    scene, obj, mount, frame = world
    none = complete(CompletionConfig(method="none"), scene=scene, frame=frame, camera=mount)
    mirror = complete(CompletionConfig(method="mirror", mirror_confidence=0.5), scene=scene, frame=frame,
                      camera=mount)
    n = mirror.n_observed
    assert n == len(none.points) and len(mirror.points) == 2 * n
    np.testing.assert_array_equal(mirror.points[:n], none.points)
    np.testing.assert_array_equal(mirror.confidence, np.r_[np.ones(n), np.full(n, 0.5)])
    assert box_distance(mirror.points[n:], scene).mean() < 0.003
    c_none, c_mirror = coverage(none.points, scene, obj), coverage(mirror.points, scene, obj)
    assert c_none < 0.6
    assert c_mirror > 1.6 * c_none


def test_axis_mirror_suits_a_turned_box_better_than_a_plane_and_top_down_views_are_refused(world):
    """A yawed box is two-fold symmetric about its axis but not mirror-symmetric about a plane facing
    the camera: "axis" lands closer to the surface than "plane". A straight-down view is an error."""
    scene, obj, mount, frame = world
    observed = partial_cloud(frame, scene.object_geom_ids)
    axis, _ = mirror_cloud(observed, frame, mode="axis")
    plane, _ = mirror_cloud(observed, frame, mode="plane")
    n = len(observed)
    assert box_distance(axis[n:], scene).mean() < box_distance(plane[n:], scene).mean()
    T_down = np.eye(4)
    T_down[:3, :3] = np.diag([1.0, -1.0, -1.0])  # optical z pointing down
    T_down[:3, 3] = observed.mean(axis=0) + (0.0, 0.0, 0.6)
    with pytest.raises(SimError, match="oblique"):
        mirror_cloud(observed, replace(frame, T_world_cam=T_down))
    with pytest.raises(SimError, match="allowed: axis, plane"):
        mirror_cloud(observed, frame, mode="twofold")


def test_multiview_fusion_covers_more_of_the_object_than_one_view(world):
    """Four views around the box cover > 90 % of its surface (one view ~ half), all points on the box."""
    scene, obj, mount, frame = world
    none = complete(CompletionConfig(method="none"), scene=scene, frame=frame, camera=mount)
    multi = complete(CompletionConfig(method="multiview", views=4, voxel=0.002), scene=scene, frame=frame,
                     camera=mount, camera_rng=np.random.default_rng(2))
    c_none, c_multi = coverage(none.points, scene, obj), coverage(multi.points, scene, obj)
    assert c_multi > 0.9 and c_multi > c_none + 0.3
    assert box_distance(multi.points, scene).mean() < 0.002
    np.testing.assert_array_equal(multi.confidence, 1.0)


def test_an_invisible_object_is_an_error_naming_the_camera(world):
    """A camera aimed away from the object yields no object pixel: a SimError, not an empty cloud."""
    scene, obj, mount, _ = world
    away = d455_mount((0.55, 0.6, 1.2), (0.55, 1.5, 0.75))
    with CameraRenderer(scene.model, away.width, away.height) as cam:
        frame = cam.render(scene.data, away)
    with pytest.raises(SimError, match="not visible from camera 'd455'"):
        complete(CompletionConfig(method="mirror"), scene=scene, frame=frame, camera=away)


def test_voxel_merge_averages_points_per_voxel_deterministically():
    """Points sharing a voxel collapse to their mean (with mean confidence); order follows the voxel keys."""
    pts = np.array([[0.0001, 0.0001, 0.0], [0.0009, 0.0009, 0.0], [0.0051, 0.0, 0.0]])
    merged, conf = voxel_merge(pts, 0.001, np.array([1.0, 0.5, 1.0]))
    np.testing.assert_allclose(merged, [[0.0005, 0.0005, 0.0], [0.0051, 0.0, 0.0]])
    np.testing.assert_allclose(conf, [0.75, 1.0])
    same, _ = voxel_merge(pts, 0.0)
    np.testing.assert_array_equal(same, pts)


def test_transform_points_applies_a_pose():
    """A quarter turn about z then a shift maps x onto y."""
    pose = np.array([1.0, 2.0, 3.0, np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(transform_points([[1.0, 0.0, 0.0]], pose), [[1.0, 3.0, 3.0]], atol=1e-12)


def test_completion_config_rejects_unknown_methods_and_bad_numbers():
    """Unknown methods list the allowed ones; counts and confidences are range-checked."""
    with pytest.raises(SimError, match="allowed: none, oracle, multiview, mirror"):
        CompletionConfig(method="mcc")
    with pytest.raises(SimError, match="views"):
        CompletionConfig(views=1)
    with pytest.raises(SimError, match="mirror_confidence"):
        CompletionConfig(mirror_confidence=1.5)
    with pytest.raises(SimError, match="voxel"):
        CompletionConfig(voxel=-0.001)
