"""Symmetries of analytic surfaces, and distances between grasps up to them."""

from __future__ import annotations

import numpy as np
import pytest

from quickgrasp import shapes
from quickgrasp.symmetry import Symmetry, find_symmetry, symmetric_distance
from quickgrasp.table1 import midpoint_spread


def _frame(sym: Symmetry, u: np.ndarray) -> np.ndarray:
    """A point given in the symmetry's principal frame, back in the object frame."""
    return sym.centre + sym.axes @ u


def test_a_box_has_three_mirror_planes_and_no_round_axis():
    sym = find_symmetry(shapes.box((0.06, 0.05, 0.12), n=20000, rng=np.random.default_rng(0)).points)
    assert sym.kind == "mirror x3"
    assert sym.mirror.all() and not sym.round.any()
    a = _frame(sym, np.array([0.01, 0.02, 0.03]))
    # Mirror images of a point are the same point; a real offset is measured in full.
    for flip in ([-1, 1, 1], [1, -1, 1], [-1, -1, -1]):
        assert symmetric_distance(sym, a, _frame(sym, np.array([0.01, 0.02, 0.03]) * flip)) == pytest.approx(
            0, abs=1e-12
        )
    assert symmetric_distance(sym, a, _frame(sym, np.array([0.01, 0.02, 0.045]))) == pytest.approx(0.015)


def test_a_cylinder_is_round_about_its_axis():
    sym = find_symmetry(shapes.cylinder(n=20000, rng=np.random.default_rng(1)).points)
    assert sym.kind == "axis"
    k = int(np.argmax(sym.round))
    assert abs(sym.axes[2, k]) > 0.999  # the cylinder's axis is z
    a = np.array([0.02, 0.0, 0.01])
    turned = np.array([0.02 * np.cos(1.0), 0.02 * np.sin(1.0), 0.01])
    # Equal up to the sample's centroid and axis estimate (0.1 mm here).
    assert symmetric_distance(sym, a, turned) == pytest.approx(0, abs=5e-4)
    # Heights 30 mm apart and radii 5 mm apart: the distance is exactly their hypotenuse.
    assert symmetric_distance(sym, a, np.array([0.0, 0.025, 0.04])) == pytest.approx(np.hypot(0.03, 0.005), abs=1e-3)


def test_a_sphere_is_round_about_every_axis():
    sym = find_symmetry(shapes.sphere(n=20000, rng=np.random.default_rng(2)).points)
    assert sym.kind == "sphere"
    c = sym.centre
    assert symmetric_distance(sym, c + [0.01, 0, 0], c + [0, 0, -0.01]) == pytest.approx(0, abs=1e-12)
    assert symmetric_distance(sym, c + [0.01, 0, 0], c + [0, 0.004, 0]) == pytest.approx(0.006)


def test_a_bump_on_one_face_breaks_that_mirror():
    """A 40 mm cap on the +z end of a box: no longer mirror-symmetric end to end."""
    box = shapes.box((0.06, 0.05, 0.12), n=20000, rng=np.random.default_rng(3)).points
    cap = shapes.sphere(0.02, n=2000, rng=np.random.default_rng(4)).points + [0.0, 0.0, 0.075]
    sym = find_symmetry(np.concatenate([box, cap]))
    k = int(np.argmax(np.abs(sym.axes[2])))  # the principal axis along z
    assert not sym.mirror[k]
    assert sym.mirror.sum() == 2


def test_no_symmetry_is_the_plain_distance():
    a, b = np.array([0.01, 0.02, 0.03]), np.array([-0.01, 0.02, 0.03])
    assert symmetric_distance(Symmetry.none(), a, b) == pytest.approx(0.02)


def test_midpoint_spread_up_to_symmetry():
    """Grasps at either end of a box are one grasp up to its mirrors; the plain spread is their distance."""
    sym = find_symmetry(shapes.box((0.06, 0.05, 0.12), n=20000, rng=np.random.default_rng(5)).points)
    ends = [_frame(sym, np.array([s * 0.025, 0.0, 0.0])) for s in (1, -1)]
    tops = [np.stack([e - 0.02 * sym.axes[:, 0], e + 0.02 * sym.axes[:, 0]]) for e in ends]
    assert midpoint_spread(tops) == pytest.approx(0.05)
    assert midpoint_spread(tops, sym) == pytest.approx(0, abs=1e-12)


def test_find_symmetry_refuses_too_few_points():
    with pytest.raises(ValueError, match="N >= 10"):
        find_symmetry(np.zeros((3, 3)))
