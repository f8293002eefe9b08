"""Grasp matrix ranks, residuals against analytic answers and SLSQP, force-closure tests."""

import numpy as np
import pytest

from quickgrasp import closure
from quickgrasp.contact import contact_frames, grasp_matrix, pinch3_contacts, primitive_wrenches
from quickgrasp.quality import (
    AXES,
    OCTANTS,
    grip_load,
    residual_exact,
    residuals,
    residuals_nnls,
    stability_cost,
)

ANTIPODAL = np.array([[-0.03, 0.0, 0.0], [0.03, 0.0, 0.0]])
INWARD = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])


def random_grasps(n, seed=0, tilt=0.2):
    rng = np.random.default_rng(seed)
    p = np.stack(
        [np.c_[np.full(n, -0.03), rng.normal(0, 0.01, (n, 2))], np.c_[np.full(n, 0.03), rng.normal(0, 0.01, (n, 2))]],
        axis=1,
    )
    nrm = INWARD[None] + rng.normal(0, tilt, (n, 2, 3))
    return p, nrm / np.linalg.norm(nrm, axis=-1, keepdims=True)


def test_contact_frames_are_rotations_with_z_along_the_normal():
    """Each contact frame is orthonormal, right-handed, with z the inward normal."""
    _, n = random_grasps(50, tilt=1.0)
    r = contact_frames(n)
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    np.testing.assert_allclose(r[..., 2], n, atol=1e-12)


def test_grasp_matrix_rank_is_5_for_two_point_contacts_and_6_otherwise():
    """Two hard contacts cannot resist spin about their line (rank 5); soft and pinch-3 can."""
    assert np.linalg.matrix_rank(grasp_matrix(ANTIPODAL, INWARD, model="point")) == 5
    assert np.linalg.matrix_rank(grasp_matrix(ANTIPODAL, INWARD, model="soft")) == 6
    p3, n3 = pinch3_contacts(ANTIPODAL, INWARD, np.array([0.0, 1.0, 0.0]), 0.04)
    assert grasp_matrix(p3, n3).shape == (6, 9)
    assert np.linalg.matrix_rank(grasp_matrix(p3, n3)) == 6


def test_grasp_matrix_maps_a_normal_push_to_force_and_moment_about_the_com():
    """G f for a unit normal force at p gives the force n and the moment p x n."""
    p = np.array([[0.02, 0.01, 0.0], [-0.02, -0.01, 0.0]])
    n = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    g = grasp_matrix(p, n, model="point")
    f = np.zeros(6)
    f[2] = 1.0  # first contact, normal component
    w = g @ f
    np.testing.assert_allclose(w[:3], n[0], atol=1e-12)
    np.testing.assert_allclose(w[3:], np.cross(p[0], n[0]), atol=1e-12)


def test_residual_of_an_offset_contact_line_matches_the_closed_form():
    """A force across a contact line at distance d from the COM leaves (d/L)^2 / (1 + (d/L)^2)."""
    d, length = 0.01, 0.05
    p = ANTIPODAL + np.array([0.0, 0.0, d])
    r = residuals(p, INWARD, com=np.zeros(3), model="point", torque_length=length)
    expected = (d / length) ** 2 / (1 + (d / length) ** 2)
    # Forces along y are unbalanceable about the x-line through z = d; x and z are balanced.
    np.testing.assert_allclose(r[[2, 3]], expected, rtol=1e-9)
    np.testing.assert_allclose(r[[0, 1, 4, 5]], 0.0, atol=1e-12)


def test_fast_residuals_equal_nnls_on_the_linearised_cone():
    """The batched SVD fast path and per-grasp NNLS give the same residuals."""
    for model in ("point", "soft"):
        p, n = random_grasps(80, seed=3)
        w = primitive_wrenches(p, n, model=model, torque_length=0.05)
        np.testing.assert_allclose(
            residuals(p, n, com=np.zeros(3), model=model, torque_length=0.05), residuals_nnls(w), atol=1e-10
        )


@pytest.mark.parametrize("model", ["point", "soft"])
def test_nnls_residuals_agree_with_slsqp_on_the_exact_cone(model):
    """With a fine linearisation, NNLS residuals approach the exact-cone SLSQP optimum."""
    p, n = random_grasps(6, seed=5, tilt=0.35)
    w = primitive_wrenches(p, n, model=model, facets=64, torque_length=0.05)
    fast = residuals_nnls(w)
    for i in range(len(p)):
        for j, axis in enumerate(AXES):
            exact = residual_exact(p[i], n[i], axis, model=model, torque_length=0.05)
            # The inscribed 64-gon is slightly smaller than the exact cone: fast >= exact,
            # and the gap is the linearisation's, small.
            assert exact <= fast[i, j] + 1e-9
            assert fast[i, j] - exact < 5e-3


def test_paper_cost_is_a_sum_over_octants_of_products():
    """cost='paper' is sum_octants prod_axes r; 'sum' the mean; 'max' the worst."""
    r = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    paper = sum(r[i] * r[j] * r[k] for i, j, k in OCTANTS)
    assert stability_cost(r, "paper") == pytest.approx(paper)
    assert paper == pytest.approx((0.1 + 0.2) * (0.3 + 0.4) * (0.5 + 0.6))
    assert stability_cost(r, "sum") == pytest.approx(r.mean())
    assert stability_cost(r, "max") == pytest.approx(0.6)


def test_force_closure_tests_on_antipodal_and_tilted_grasps():
    """Nguyen passes inside the cone; hull needs soft fingers; the SVD rule ignores friction."""
    assert closure.nguyen(ANTIPODAL, INWARD, friction=0.5)
    assert not closure.hull(ANTIPODAL, INWARD, model="point", torque_length=0.05)
    assert closure.hull(ANTIPODAL, INWARD, model="soft", torque_length=0.05)
    tilted = INWARD.copy()
    tilted[0] = [np.cos(0.6), np.sin(0.6), 0.0]  # 34 deg > atan(0.5) = 26.6 deg
    assert not closure.nguyen(ANTIPODAL, tilted, friction=0.5)
    assert not closure.hull(ANTIPODAL, tilted, model="soft", torque_length=0.05)
    assert closure.svd_rule(ANTIPODAL, tilted, model="soft")  # rank only: passes anyway
    assert not closure.svd_rule(ANTIPODAL, INWARD, model="point")


def test_fast_hull_test_agrees_with_the_lp_margin():
    """positively_spans (NNLS) and the LP margin decide force closure alike."""
    p, n = random_grasps(40, seed=7, tilt=0.4)
    w = primitive_wrenches(p, n, model="soft", torque_length=0.05)
    for m in w:
        assert closure.positively_spans(m) == (closure.hull_margin(m) > 1e-9)


def test_least_friction_is_the_tilt_tangent_for_two_soft_fingers():
    """Two soft fingers whose normals lean theta off their contact line: force closure from
    mu = tan(theta) up (Nguyen), with the cone as a pyramid of 8 facets whose radius lies between
    mu cos(pi / 8) and mu: the least coefficient exceeds tan(theta), the one below it falls short."""
    mus = np.round(np.arange(1, 11) * 0.1, 2)
    levels = []
    for deg in (0.0, 10.0, 20.0, 30.0, 40.0, 60.0):
        tilted = INWARD.copy()
        t = np.radians(deg)
        tilted[0] = [np.cos(t), np.sin(t), 0.0]
        got = closure.least_friction(ANTIPODAL, tilted, mus, model="soft", torque_length=0.05)
        if got < len(mus):
            assert mus[got] > np.tan(t), (deg, got)
        else:
            assert mus[-1] * np.cos(np.pi / 8) <= np.tan(t), deg
        if got > 0:
            assert mus[got - 1] * np.cos(np.pi / 8) <= np.tan(t), (deg, got)
        levels.append(int(got))
    assert levels[0] == 0 and levels[-1] == len(mus) and np.all(np.diff(levels) > 0)


def test_least_friction_agrees_with_the_hull_test_at_every_coefficient():
    """On random three-contact pinches (point contacts), the index is the first coefficient at
    which closure.hull passes, and the verdict never flips back above it."""
    rng = np.random.default_rng(3)
    p, n = random_grasps(60, seed=5, tilt=0.35)
    lateral = rng.normal(size=(60, 3))
    p3, n3 = pinch3_contacts(p, n, lateral, 0.04)
    n3 = n3 + rng.normal(0, 0.2, n3.shape)
    n3 /= np.linalg.norm(n3, axis=-1, keepdims=True)
    mus = np.array([0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0])
    got = closure.least_friction(p3, n3, mus, torque_length=0.05)
    verdicts = np.stack([closure.hull(p3, n3, friction=m, torque_length=0.05) for m in mus], axis=1)
    want = np.where(verdicts.any(axis=1), verdicts.argmax(axis=1), len(mus))
    np.testing.assert_array_equal(got, want)
    assert len(set(got.tolist())) > 3  # the sample spans several levels
    for row, first in zip(verdicts, want):
        assert row[first:].all()
    with pytest.raises(ValueError, match="ascending"):
        closure.least_friction(p3, n3, mus[::-1])
    with pytest.raises(ValueError, match="facets must be >= 2"):
        closure.least_friction(p3, n3, mus, facets=1)


def test_paper_cost_cannot_see_a_com_offset_that_the_sum_cost_grows_with():
    """Two hard contacts across x, the line 0..30 mm off the COM along z: the paper's
    product is 0 for every offset (each octant holds a balanced axis); 'sum' grows."""
    paper, total = [], []
    for d in (0.0, 0.01, 0.02, 0.03):
        r = residuals(ANTIPODAL + [0.0, 0.0, d], INWARD, com=np.zeros(3), model="point", torque_length=0.05)
        paper.append(stability_cost(r, "paper"))
        total.append(stability_cost(r, "sum"))
    np.testing.assert_array_equal(paper, 0.0)
    assert total[0] == 0.0 and np.all(np.diff(total) > 0)


@pytest.mark.parametrize(
    "com, contacts, expected",
    [
        # The COM below the midpoint: friction carries the weight alone, 1 / (2 mu).
        ((0.0, 0.0, -0.02), ((-0.02, 0, 0), (0.02, 0, 0)), 1.0),
        # 100 mm beside a level closing line along x: torque about the line, for torsion alone.
        ((0.0, 0.1, 0.0), ((-0.02, 0, 0), (0.02, 0, 0)), 0.1 / (2 * 0.005)),
        # 100 mm along the line: torque across it, for the pads' opposite forces 40 mm apart.
        ((0.1, 0.0, 0.0), ((-0.02, 0, 0), (0.02, 0, 0)), 0.1 / (0.5 * 0.04)),
        # A vertical squeeze 30 mm beside the COM: no torque about the (vertical) line.
        ((0.03, 0.0, 0.0), ((0, 0, -0.02), (0, 0, 0.02)), 0.03 / (0.5 * 0.04)),
    ],
    ids=["through", "beside", "along", "vertical"],
)
def test_grip_load_matches_the_closed_form(com, contacts, expected):
    """Squeeze force per unit weight (mu 0.5, torsion 5 mm, up +z), also for a batch."""
    pts = np.asarray(contacts, dtype=float)
    assert grip_load(pts, com, (0, 0, 1), 0.5, 0.005) == pytest.approx(expected, rel=1e-12)
    batch = grip_load(np.stack([pts, pts[::-1]]), com, (0, 0, 1), 0.5, 0.005)
    np.testing.assert_allclose(batch, expected, rtol=1e-12)  # either finger first


@pytest.mark.parametrize(
    "com, expected",
    [
        # Through the COM's vertical: the weight alone, as for two pads.
        ((0.0, 0.0, -0.02), 1.0),
        # 100 mm beside the line: the three fingers' torsion (F + F/2 + F/2) and B and C's couple,
        # mu F/2 each 45 mm apart.
        ((0.0, 0.1, 0.0), 0.1 / (2 * 0.005 + 0.5 * 0.5 * 0.045)),
        # 100 mm along it: opposite tangential forces 40 mm apart, as for two pads.
        ((0.1, 0.0, 0.0), 0.1 / (0.5 * 0.04)),
    ],
    ids=["through", "beside", "along"],
)
def test_a_pinchs_grip_load_counts_fingers_b_and_c_as_a_couple(com, expected):
    """A pinch 40 mm wide along x, B and C 45 mm apart (mu 0.5, torsion 5 mm): 100 mm beside the
    COM it needs 2.1 times less squeeze than two pads (10); along the line as much (5)."""
    pts = np.array([(-0.02, 0.0, 0.0), (0.02, 0.0, 0.0)])
    assert grip_load(pts, com, (0, 0, 1), 0.5, 0.005, 0.045) == pytest.approx(expected, rel=1e-12)
    assert grip_load(pts, com, (0, 0, 1), 0.5, 0.005, 0.045) <= grip_load(pts, com, (0, 0, 1), 0.5, 0.005)


@pytest.mark.parametrize("model", ["point", "soft"])
@pytest.mark.parametrize("shape", [(2,), (3,), (5, 3), (2, 4, 2)])
def test_primitive_wrenches_are_the_pyramid_edges_and_their_moments(model, shape):
    """Column by column: each edge f = R (mu cos a, mu sin a, 1) of contact i's pyramid and its moment
    (p_i - com) x f / torque_length (soft: + / - torsion n_i / torque_length beside it), computed here
    with np.cross; the same bits as the planner's arrangement of them, for batches of any shape."""
    rng = np.random.default_rng(7)
    p = rng.normal(0, 0.04, shape + (3,))
    n = rng.normal(size=shape + (3,))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    com, mu, facets, length, torsion = np.array([0.01, -0.02, 0.005]), 0.4, 6, 0.08, 0.004
    w = primitive_wrenches(
        p, n, com=com, model=model, friction=mu, torsion=torsion, facets=facets, torque_length=length
    )
    e = facets * (2 if model == "soft" else 1)
    k = shape[-1]
    assert w.shape == shape[:-1] + (6, k * e)
    rot = contact_frames(n)
    a = 2.0 * np.pi * np.arange(facets) / facets
    edges = np.stack([mu * np.cos(a), mu * np.sin(a), np.ones(facets)])
    for index in np.ndindex(*shape[:-1]):
        for i in range(k):
            f = rot[index + (i,)] @ edges  # (3, facets)
            moment = np.cross(p[index + (i,)] - com, f.T).T / length
            block = w[index][:, i * e : (i + 1) * e]
            if model == "point":
                np.testing.assert_array_equal(block, np.vstack([f, moment]))
            else:
                spin = torsion * n[index + (i,)][:, None] / length
                np.testing.assert_allclose(
                    block, np.vstack([np.hstack([f, f]), np.hstack([moment + spin, moment - spin])])
                )
