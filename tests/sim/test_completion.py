"""Completion in the real scene (UR5e, table, procedural box and ellipsoid): oracle, none, mirror, multiview and
superquadric clouds."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial import cKDTree

from sim.errors import SimError
from sim.execution.stepping import settle
from sim.perception.camera import CameraRenderer, d455_mount, object_mask, render
from sim.perception.completion import (
    CompletedCloud,
    CompletionConfig,
    _segments,
    _upright_box,
    complete,
    completion_error,
    mirror_cloud,
    oracle_cloud,
    partial_cloud,
    superquadric_cloud,
    voxel_merge,
)
from sim.perception.superquadric import (
    Superquadric,
    _inside_outside,
    fit_superquadric,
    radial_distance,
    sample_superquadric,
    surface_normals,
)
from sim.scenario import load_scenario
from sim.transforms import transform_points
from sim.trials.planners import get_planner
from sim.trials.snapshot import take_snapshot
from sim.world.objects import ObjectSpec, make_object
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
    mirror = complete(CompletionConfig(method="mirror", mirror_confidence=0.5), scene=scene, frame=frame, camera=mount)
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
    multi = complete(
        CompletionConfig(method="multiview", views=4, voxel=0.002),
        scene=scene,
        frame=frame,
        camera=mount,
        camera_rng=np.random.default_rng(2),
    )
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
    with pytest.raises(SimError, match="allowed: none, oracle, multiview, mirror, superquadric"):
        CompletionConfig(method="mcc")
    with pytest.raises(SimError, match="views"):
        CompletionConfig(views=1)
    with pytest.raises(SimError, match="mirror_confidence"):
        CompletionConfig(mirror_confidence=1.5)
    with pytest.raises(SimError, match="voxel"):
        CompletionConfig(voxel=-0.001)
    with pytest.raises(SimError, match="reconstructed_confidence"):
        CompletionConfig(reconstructed_confidence=-0.1)
    with pytest.raises(SimError, match="bounded_confidence"):
        CompletionConfig(bounded_confidence=1.2)
    with pytest.raises(SimError, match="spacing"):
        CompletionConfig(spacing=0.0)


# --- superquadric completion -------------------------------------------------------------------------

ELLIPSOID = (0.045, 0.035, 0.025)  # the paper's 3D-printed ellipsoid, semi-axes [m], lying on its short axis
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def ellipsoid_world():
    """The ellipsoid lying on the table, turned 0.4 rad, seen obliquely from above by a noisy D455."""
    spec = SceneSpec()
    obj = make_object(ObjectSpec(kind="ellipsoid", size=ELLIPSOID))
    quat = (np.cos(0.2), 0.0, 0.0, np.sin(0.2))
    pose = resting_pose(obj, xy=(0.55, 0.0), quat=quat, spec=spec, clearance=0.001)
    target = np.array([0.55, 0.0, spec.table_top_z + 0.03])
    mount = d455_mount(target + (0.33, -0.35, 0.44), target)
    scene = build_scene(obj, object_pose=pose, cameras=[mount], spec=spec)
    settle(scene)
    frame = render(scene, mount, rng=np.random.default_rng(4))
    return scene, obj, mount, frame


def ellipsoid_distance(points: np.ndarray, scene) -> np.ndarray:
    """Distance [m] of world points to the settled ellipsoid (its frame's origin is its lowest point): the
    radial distance, within 0.1 mm of the Euclidean one this close to the surface."""
    pose = scene.object_pose()
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, pose[3:])
    local = (np.asarray(points) - pose[:3]) @ R.reshape(3, 3) - np.array([0.0, 0.0, ELLIPSOID[2]])
    return radial_distance(Superquadric(np.array(ELLIPSOID), (1.0, 1.0), np.zeros(3), 0.0), local)


def test_superquadric_recovers_the_hidden_half_of_a_lying_ellipsoid_within_2_mm(ellipsoid_world):
    """One view sees under half of the ellipsoid; the fit (semi-axes within 1.5 mm, exponents within 0.1 of
    1) closes it: reconstructed points lie within 2 mm of the true surface (95 %: 1.5 mm) and the cloud
    covers > 98 % of it, where the observed view covers < 60 %."""
    scene, obj, mount, frame = ellipsoid_world
    none = complete(CompletionConfig(method="none"), scene=scene, frame=frame, camera=mount)
    mask = object_mask(frame, scene.object_geom_ids)
    pts, conf, (sq,) = superquadric_cloud(none.points, frame, scene.table_top_z, np.random.default_rng(0), mask=mask)
    axes = np.sort(sq.axes)[::-1]
    np.testing.assert_allclose(axes, ELLIPSOID, atol=0.0015)
    np.testing.assert_allclose(sq.exponents, (1.0, 1.0), atol=0.1)
    recon = pts[conf < 1]
    d = ellipsoid_distance(recon, scene)
    assert len(recon) > 1000
    assert np.percentile(d, 95) < 0.0015 and d.max() < 0.002
    assert recon[:, 2].min() >= scene.table_top_z - 1e-9  # closed down to the table, never below it
    c_none, c_sq = coverage(none.points, scene, obj), coverage(pts, scene, obj)
    assert c_none < 0.6 and c_sq > 0.98


def test_superquadric_recovers_the_hidden_faces_of_a_turned_box(world):
    """The box's far faces and underside, never seen, are > 90 % covered (within 8 mm) by the completed cloud; the fit
    is box-like (exponents < 0.35), its height within 1 mm, its two horizontal edges within 8 mm (measured
    5.7 and 2.2 mm too long: the far edges are bounded only by the silhouette, the depth behind them is
    the stereo shadow), so 95 % of the reconstructed points lie within 8 mm of the true faces."""
    scene, obj, mount, frame = world
    none = complete(CompletionConfig(method="none"), scene=scene, frame=frame, camera=mount)
    mask = object_mask(frame, scene.object_geom_ids)
    pts, conf, (sq,) = superquadric_cloud(none.points, frame, scene.table_top_z, np.random.default_rng(0), mask=mask)
    assert max(sq.exponents) < 0.35
    edges = 2 * np.sort(sq.axes)
    assert abs(edges[2] - BOX[2]) < 0.001
    np.testing.assert_allclose(edges[:2], np.sort(BOX)[:2], atol=0.008)
    recon = pts[conf < 1]
    assert np.percentile(box_distance(recon, scene), 95) < 0.008
    # Per face: the share of dense true samples within 5 mm of the observed and of the completed cloud.
    pose = scene.object_pose()
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, pose[3:])
    surface = oracle_cloud(obj, pose, 12000, np.random.default_rng(7))
    local = (surface - pose[:3]) @ R.reshape(3, 3) - np.array([0.0, 0.0, BOX[2] / 2])
    ratio = local / (np.array(BOX) / 2)
    face = np.argmax(np.abs(ratio), axis=1) * 2 + (ratio[np.arange(len(ratio)), np.argmax(np.abs(ratio), axis=1)] > 0)
    seen = cKDTree(none.points).query(surface)[0] < 0.005
    done = cKDTree(pts).query(surface)[0] < 0.008  # the stated tolerance of the far edges
    hidden_faces = [f for f in range(6) if seen[face == f].mean() < 0.25]
    assert len(hidden_faces) >= 3  # two far sides and the underside
    for f in range(6):
        assert done[face == f].mean() > 0.9, f"face {f}: {done[face == f].mean():.2f} covered"


def test_reconstructed_points_the_frame_bounds_from_outside_lie_on_the_box_and_carry_more_confidence(world):
    """Of the turned box's reconstructed points, those that moved 5 mm out along the fit's normal would lie
    where the camera saw empty space (the sides next to the silhouette, the far sides' top edges) get the
    bounded confidence, and they lie nearer the true box (median 1.6 mm off, measured) than the far sides'
    others (the depth one view does not measure: median 5.2 mm); without bounded_confidence all are alike."""
    scene, obj, mount, frame = world
    none = complete(CompletionConfig(method="none"), scene=scene, frame=frame, camera=mount)
    mask = object_mask(frame, scene.object_geom_ids)
    args = (none.points, frame, scene.table_top_z)
    pts, conf, _ = superquadric_cloud(*args, np.random.default_rng(0), mask=mask, bounded_confidence=0.85)
    n = len(none.points)
    bounded, unbounded = pts[n:][conf[n:] == 0.85], pts[n:][conf[n:] == 0.5]
    assert len(bounded) + len(unbounded) == len(pts) - n
    assert len(bounded) > 0.2 * (len(pts) - n) and len(unbounded) > 0.2 * (len(pts) - n)
    assert np.median(box_distance(bounded, scene)) < 0.0025 < 0.004 < np.median(box_distance(unbounded, scene))
    same, plain, _ = superquadric_cloud(*args, np.random.default_rng(0), mask=mask, bounded_confidence=None)
    np.testing.assert_array_equal(same, pts)
    np.testing.assert_array_equal(plain, np.r_[np.ones(n), np.full(len(pts) - n, 0.5)])


def test_superquadric_normals_are_the_gradient_of_the_inside_outside_function():
    """surface_normals against central differences of F, on a box-like, a round, a cylindrical and a mixed
    shape, turned about z (within 0.006 deg; the logs keep e = 0.1's exponents of 20 finite)."""
    rng = np.random.default_rng(3)
    for axes, exponents in (
        ((0.03, 0.05, 0.02), (0.1, 0.1)),
        ((0.04, 0.04, 0.04), (1.0, 1.0)),
        ((0.03, 0.02, 0.05), (0.3, 1.0)),
        ((0.03, 0.02, 0.05), (0.5, 0.2)),
    ):
        sq = Superquadric(np.array(axes), exponents, np.array([0.5, 0.1, 0.75 + axes[2]]), 0.7)
        p = sample_superquadric(sq, 0.003, rng)
        n = surface_normals(sq, p)
        h = 1e-7
        F = [_inside_outside(sq.to_local(p + h * e), np.array(axes), *exponents) for e in np.eye(3)]
        B = [_inside_outside(sq.to_local(p - h * e), np.array(axes), *exponents) for e in np.eye(3)]
        g = np.column_stack([(f - b) / (2 * h) for f, b in zip(F, B)])
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        assert np.all(np.isfinite(n))
        assert np.degrees(np.arccos(np.clip(np.sum(g * n, axis=1), -1, 1))).max() < 0.006


def test_a_tapered_superquadric_samples_on_itself_with_normals_the_gradient_and_the_fit_recovers_it():
    """A rounded superquadric lying on the table, its width and height tapered along its x axis (0.35, 0.2):
    its samples lie on it (radial distance 0), each section's width grows as 1 + 0.35 x / a1, its normals
    are the direction of the gradient of F through the taper (central differences, within 0.01 deg), and
    the fit to its samples recovers it: taper within 0.005, axes within 0.1 mm, where the untapered fit
    misses by 1.6 mm rms."""
    from sim.perception.superquadric import _untaper

    axes, exponents, k = np.array([0.03, 0.02, 0.022]), (1.0, 1.0), (0.35, 0.2)
    sq = Superquadric(axes, exponents, np.array([0.5, 0.1, 0.75 + axes[2]]), 0.4, taper=k)
    p = sample_superquadric(sq, 0.002, np.random.default_rng(3))
    assert np.abs(radial_distance(sq, p)).max() < 1e-9
    local = sq.to_local(p)
    for x in (-0.015, 0.015):
        band = np.abs(local[:, 0] - x) < 0.001
        half = np.abs(local[band, 1]).max()
        assert half == pytest.approx(axes[1] * (1 + k[0] * x / axes[0]) * np.sqrt(1 - (x / axes[0]) ** 2), rel=0.03)
    n = surface_normals(sq, p)
    h = 1e-7

    def F(q: np.ndarray) -> np.ndarray:
        return _inside_outside(_untaper(sq.to_local(q), axes[0], axes[2], *k), axes, *exponents)

    g = np.column_stack([(F(p + h * e) - F(p - h * e)) / (2 * h) for e in np.eye(3)])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip(np.sum(g * n, axis=1), -1, 1))).max() < 0.01
    plain = fit_superquadric(p, 0.75, taper=False)
    fit = fit_superquadric(p, 0.75)
    assert plain.rms > 0.001 and fit.rms < 0.0002
    np.testing.assert_allclose(fit.taper, k, atol=0.005)
    np.testing.assert_allclose(fit.axes, axes, atol=0.0001)


def test_a_box_like_fit_stays_untapered():
    """A box-like superquadric (exponents 0.2) tapered along x: its fit keeps no taper (the taper is for
    rounded shapes only; on ycb_camera_batch boxes and cans tapered came out too deep or out of reach)."""
    sq = Superquadric(np.array([0.04, 0.025, 0.05]), (0.2, 0.2), np.array([0.5, 0.1, 0.8]), 0.3, taper=(0.3, 0.0))
    fit = fit_superquadric(sample_superquadric(sq, 0.003, np.random.default_rng(5)), 0.75)
    assert fit.taper == (0.0, 0.0)


def test_superquadric_fits_a_tall_wide_box_not_a_rounded_blob_around_it():
    """A YCB cracker box's size (72 x 164 x 213 mm), standing turned 0.6 rad, seen from the scenarios' D455
    position: the fit is the box (edges within 3 mm, exponents 0.1, rms 0.9 mm). Its rounded start (0.3)
    pushed back along the view used to win: 81 x 135 x 215 mm, exponents 0.3 and 0.37, rms 7.4 mm."""
    size = (0.072, 0.164, 0.213)
    spec = SceneSpec()
    obj = make_object(ObjectSpec(kind="box", size=size))
    pose = resting_pose(obj, xy=(0.55, 0.02), quat=(np.cos(0.3), 0.0, 0.0, np.sin(0.3)), spec=spec, clearance=0.001)
    mount = d455_mount(np.array([0.9, -0.35, 1.22]), np.array([0.55, 0.02, spec.table_top_z + 0.05]))
    scene = build_scene(obj, object_pose=pose, cameras=[mount], spec=spec)
    settle(scene)
    frame = render(scene, mount, rng=np.random.default_rng(11))
    none = complete(CompletionConfig(method="none"), scene=scene, frame=frame, camera=mount)
    mask = object_mask(frame, scene.object_geom_ids)
    _, _, (sq,) = superquadric_cloud(none.points, frame, scene.table_top_z, np.random.default_rng(0), mask=mask)
    np.testing.assert_allclose(2 * np.sort(sq.axes), np.sort(size), atol=0.003)
    assert max(sq.exponents) < 0.2 and sq.rms < 0.002


def test_superquadric_points_carry_the_reconstructed_confidence_after_the_observed_ones(ellipsoid_world):
    """complete() keeps the observed points first at confidence 1 and gives every reconstructed one one of
    the configured (lower) confidences, bounded or not; n_observed counts the sensor's points."""
    scene, obj, mount, frame = ellipsoid_world
    observed = partial_cloud(frame, scene.object_geom_ids)
    cfg = CompletionConfig(method="superquadric", reconstructed_confidence=0.3, bounded_confidence=0.6)
    cloud = complete(cfg, scene=scene, frame=frame, camera=mount, rng=np.random.default_rng(1))
    n = cloud.n_observed
    assert n == len(observed) and len(cloud.points) > n
    np.testing.assert_array_equal(cloud.points[:n], observed)
    np.testing.assert_array_equal(cloud.confidence[:n], np.ones(n))
    values, counts = np.unique(cloud.confidence[n:], return_counts=True)
    np.testing.assert_array_equal(values, [0.3, 0.6])
    assert counts.min() > 0.05 * (len(cloud.points) - n)
    with pytest.raises(SimError, match="rng="):
        complete(cfg, scene=scene, frame=frame, camera=mount)


def test_superquadric_completion_repeats_bit_for_bit_per_seed_and_changes_with_it(ellipsoid_world):
    """The same completion stream gives identical cloud bytes; another seed moves the surface samples only."""
    scene, obj, mount, frame = ellipsoid_world
    cfg = CompletionConfig(method="superquadric")
    a, b, c = (complete(cfg, scene=scene, frame=frame, camera=mount, rng=np.random.default_rng(s)) for s in (5, 5, 6))
    assert a.points.tobytes() == b.points.tobytes() and a.confidence.tobytes() == b.confidence.tobytes()
    n = a.n_observed
    np.testing.assert_array_equal(c.points[:n], a.points[:n])
    assert c.points[n:].tobytes() != a.points[n:].tobytes()


def test_superquadric_fit_and_samples_on_analytic_points():
    """Noise-free samples of a known box-like superquadric on the table are fitted back (axes within 1 mm,
    yaw modulo 90 deg within 2 deg) and its own samples lie on it (< 0.1 mm)."""
    truth = Superquadric(np.array([0.04, 0.025, 0.05]), (0.2, 0.2), np.array([0.5, 0.1, 0.75 + 0.05]), 0.3)
    samples = sample_superquadric(truth, 0.003, np.random.default_rng(0))
    assert radial_distance(truth, samples).max() < 1e-4
    top_and_near = samples[(samples[:, 2] > 0.78) | (samples[:, 1] < 0.1)]  # what a camera at -y would see
    fit = fit_superquadric(top_and_near, 0.75, view_dir=(0.0, 1.0, -1.0))
    order = np.argsort(fit.axes[:2])[::-1]
    np.testing.assert_allclose(fit.axes[:2][order], [0.04, 0.025], atol=0.001)
    assert abs(fit.axes[2] - 0.05) < 0.001
    yaw = fit.yaw if order[0] == 0 else fit.yaw - np.pi / 2
    assert abs(np.remainder(yaw - 0.3 + np.pi / 4, np.pi / 2) - np.pi / 4) < np.radians(2)


@pytest.mark.slow
@pytest.mark.ci
def test_the_ellipsoid_scenario_gets_a_grasp_on_most_seeded_renders_with_the_superquadric():
    """scenarios/ellipsoid.toml with its default completion: QuickGrasp finds a grasp on >= 19 of 20 seeded
    renders, issue 9's target (measured 20 with the planner's level contact pairs; the mirrored dome gets 13,
    docs/completion)."""
    scenario = load_scenario(SCENARIOS / "ellipsoid.toml")
    assert scenario.completion.method == "superquadric"
    planner = get_planner("quickgrasp")
    found = []
    for trial in range(20):
        snap = take_snapshot(scenario, trial=trial)
        found.append(bool(planner.plan(snap.cloud, np.random.default_rng(0)).grasps))
    assert sum(found) >= 19, f"grasps on {sum(found)} of 20 renders: {found}"


def _sphere(n: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniform on a sphere of ``radius`` [m] about the origin."""
    v = rng.normal(size=(n, 3))
    return radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def test_completion_error_of_a_sphere_against_its_own_surface() -> None:
    """A 50 mm sphere on a table (its centre 50 mm up), its true surface 200 000 points. Reconstructed points
    2 mm outside it lie 2 mm from it (median and 90th percentile, to the sampling's 0.1 mm). A cloud of its
    upper half covers, of the surface above 5 mm (the underside on the table left out), the part above 5 mm
    below the equator: by Archimedes (a sphere's area is proportional to the height it spans) 55 / 95 of it."""
    rng = np.random.default_rng(0)
    r, table = 0.05, -0.05
    surface = _sphere(200_000, r, rng)
    seen = _sphere(5000, r, rng)
    outside = _sphere(5000, r + 0.002, rng)
    cloud = CompletedCloud(np.vstack([seen, outside]), np.r_[np.ones(5000), np.full(5000, 0.5)], "superquadric", 5000)
    err = completion_error(cloud, surface, table)
    assert err.reconstructed_median == pytest.approx(0.002, abs=1e-4)
    assert err.reconstructed_p90 == pytest.approx(0.002, abs=1e-4)
    assert err.coverage == pytest.approx(1.0)
    upper = _sphere(40_000, r, rng)
    upper = upper[upper[:, 2] > 0.0]
    half = completion_error(CompletedCloud(upper, np.ones(len(upper)), "none", len(upper)), surface, table)
    assert half.reconstructed_median is None and half.reconstructed_p90 is None
    assert half.coverage == pytest.approx(0.055 / 0.095, abs=0.01)


def _box_points(lo: tuple[float, float, float], hi: tuple[float, float, float], step: float) -> np.ndarray:
    """Points on a grid over the top and the four sides of the axis-aligned box ``lo``-``hi`` [m]."""
    xs, ys, zs = (np.arange(a, b + 1e-9, step) for a, b in zip(lo, hi))
    top = np.array([(x, y, hi[2]) for x in xs for y in ys])
    sides = [np.array([(x, y, z) for x in xs for z in zs]) for y in (lo[1], hi[1])]
    sides += [np.array([(x, y, z) for y in ys for z in zs]) for x in (lo[0], hi[0])]
    return np.unique(np.vstack([top, *sides]), axis=0)


def test_the_upright_box_of_a_turned_box_is_the_box() -> None:
    """The box around a 120 x 40 x 30 mm box's points turned 30 deg about the vertical: its least-area footprint
    is the box's own (volume a * b * h, however it is turned), its long side along the box's 120 mm."""
    pts = _box_points((-0.06, -0.02, 0.0), (0.06, 0.02, 0.03), 0.005)
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    turned = pts @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    volume, side = _upright_box(turned + [0.3, -0.1, 0.75], 0.75)
    assert volume == pytest.approx(0.12 * 0.04 * 0.03, rel=1e-9)
    assert abs(side @ [c, s]) == pytest.approx(1.0, abs=1e-9)


def test_points_on_one_vertical_plane_have_a_box_of_no_volume_and_are_not_cut() -> None:
    """A face seen edge-on (points on one vertical plane, its footprint a line): its upright box has no volume,
    its long side along the line, and there is nothing to cut; nor in 15 points, too few for two parts of 10."""
    t = np.linspace(0.0, 0.1, 21)
    face = np.array([(x, 0.5 * x, z) for x in t for z in (0.0, 0.02, 0.04)])
    volume, side = _upright_box(face, 0.0)
    assert volume == 0.0 and abs(side @ np.array([1.0, 0.5]) / np.hypot(1.0, 0.5)) == pytest.approx(1.0)
    assert len(_segments(face, 0.0, 4)) == 1
    few = _box_points((0.0, 0.0, 0.0), (0.15, 0.04, 0.05), 0.005)[:15]
    assert len(_segments(few, 0.0, 4)) == 1


def test_an_l_shaped_object_is_cut_into_two_boxes_that_tile_it_and_a_straight_one_is_left_whole() -> None:
    """An L on the table (a 150 x 40 mm arm and a 40 x 100 mm leg, 50 mm high; its points with 1 mm of noise, as
    the D455's): its upright box holds about twice the boxes of the arm and the leg together. It is cut once,
    into two parts whose boxes hold within 5 % of those two (no part spans the empty corner), the same parts
    however the L is turned about the vertical. A straight 150 x 40 mm bar frees nothing by a cut: left whole."""
    rng = np.random.default_rng(0)
    arm = _box_points((0.0, 0.0, 0.0), (0.15, 0.04, 0.05), 0.005)
    leg = _box_points((0.0, 0.04, 0.0), (0.04, 0.14, 0.05), 0.005)
    pts = np.vstack([arm, leg[leg[:, 1] > 0.04 + 1e-9]])  # not the face the two share
    pts = pts + rng.normal(0.0, 0.001, pts.shape)
    first = None
    for deg in (0.0, 37.0, 100.0):
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        turned = pts @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        tiles = _upright_box(turned[: len(arm)], 0.0)[0] + _upright_box(turned[len(arm) :], 0.0)[0]
        assert _upright_box(turned, 0.0)[0] > 1.9 * tiles
        parts = _segments(turned, 0.0, 4)
        assert len(parts) == 2
        assert np.array_equal(np.sort(np.concatenate(parts)), np.arange(len(pts)))
        assert sum(_upright_box(turned[p], 0.0)[0] for p in parts) < 1.05 * tiles, deg
        first = parts if first is None else first
        assert all(np.array_equal(a, b) for a, b in zip(parts, first)), deg
    bar = arm + rng.normal(0.0, 0.001, arm.shape)
    assert len(_segments(bar, 0.0, 4)) == 1


def _camera_batch_snapshot(label: str, pose: int):
    """The snapshot (scene, D455 frame, completed cloud) of ycb_camera_batch's object ``label`` on ``pose``."""
    from sim.trials.batch import expand, load_batch

    units = expand(load_batch(SCENARIOS / "ycb_camera_batch.toml"))
    unit = next(u for u in units if u.label == label and u.pose == pose and u.planner == "quickgrasp")
    return take_snapshot(unit.scenario, trial=pose)


@pytest.mark.ycb
@pytest.mark.parametrize("pose", [0, 5, 9])
def test_a_drill_on_its_side_seen_by_the_d455_is_completed_near_its_surface(pose: int) -> None:
    """ycb_camera_batch's power drill, lying on its side (a T: body, handle, battery) on poses 0, 5 and 9: the
    completion cuts its points where that frees the most box volume, so the handle, the body and the battery
    are fitted apart, and the body, a cylinder lying on its side, from a start of that shape. The 90th
    percentile of the reconstructed points' distances to the true surface is below 12 mm (measured 9.0, 9.0,
    9.1 mm). Cut into four equal counts along the drill, one piece held handle and body together and reached
    past the handle into the hidden space (17.6, 18.3, 20.2 mm): the handle's far face was missing at the centre
    of mass, and QuickGrasp took the drill by its ends, where it slipped."""
    snap = _camera_batch_snapshot("035_power_drill", pose)
    assert snap.cloud.method == "superquadric"
    surface = oracle_cloud(snap.obj, snap.scene.object_pose(), 40000, np.random.default_rng(3))
    assert completion_error(snap.cloud, surface, snap.scene.table_top_z).reconstructed_p90 < 0.012


@pytest.mark.ycb
def test_a_hammer_seen_by_the_d455_is_completed_by_four_superquadrics_nearer_its_surface():
    """One superquadric cannot take a hammer (head and handle): its fit misses the observed points by more
    than ``split_rms``, so the completion cuts the points into four parts, where a cut frees the most volume
    of the upright boxes around them, and fits each. The reconstructed points then lie nearer the true
    surface (ycb_camera_batch's hammer, pose 0; measured: median 5.6 -> 2.6 mm, 95th percentile 21.8 -> 5.7
    mm; cut into four equal counts along the hammer's length, 6.3 -> 2.6 and 22.1 -> 11.2 mm)."""
    snap = _camera_batch_snapshot("048_hammer", 0)
    none = complete(CompletionConfig(method="none"), scene=snap.scene, frame=snap.frame, camera=snap.camera)
    mask = object_mask(snap.frame, snap.scene.object_geom_ids)
    surface = cKDTree(oracle_cloud(snap.obj, snap.scene.object_pose(), 40000, np.random.default_rng(3)))
    median, far = {}, {}
    for pieces in (1, 4):
        pts, conf, shapes = superquadric_cloud(
            none.points, snap.frame, snap.scene.table_top_z, np.random.default_rng(0), mask=mask, pieces=pieces
        )
        assert len(shapes) == pieces
        median[pieces], far[pieces] = np.percentile(surface.query(pts[conf < 1])[0], [50, 95])
    assert median[4] < 0.5 * median[1] and far[4] < 0.35 * far[1]
