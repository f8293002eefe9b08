"""Robust force closure: analytic box grasps, the friction cone, seeding, inputs."""

from __future__ import annotations

import numpy as np
import pytest

from quickgrasp.errors import ConfigError, InputError
from quickgrasp.evaluation import ClosureTest, ReferenceSurface, reference_surface, robust_force_closure
from quickgrasp.mesh import TriangleMesh, cup_mesh

# Box 40 (x) x 60 (y) x 30 (z) mm centred at the origin.
HALF = np.array([0.020, 0.030, 0.015])


def box_mesh(half: np.ndarray = HALF) -> TriangleMesh:
    """Closed box, faces wound counter-clockwise seen from outside (outward normals)."""
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = []
    for a, b, c, d in quads:
        faces += [(a, b, c), (a, c, d)]
    return TriangleMesh(corners, np.array(faces, dtype=np.int64))


@pytest.fixture(scope="module")
def box() -> ReferenceSurface:
    return reference_surface(box_mesh(), rng=np.random.default_rng(7), n=60_000)


ANTIPODAL = np.array([[-HALF[0], 0.0, 0.0], [HALF[0], 0.0, 0.0]])


def test_box_mesh_normals_point_outward(box: ReferenceSurface) -> None:
    """Every reference normal points away from the box centre, so snapping gives inward normals."""
    assert np.all(np.sum(box.normals * box.points, axis=1) > 0)
    _, inward, dist = box.snap(ANTIPODAL)
    np.testing.assert_allclose(inward, [[1, 0, 0], [-1, 0, 0]], atol=1e-12)
    assert dist.max() < 1e-3


@pytest.mark.parametrize("test", ["hull", "nguyen"])
def test_exactly_antipodal_box_grasp_is_certain_at_zero_sigma(box: ReferenceSurface, test: str) -> None:
    """Two soft fingers on the centres of opposite faces are force-closure in every trial at σ = 0."""
    r = robust_force_closure(
        ANTIPODAL,
        box,
        sigma=0.0,
        rng=np.random.default_rng(0),
        trials=100,
        closure=ClosureTest(test=test, model="soft"),
    )
    assert r.fraction == 1.0
    assert r.trials == 100 and r.snapped.shape == (100, 2, 3)


def test_robust_fc_falls_with_sigma(box: ReferenceSurface) -> None:
    """Larger perturbations push contacts over edges and tilt the contact line: the score drops."""
    scores = [
        robust_force_closure(ANTIPODAL, box, sigma=s, rng=np.random.default_rng(3), trials=100).fraction
        for s in (0.0, 0.004, 0.015, 0.04)
    ]
    assert scores[0] == 1.0
    assert scores[-1] < scores[1]
    assert scores[-1] < 0.6
    assert all(a >= b for a, b in zip(scores, scores[1:]))


def test_small_sigma_on_a_face_keeps_closure_within_the_cone(box: ReferenceSurface) -> None:
    """σ = 1 mm on 40 mm-apart faces tilts the line by a few degrees at most: well inside atan(0.5)."""
    r = robust_force_closure(ANTIPODAL, box, sigma=0.001, rng=np.random.default_rng(4), trials=50)
    assert r.fraction == 1.0


def test_contact_line_outside_the_friction_cone_scores_zero(box: ReferenceSurface) -> None:
    """Contacts on opposite faces offset by 30 mm along y: the line is atan(30/40) = 36.9 degrees off
    the normals, outside the 26.6-degree cone of mu = 0.5: never force-closure at σ = 0."""
    skew = np.array([[-HALF[0], -0.015, 0.0], [HALF[0], 0.015, 0.0]])
    for test in ("hull", "nguyen"):
        r = robust_force_closure(
            skew, box, sigma=0.0, rng=np.random.default_rng(0), trials=100, closure=ClosureTest(test=test, model="soft")
        )
        assert r.fraction == 0.0
    # With mu = 1 (45 degrees) the same grasp is force-closure: the verdict is the cone's.
    r = robust_force_closure(
        skew, box, sigma=0.0, rng=np.random.default_rng(0), trials=10, closure=ClosureTest(model="soft", friction=1.0)
    )
    assert r.fraction == 1.0


def test_two_hard_point_contacts_are_never_closure_but_three_can_be(box: ReferenceSurface) -> None:
    """Hull and SVD tests: two point contacts leave spin about their line free (rank 5); a pinch
    of three point contacts (A against B and C) on opposite faces is force-closure."""
    for test in ("hull", "svd"):
        r = robust_force_closure(
            ANTIPODAL,
            box,
            sigma=0.0,
            rng=np.random.default_rng(0),
            trials=5,
            closure=ClosureTest(test=test, model="point"),
        )
        assert r.fraction == 0.0
    pinch = np.array([[-HALF[0], 0.0, 0.0], [HALF[0], 0.0125, 0.0], [HALF[0], -0.0125, 0.0]])
    r = robust_force_closure(
        pinch, box, sigma=0.0, rng=np.random.default_rng(0), trials=5, closure=ClosureTest(test="hull", model="point")
    )
    assert r.fraction == 1.0


def test_metric_is_seeded(box: ReferenceSurface) -> None:
    """Same seed: identical trials and fraction; different seed: a different sample of trials."""
    kw = dict(sigma=0.012, trials=100)
    a = robust_force_closure(ANTIPODAL, box, rng=np.random.default_rng(11), **kw)
    b = robust_force_closure(ANTIPODAL, box, rng=np.random.default_rng(11), **kw)
    c = robust_force_closure(ANTIPODAL, box, rng=np.random.default_rng(12), **kw)
    assert a.fraction == b.fraction
    np.testing.assert_array_equal(a.success, b.success)
    np.testing.assert_array_equal(a.snapped, b.snapped)
    assert not np.array_equal(a.snapped, c.snapped)
    assert 0.0 < a.fraction < 1.0 and not np.array_equal(a.success, c.success)


def test_reference_surface_sampling_is_seeded() -> None:
    """The reference sample is a pure function of the mesh and the generator's seed."""
    a = reference_surface(box_mesh(), rng=np.random.default_rng(5), n=1000)
    b = reference_surface(box_mesh(), rng=np.random.default_rng(5), n=1000)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_allclose(a.bbox_diagonal, 2 * np.linalg.norm(HALF), rtol=0.02)


def test_bounding_box_diagonal_is_the_spans_length() -> None:
    """A 3 x 4 x 12 box's diagonal is 13, exactly, wherever the box lies (no BLAS rounding)."""
    corners = np.array([[a, b, c] for a in (0.0, 3.0) for b in (0.0, 4.0) for c in (0.0, 12.0)])
    normals = np.tile([0.0, 0.0, 1.0], (8, 1))
    assert ReferenceSurface(corners, normals).bbox_diagonal == 13.0
    assert ReferenceSurface(corners - 7.5, normals).bbox_diagonal == 13.0


def test_bad_inputs_raise_clear_errors(box: ReferenceSurface) -> None:
    """Wrong shapes, negative σ, unknown tests and models are errors of the package's own kind."""
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="contacts"):
        robust_force_closure(np.zeros(3), box, sigma=0.0, rng=rng)
    with pytest.raises(ConfigError, match="sigma"):
        robust_force_closure(ANTIPODAL, box, sigma=-1.0, rng=rng)
    with pytest.raises(ConfigError, match="trials"):
        robust_force_closure(ANTIPODAL, box, sigma=0.0, rng=rng, trials=0)
    with pytest.raises(ConfigError, match="test"):
        ClosureTest(test="epsilon")
    with pytest.raises(ConfigError, match="pinch"):
        ClosureTest(model="pinch3")
    with pytest.raises(ConfigError, match="two contacts"):
        ClosureTest(test="nguyen")(np.zeros((3, 3)), np.ones((3, 3)))
    with pytest.raises(InputError, match="normals"):
        ReferenceSurface(np.zeros((10, 3)), np.zeros((9, 3)))


def test_hull_with_soft_fingers_agrees_with_nguyen_away_from_the_cone_edge() -> None:
    """Two soft fingers are force-closure exactly when the contact line lies inside both friction
    cones (Nguyen). On random grasps the hull test (64-facet cone) gives the same verdict except
    within 1 degree of the cone boundary, where the inscribed pyramid is slightly smaller."""
    rng = np.random.default_rng(21)
    n = 120
    p = rng.normal(scale=0.03, size=(n, 2, 3))
    line = p[:, 1] - p[:, 0]
    line /= np.linalg.norm(line, axis=1, keepdims=True)

    # inward normals tilted from the line by random angles up to 45 degrees
    def tilt(axis: np.ndarray) -> np.ndarray:
        v = rng.normal(size=axis.shape)
        v -= np.sum(v * axis, axis=1, keepdims=True) * axis
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        ang = rng.uniform(0, np.deg2rad(45), size=(len(axis), 1))
        return np.cos(ang) * axis + np.sin(ang) * v

    normals = np.stack([tilt(line), tilt(-line)], axis=1)
    half = np.arctan(0.5)
    ang = np.stack(
        [
            np.arccos(np.clip(np.sum(normals[:, 0] * line, axis=1), -1, 1)),
            np.arccos(np.clip(np.sum(normals[:, 1] * -line, axis=1), -1, 1)),
        ],
        axis=1,
    )
    clear = np.all(np.abs(ang - half) > np.deg2rad(1.0), axis=1)
    hull = ClosureTest(test="hull", model="soft", facets=64)(p, normals)
    nguyen = ClosureTest(test="nguyen")(p, normals)
    assert clear.sum() > 80 and nguyen[clear].any() and (~nguyen[clear]).any()
    np.testing.assert_array_equal(hull[clear], nguyen[clear])


def test_flat_face_grasp_matches_the_analytic_tilt_probability() -> None:
    """Two contacts on large parallel faces w apart under N(0, σ²I): the contact line stays in both
    exact cones iff the tangential offset difference Δ ~ N(0, 2σ²I₂) has |Δ| < μw, probability
    1 - exp(-(μw)²/(4σ²)); a contact also fails if its normal offset exceeds w/2 (it snaps to the
    far face). Here w = 5.66σ: 0.8647 x (1 - 2Φ(-2.83))² = 0.857."""
    from scipy.stats import norm

    sigma, w, mu = 0.010, 0.0566, 0.5
    slab = np.array([w / 2, 0.2, 0.2])  # faces 400 x 400 mm: no edge effects
    surface = reference_surface(box_mesh(slab), rng=np.random.default_rng(8), n=400_000)
    contacts = np.array([[-w / 2, 0.0, 0.0], [w / 2, 0.0, 0.0]])
    r = robust_force_closure(
        contacts,
        surface,
        sigma=sigma,
        rng=np.random.default_rng(9),
        trials=4000,
        closure=ClosureTest(test="nguyen", friction=mu),
    )
    expected = (1 - np.exp(-((mu * w) ** 2) / (4 * sigma**2))) * (1 - 2 * norm.cdf(-w / (2 * sigma))) ** 2
    assert expected == pytest.approx(0.857, abs=0.001)
    assert r.fraction == pytest.approx(expected, abs=0.025)  # 4.5 standard errors of 4000 trials


def test_jaw_closing_finds_the_outer_face_of_a_thin_wall() -> None:
    """On a 1 mm-walled cup, contacts planned on the INNER face of the wall: the nearest-point
    snap lands on either face and scores about half, the jaws close from outside, meet the outer
    face first and keep force closure; contacts on the outer face score 1 under both rules."""
    cup = reference_surface(cup_mesh(), rng=np.random.default_rng(0), n=200_000)
    inner = np.array([[-0.0295, 0.0, 0.05], [0.0295, 0.0, 0.05]])
    outer = np.array([[-0.03, 0.0, 0.05], [0.03, 0.0, 0.05]])
    test = ClosureTest(test="nguyen")
    kw = dict(sigma=0.002, trials=200, closure=test)
    snap_inner = robust_force_closure(inner, cup, rng=np.random.default_rng(1), **kw).fraction
    jaw_inner = robust_force_closure(
        inner, cup, rng=np.random.default_rng(1), contact_rule="jaw", opening=0.085, **kw
    ).fraction
    jaw_outer = robust_force_closure(
        outer, cup, rng=np.random.default_rng(1), contact_rule="jaw", opening=0.085, **kw
    ).fraction
    assert snap_inner < 0.8
    assert jaw_inner > 0.95 and jaw_outer > 0.95
    idx, valid = cup.jaw_contacts(inner[None], 0.085)
    assert valid[0]
    np.testing.assert_allclose(np.abs(cup.points[idx[0], 0]), 0.03, atol=0.0011)


def test_jaws_wider_than_the_object_opening_fail() -> None:
    """Jaws that open less than the object is wide start inside it: the trial fails."""
    cup = reference_surface(cup_mesh(), rng=np.random.default_rng(0), n=50_000)
    _, valid = cup.jaw_contacts(np.array([[[-0.03, 0, 0.05], [0.03, 0, 0.05]]]), 0.05)
    assert not valid[0]


def test_best_achievable_bounds_an_exact_face_grasp_and_is_seeded(box: ReferenceSurface) -> None:
    """The ceiling estimator is seeded (same seed, same answer), finds candidates on a box
    and is at least about as good as a centred face grasp (within the trials' noise)."""
    from quickgrasp.evaluation import best_achievable

    test = ClosureTest(test="nguyen")
    a = best_achievable(box, sigma=0.005, rng=np.random.default_rng(3), max_width=0.08, closure=test, samples=300)
    b = best_achievable(box, sigma=0.005, rng=np.random.default_rng(3), max_width=0.08, closure=test, samples=300)
    assert a.fraction == b.fraction and np.array_equal(a.contacts, b.contacts)
    assert a.candidates > 10
    extent = box.points.max(axis=0) - box.points.min(axis=0)
    axis = int(np.argmin(extent))
    centred = np.zeros((2, 3))
    centred[:, axis] = [box.points[:, axis].min(), box.points[:, axis].max()]
    ours = robust_force_closure(
        centred, box, sigma=0.005, rng=np.random.default_rng(4), trials=100, closure=test
    ).fraction
    assert a.fraction >= ours - 0.15


def cylinder_mesh(radius: float = 0.015, length: float = 0.1, segments: int = 64) -> TriangleMesh:
    """Closed cylinder along x, centred at the origin, outward-wound."""
    t = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.zeros(segments), radius * np.cos(t), radius * np.sin(t)], axis=1)
    ends = [[-length / 2, 0, 0], [length / 2, 0, 0]]
    v = np.concatenate([ring + ends[0], ring + ends[1], ends])
    faces = []
    for i in range(segments):
        j = (i + 1) % segments
        faces += [(i, j, segments + j), (i, segments + j, segments + i)]
        faces += [(2 * segments, j, i), (2 * segments + 1, segments + i, segments + j)]
    return TriangleMesh(v, np.asarray(faces, dtype=np.int64))


def test_the_pinch_ceiling_scores_contacts_on_the_surface() -> None:
    """Fingers B and C 40 mm apart across a 30 mm rod lie beside it: the ceiling's contacts are
    the surface points they snap to (perturbed from the fingers' positions, each snapped back with
    its move shrunk, the ceiling measured less noise than sigma), and its score is theirs."""
    from quickgrasp.evaluation import best_achievable

    rod = reference_surface(cylinder_mesh(), rng=np.random.default_rng(1), n=40_000)
    assert np.all(np.sum(rod.normals[:, 1:] * rod.points[:, 1:], axis=1) >= -1e-9)  # outward
    test = ClosureTest(test="hull", model="point")
    best = best_achievable(
        rod, sigma=0.004, rng=np.random.default_rng(2), max_width=0.15, closure=test, pinch_spacing=0.04, samples=400
    )
    assert best.candidates > 10
    _, _, dist = rod.snap(best.contacts)
    assert dist.max() < 1e-9


def test_the_ceiling_draws_until_enough_candidates_pass() -> None:
    """Where few samples make a candidate (a pinch on a thin rod), more are drawn, up to
    ``max_draws``; where the first draw makes enough, the answer is the one draw's, bit for bit."""
    from quickgrasp.evaluation import best_achievable

    rod = reference_surface(cylinder_mesh(), rng=np.random.default_rng(1), n=40_000)
    kw = dict(sigma=0.004, max_width=0.15, closure=ClosureTest(test="hull", model="point"), pinch_spacing=0.04)
    kw.update(samples=60, refine=0)
    one = best_achievable(rod, rng=np.random.default_rng(5), max_draws=1, **kw)
    more = best_achievable(rod, rng=np.random.default_rng(5), min_candidates=100, **kw)
    assert one.candidates < 100 <= more.candidates <= 8 * 60
    enough = best_achievable(rod, rng=np.random.default_rng(5), min_candidates=one.candidates, **kw)
    assert enough.candidates == one.candidates and enough.fraction == one.fraction
    assert np.array_equal(enough.contacts, one.contacts)


@pytest.mark.parametrize("bad", [{"min_candidates": 0}, {"max_draws": 0}, {"samples": 2.5}])
def test_the_ceiling_refuses_draw_settings_that_draw_nothing(box: ReferenceSurface, bad) -> None:
    from quickgrasp.evaluation import best_achievable

    with pytest.raises(ConfigError, match=f"best_achievable's {next(iter(bad))} must be a positive integer"):
        best_achievable(box, sigma=0.005, rng=np.random.default_rng(0), max_width=0.08, **bad)
