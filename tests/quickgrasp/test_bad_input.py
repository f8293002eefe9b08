"""Bad clouds raise InputError naming the problem; a huge cloud is planned in bounded size."""

import numpy as np
import pytest

import quickgrasp as qg
from quickgrasp import shapes


def test_empty_cloud_is_an_error():
    with pytest.raises(qg.InputError, match="empty"):
        qg.plan(np.zeros((0, 3)))


def test_wrong_shape_is_an_error():
    with pytest.raises(qg.InputError, match=r"\(N, 3\)"):
        qg.plan(np.zeros((10, 2)))


def test_all_nan_is_an_error_and_some_nan_are_dropped():
    """NaN/Inf points are dropped; a cloud of only NaN is an error."""
    with pytest.raises(qg.InputError, match="NaN"):
        qg.plan(np.full((100, 3), np.nan))
    pts = shapes.box(n=8000).points.copy()
    clean = qg.plan(pts)
    pts_bad = np.vstack([pts, np.full((50, 3), np.nan), np.full((5, 3), np.inf)])
    dirty = qg.plan(pts_bad)
    assert dirty.ok
    np.testing.assert_array_equal(dirty.grasps.contacts, clean.grasps.contacts)


def test_too_few_points_is_an_error():
    with pytest.raises(qg.InputError, match="at least"):
        qg.plan(shapes.sphere(n=20).points)


def test_points_on_a_line_are_an_error():
    t = np.linspace(0, 0.1, 500)
    with pytest.raises(qg.InputError, match="line"):
        qg.plan(np.c_[t, 2 * t, -t])


def test_points_on_a_plane_are_an_error():
    rng = np.random.default_rng(0)
    xy = rng.random((2000, 2)) * 0.1
    with pytest.raises(qg.InputError, match="one plane"):
        qg.plan(np.c_[xy, np.zeros(2000)])


def test_a_cloud_in_millimetres_is_an_error_that_says_so():
    with pytest.raises(qg.InputError, match="millimetres"):
        qg.plan(shapes.box(n=5000).points * 1000.0)


def test_an_object_larger_than_two_metres_is_an_error():
    with pytest.raises(qg.InputError, match="metres"):
        qg.plan(shapes.sphere(1.5, n=5000).points)


def test_duplicate_points_change_nothing():
    """Duplicated points collapse in the voxel grid: the plan is the same."""
    pts = shapes.box(n=8000).points
    once = qg.plan(pts)
    twice = qg.plan(np.vstack([pts, pts]))
    np.testing.assert_allclose(twice.grasps.contacts, once.grasps.contacts, atol=1e-12)


def test_a_million_point_cloud_is_downsampled_to_the_cap():
    """A 10^6-point cloud is bounded by max_points after downsampling and still planned."""
    pts = shapes.box(n=1_000_000, rng=np.random.default_rng(9)).points
    plan = qg.plan(pts)
    assert plan.ok
    assert plan.stats["points_in"] == 1_000_000
    assert plan.stats["points"] <= qg.PlannerConfig().max_points


def test_bad_config_values_are_errors_naming_the_field():
    with pytest.raises(qg.ConfigError, match="cost"):
        qg.PlannerConfig(cost="best")
    with pytest.raises(qg.ConfigError, match="voxel_size"):
        qg.PlannerConfig(voxel_size=3.0)
    with pytest.raises(qg.ConfigError, match="available presets"):
        qg.plan(shapes.box(n=5000).points, gripper="robotiq-9000")


def test_confidence_outside_unit_interval_is_an_error():
    pts = shapes.box(n=5000).points
    with pytest.raises(qg.InputError, match="confidence"):
        qg.plan(pts, confidence=np.full(len(pts), 2.0))


def test_a_centre_of_mass_far_from_the_object_is_an_error():
    """A COM given in the wrong frame or unit (metres away from the cloud) is refused."""
    with pytest.raises(qg.InputError, match="com"):
        qg.plan(shapes.box(n=5000).points, com=(5.0, 0.0, 0.0))


def test_a_non_finite_viewpoint_is_an_error():
    with pytest.raises(qg.InputError, match="viewpoint"):
        qg.plan(shapes.box(n=5000).points, viewpoint=(np.nan, 0.0, 1.0))


def test_confidence_that_is_all_nan_is_an_error_about_confidence():
    pts = shapes.box(n=5000).points
    with pytest.raises(qg.InputError, match="confidence"):
        qg.plan(pts, confidence=np.full(len(pts), np.nan))
