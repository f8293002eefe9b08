"""Preprocessing: outward normals on analytic shapes, thin parts included."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import quickgrasp as qg
from quickgrasp import shapes


def _wrong_normals(shape) -> float:
    cloud = qg.prepare_cloud(shape.points)
    _, i = cKDTree(shape.points).query(cloud.points)
    return float(np.mean(np.sum(cloud.normals * shape.normals[i], axis=1) < 0))


@pytest.mark.parametrize(
    "make",
    [
        lambda: shapes.box(n=20000, rng=np.random.default_rng(1)),
        lambda: shapes.cylinder(n=20000, rng=np.random.default_rng(2)),
        lambda: shapes.sphere(n=12000, rng=np.random.default_rng(3)),
        lambda: shapes.ellipsoid(n=12000, rng=np.random.default_rng(4)),
    ],
    ids=["box", "cylinder", "sphere", "ellipsoid"],
)
def test_normals_of_a_complete_cloud_point_outward(make):
    """Every estimated normal of a closed analytic surface points outward."""
    assert _wrong_normals(make()) == 0.0


def test_normals_of_a_plate_thinner_than_the_orientation_grid_point_outward():
    """A 4 mm plate (both faces inside one k-NN neighbourhood at 3 mm voxels): at most
    2 % of the normals point inward (the propagated orientation alone got half wrong)."""
    plate = shapes.box((0.08, 0.06, 0.004), n=30000, rng=np.random.default_rng(3))
    assert _wrong_normals(plate) < 0.02


def test_normals_face_the_sensor_for_a_partial_cloud():
    """With a viewpoint, every normal points toward the sensor."""
    shape = shapes.sphere(n=12000, rng=np.random.default_rng(5))
    front = shape.points[shape.points[:, 2] > 0]
    viewpoint = np.array([0.0, 0.0, 0.5])
    cloud = qg.prepare_cloud(front, viewpoint=viewpoint)
    assert np.all(np.sum(cloud.normals * (viewpoint - cloud.points), axis=1) > 0)
