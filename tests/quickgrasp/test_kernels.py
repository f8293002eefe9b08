"""The planner's own kernels against SciPy, the reference they replace on the plan path:
nearest-neighbour queries (compiled and NumPy paths identical, bit for bit), spanning
forests with signs, NNLS, voxel morphology; and a plan that imports no SciPy at all. Also the
gripper's compiled candidate points and collision test and the predicted loss's compiled sums
against their NumPy twins, and the column-wise reductions against NumPy's axis forms."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy import ndimage
from scipy.optimize import nnls as scipy_nnls
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial import cKDTree

from quickgrasp import nnls as nnls_module
from quickgrasp import spatial
from quickgrasp.contact import primitive_wrenches
from quickgrasp.graph import spanning_signs
from quickgrasp.nnls import nnls, nnls_batch
from quickgrasp.quality import AXES
from quickgrasp.spatial import PointIndex
from quickgrasp.voxel import dilate, fill_holes


def _cases(count: int, seed: int = 0):
    """Random clouds in 1-D, 2-D and 3-D, every fourth on a lattice (many exact ties), with
    queries near the points and anywhere in the box, and random k and bounds."""
    rng = np.random.default_rng(seed)
    for t in range(count):
        d = int(rng.choice([1, 2, 3]))
        n = int(rng.integers(1, 2500))
        m = int(rng.integers(1, 300))
        pts = rng.random((n, d)) * rng.uniform(0.01, 1.0)
        if t % 4 == 0:
            pts = np.round(pts * 20) / 20
        near = min(m // 2, n)
        q = np.concatenate([pts[:near] + rng.normal(0, 0.01, (near, d)), rng.random((m - near, d))])
        k = int(rng.integers(1, 30))
        bound = float(rng.choice([np.inf, rng.uniform(0.001, 0.3)]))
        yield pts, q, k, bound


def test_the_compiled_kernels_are_built():
    """CI and `make install` compile quickgrasp/_native.c; the NumPy twins are the fallback."""
    assert spatial.NATIVE is not None and nnls_module.NATIVE is not None


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_knn_distances_are_exact_and_ties_go_by_point_number(native, monkeypatch):
    """Distances equal SciPy's k-d tree's to the last bit; equal distances are ordered by
    point number, so the indices follow (dist, index) order exactly."""
    if not native:
        monkeypatch.setattr(spatial, "NATIVE", None)
    for pts, q, k, bound in _cases(120):
        dist, idx = PointIndex(pts).query(q, k=k, distance_upper_bound=bound)
        ref_d, _ = cKDTree(pts).query(q, k=k, distance_upper_bound=bound)
        dist, idx, ref_d = (np.asarray(a).reshape(len(q), -1) for a in (dist, idx, ref_d))
        assert np.array_equal(dist, ref_d)
        missing = np.isinf(dist)
        assert np.all(idx[missing] == len(pts)) and np.all(idx[~missing] < len(pts))
        # Nearest first, equal distances by point number, no point twice.
        d, i = np.where(missing, np.inf, dist), np.where(missing, len(pts), idx)
        later = (d[:, 1:] > d[:, :-1]) | ((d[:, 1:] == d[:, :-1]) & (i[:, 1:] > i[:, :-1]))
        assert np.all(later | missing[:, 1:])
        # Brute force decides which of the equally distant points belong.
        d2 = ((q[:, None, :] - pts[None]) ** 2).sum(axis=2)
        for row in range(0, len(q), 17):
            order = np.lexsort((np.arange(len(pts)), d2[row]))
            expect = [i for i in order[:k] if np.sqrt(d2[row, i]) < bound]
            assert idx[row, : len(expect)].tolist() == expect


def test_compiled_and_numpy_paths_give_the_same_bits(monkeypatch):
    for pts, q, k, bound in _cases(150, seed=1):
        radius = bound if bound < np.inf else 0.05
        index = PointIndex(pts)
        compiled = index.query(q, k=k, distance_upper_bound=bound), index.query_ball_points(q, radius)
        with monkeypatch.context() as m:
            m.setattr(spatial, "NATIVE", None)
            index = PointIndex(pts)
            numpy_path = index.query(q, k=k, distance_upper_bound=bound), index.query_ball_points(q, radius)
        assert np.array_equal(compiled[0][0], numpy_path[0][0]) and np.array_equal(compiled[0][1], numpy_path[0][1])
        assert [list(a) for a in compiled[1]] == [list(b) for b in numpy_path[1]]


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_noted_neighbour_distances_change_no_answer(native, monkeypatch):
    """Grid cells sized from a full k-NN answer (``note_neighbour_distances``) or an estimate
    (``expect_knn_distance``) instead of a few probes, or from wrong ones: every k-NN answer
    stays the same, bit for bit."""
    if not native:
        monkeypatch.setattr(spatial, "NATIVE", None)
    for pts, q, k, bound in _cases(40, seed=3):
        if pts.shape[1] != 3 or len(pts) < 3:
            continue
        plain = PointIndex(pts).query(q, k=k, distance_upper_bound=bound)
        noted = PointIndex(pts)
        noted.note_neighbour_distances(noted.query(pts, k=min(len(pts), 25))[0])
        wrong = PointIndex(pts)
        wrong.note_neighbour_distances(1e-3 * np.sort(np.random.default_rng(0).random((len(pts), 25)), axis=1))
        expected = PointIndex(pts)
        expected.expect_knn_distance(max(k, 8), 1e-4)  # far too small: more rings, the same answer
        for index in (noted, wrong, expected):
            got = index.query(q, k=k, distance_upper_bound=bound)
            assert np.array_equal(got[0], plain[0]) and np.array_equal(got[1], plain[1])


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_ball_queries_match_the_kd_tree(native, monkeypatch):
    """Radius queries, as lists and as flat arrays, are SciPy's k-d tree's, each query ascending."""
    if not native:
        monkeypatch.setattr(spatial, "NATIVE", None)
    for pts, q, _, bound in _cases(60, seed=2):
        r = bound if bound < np.inf else 0.07
        ours = PointIndex(pts).query_ball_points(q, r)
        ref = cKDTree(pts).query_ball_point(q, r)
        assert [list(a) for a in ours] == [sorted(b) for b in ref]
        assert PointIndex(pts).query_ball_point(q[0], r) == sorted(cKDTree(pts).query_ball_point(q[0], r))
        counts, flat = PointIndex(pts).query_ball_flat(q, r)  # the same, as arrays
        assert counts.tolist() == [len(b) for b in ref]
        assert flat.tolist() == [i for b in ref for i in sorted(b)]


def test_far_and_non_finite_queries_find_nothing_or_the_true_nearest():
    pts = np.random.default_rng(3).random((200, 3))
    index = PointIndex(pts)
    dist, idx = index.query(np.array([[10.0, 0, 0], [np.nan, 0, 0], [np.inf, 0, 0]]))
    ref_d, ref_i = cKDTree(pts).query([10.0, 0, 0])
    assert dist[0] == ref_d and idx[0] == ref_i
    assert np.isinf(dist[1:]).all() and (idx[1:] == 200).all()
    assert index.query([0.5, 0.5, 0.5], k=3)[0].shape == (3,)
    with pytest.raises(ValueError, match="finite"):
        PointIndex([[0.0, np.nan, 0.0]])


def _scipy_forest(n, u, v, w):
    mst = minimum_spanning_tree(coo_matrix((w, (u, v)), shape=(n, n)).tocsr()).tocoo()
    return set(zip(np.minimum(mst.row, mst.col).tolist(), np.maximum(mst.row, mst.col).tolist()))


def test_spanning_forest_is_scipys_and_signs_multiply_along_tree_paths():
    rng = np.random.default_rng(4)
    for trial in range(40):
        n = int(rng.integers(2, 300))
        e = int(rng.integers(1, 4 * n))
        u, v = rng.integers(0, n, e), rng.integers(0, n, e)
        key = np.unique(np.minimum(u, v)[u != v] * n + np.maximum(u, v)[u != v])
        u, v = key // n, key % n
        w = rng.random(len(u)) + 0.01  # distinct weights: one minimum spanning forest
        sign = rng.choice([-1, 1], len(u))
        root, parity, tree = spanning_signs(n, u, v, w, sign)
        assert set(zip(u[tree].tolist(), v[tree].tolist())) == _scipy_forest(n, u, v, w), trial
        graph = coo_matrix((w, (u, v)), shape=(n, n)).tocsr()
        assert len(set(root.tolist())) == connected_components(graph, directed=False)[0]
        forest = coo_matrix((np.ones(len(tree)), (u[tree], v[tree])), shape=(n, n)).tocsr()
        edge_sign = {}
        for i in tree:
            edge_sign[(u[i], v[i])] = edge_sign[(v[i], u[i])] = sign[i]
        for r in set(root.tolist()):
            order, pred = breadth_first_order(forest, r, directed=False)
            walked = {r: 1}
            for node in order[1:]:
                walked[node] = walked[pred[node]] * edge_sign[(node, pred[node])]
            assert all(parity[node] == walked[node] and root[node] == r for node in order)


def _kkt(a, b, x, tol=1e-9):
    """Lawson-Hanson optimality: x >= 0; the gradient A^T (b - A x) is 0 where x > 0 and
    at most 0 where x = 0."""
    w = a.T @ (b - a @ x)
    scale = max(1.0, np.abs(a).max() * np.abs(b).max())
    return x.min() >= 0 and np.all(np.abs(w[x > 0]) <= tol * scale) and np.all(w[x == 0] <= tol * scale)


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_nnls_is_optimal_and_matches_scipy(native, monkeypatch):
    if not native:
        monkeypatch.setattr(nnls_module, "NATIVE", None)
    rng = np.random.default_rng(5)
    for cols in (1, 3, 16, 24, 48):
        a = rng.normal(size=(100, 6, cols))
        a[::3, :, : cols // 2] = a[::3, :, cols // 2 : 2 * (cols // 2)]  # repeated columns
        b = rng.normal(size=(100, 6))
        x, rnorm = nnls_batch(a, b)
        ref = np.array([scipy_nnls(ai, bi)[1] for ai, bi in zip(a, b)])
        # An exactly solvable problem's residual is 0 for SciPy and ~1e-13 in floating point here.
        assert np.allclose(rnorm, ref, rtol=1e-11, atol=1e-12)
        assert all(_kkt(ai, bi, xi) for ai, bi, xi in zip(a, b, x))
        # A problem's answer does not depend on the others in its stack.
        assert np.array_equal(nnls_batch(a[7:8], b[7:8])[0][0], x[7])
    single = nnls(a[0], b[0])
    assert np.isclose(single[1], ref[0], rtol=1e-11)
    # The NumPy solver's fallback for singular passive sets, one problem at a time.
    for ai, bi, r in zip(a[:20], b[:20], ref[:20]):
        xi = nnls_module._lawson_hanson(ai, bi)
        assert _kkt(ai, bi, xi) and np.isclose(np.linalg.norm(ai @ xi - bi), r, rtol=1e-11, atol=1e-13)


def test_nnls_on_grasp_wrenches_matches_scipy_to_round_off():
    """The planner's problems: primitive wrenches of 2 and 3 contacts against the six
    signed unit forces."""
    rng = np.random.default_rng(6)
    for k, model in [(2, "point"), (3, "point"), (2, "soft")]:
        p = rng.normal(size=(60, k, 3)) * 0.03
        n = rng.normal(size=(60, k, 3))
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        w = primitive_wrenches(p, n, com=np.zeros(3), model=model, friction=0.5, facets=8, torque_length=0.05)
        a = np.repeat(w, 6, axis=0)
        b = np.zeros((len(a), 6))
        b[:, :3] = -np.tile(AXES, (len(w), 1))
        _, rnorm = nnls_batch(a, b)
        ref = np.array([scipy_nnls(ai, bi)[1] for ai, bi in zip(a, b)])
        assert np.abs(rnorm - ref).max() < 1e-12


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_positive_spanning_is_full_rank_and_the_cone_whatever_is_tested_first(native, monkeypatch):
    """closure._positively_span runs the cone test (NNLS) on every row and the rank only where it
    passes: the same answer as the rank first, on force-closure and non-closure grasps of 2 and 3
    contacts (point: 2 are never rank 6) and on stacks mixing them."""
    from quickgrasp import closure

    if not native:
        monkeypatch.setattr(nnls_module, "NATIVE", None)

    def rank_first(w: np.ndarray) -> np.ndarray:
        scale = np.maximum(1.0, np.abs(w).max(axis=(1, 2)))
        full = np.linalg.matrix_rank(w, tol=1e-9 * scale) == 6
        out = np.zeros(len(w), dtype=bool)
        if full.any():
            _, rnorm = nnls_batch(w[full], -w[full].sum(axis=2))
            out[full] = rnorm <= 1e-9 * scale[full] * np.sqrt(w.shape[2])
        return out

    rng = np.random.default_rng(11)
    for k, model in [(2, "point"), (3, "point"), (2, "soft"), (3, "soft")]:
        p = rng.normal(size=(80, k, 3)) * 0.03
        n = -p / np.linalg.norm(p, axis=-1, keepdims=True)  # roughly toward the centre: many closures
        n[::2] = rng.normal(size=n[::2].shape)  # and random ones: many not
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        w = primitive_wrenches(p, n, com=np.zeros(3), model=model, friction=0.5, facets=8, torque_length=0.05)
        got = closure._positively_span(w)
        np.testing.assert_array_equal(got, rank_first(w))
        if (k, model) == (2, "point"):
            assert not got.any()
        else:
            assert got.any() and not got.all()


def test_first_of_each_pair_is_numpys_unique_rows():
    """candidates._first_of_each: the ascending first positions of each distinct (i, j) row, as
    np.unique(axis=0, return_index=True) sorted, on pairs with repeats, swaps and one row."""
    from quickgrasp.candidates import _first_of_each

    rng = np.random.default_rng(12)
    for n, rows in [(5, 40), (2000, 300), (2000, 1)]:
        pairs = rng.integers(0, n, size=(rows, 2))
        pairs = np.concatenate([pairs, pairs[::3], pairs[:, ::-1][::4]])
        expected = np.sort(np.unique(pairs, axis=0, return_index=True)[1])
        np.testing.assert_array_equal(_first_of_each(pairs, n), expected)


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "numpy"])
def test_voxel_morphology_is_scipy_ndimage(native, monkeypatch):
    """Dilation and hole filling (compiled: a flood fill from the border; NumPy: run sweeps) are
    scipy.ndimage's, on random masks of 1 to 13 cells a side and on a closed and a pierced shell."""
    from quickgrasp import voxel

    if not native:
        monkeypatch.setattr(voxel, "NATIVE", None)
    rng = np.random.default_rng(7)
    for _ in range(200):
        mask = rng.random(tuple(rng.integers(1, 14, 3))) < rng.uniform(0.1, 0.7)
        assert np.array_equal(dilate(mask), ndimage.binary_dilation(mask))
        assert np.array_equal(fill_holes(mask), ndimage.binary_fill_holes(mask))
    x, y, z = np.indices((40, 40, 40)) - 20
    shell = (np.sqrt(x * x + y * y + z * z) > 14) & (np.sqrt(x * x + y * y + z * z) < 16)
    assert fill_holes(shell).sum() > shell.sum()  # the inside is filled
    assert np.array_equal(fill_holes(shell), ndimage.binary_fill_holes(shell))
    shell[20, 20, 30:] = False  # a tunnel through the shell: nothing to fill
    assert np.array_equal(fill_holes(shell), ndimage.binary_fill_holes(shell))


def test_planning_imports_no_scipy():
    """`quickgrasp plan` loads NumPy and the planner only: SciPy's import alone (0.3 s) would
    take longer than the planning."""
    code = (
        "import sys, numpy as np, quickgrasp as qg\n"
        "from quickgrasp import shapes\n"
        "pts = shapes.box((0.06, 0.04, 0.1), n=4000, rng=np.random.default_rng(0)).points\n"
        "plan = qg.plan(pts, com=np.zeros(3))\n"
        "assert plan.ok, plan.reason\n"
        "print(sorted({m.split('.')[0] for m in sys.modules if m.startswith(('scipy', 'open3d', 'matplotlib'))}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_compiled_spanning_forest_is_the_numpy_one(monkeypatch):
    """Kruskal with a signed union-find (C) and Boruvka (NumPy) give the same forest, the same
    components and the same sign between any two nodes, ties in the weights included."""
    from quickgrasp import graph

    rng = np.random.default_rng(8)
    for _ in range(100):
        n = int(rng.integers(2, 400))
        e = int(rng.integers(1, 5 * n))
        u, v = rng.integers(0, n, e), rng.integers(0, n, e)
        w = np.round(rng.random(e), 2) + 0.01  # many equal weights
        sign = rng.choice([-1, 1], e)
        root_c, parity_c, tree_c = graph.spanning_signs(n, u, v, w, sign)
        with monkeypatch.context() as m:
            m.setattr(graph, "NATIVE", None)
            root_n, parity_n, tree_n = graph.spanning_signs(n, u, v, w, sign)
        assert np.array_equal(tree_c, tree_n)
        for r in np.unique(root_n):
            members = np.flatnonzero(root_n == r)
            assert len(np.unique(root_c[members])) == 1
            assert np.array_equal(parity_c[members] * parity_c[members[0]], parity_n[members] * parity_n[members[0]])


def _symmetric(rng: np.random.Generator, count: int) -> np.ndarray:
    """Random symmetric 3x3 matrices: general, nearly planar covariances (one eigenvalue 1e-8 of
    the others), exactly repeated eigenvalues and diagonal ones."""
    q, _ = np.linalg.qr(rng.normal(size=(count, 3, 3)))
    ev = rng.random((count, 3))
    ev[count // 4 : count // 2, 0] *= 1e-8
    ev[count // 2 : 3 * count // 4, 1] = ev[count // 2 : 3 * count // 4, 2]
    a = q @ (ev[:, :, None] * np.swapaxes(q, 1, 2))
    a[3 * count // 4 :] = ev[3 * count // 4 :, :, None] * np.eye(3)
    return 0.5 * (a + np.swapaxes(a, 1, 2))


def test_least_axis_is_the_least_eigenvector():
    """Jacobi's least axis: a unit vector v with A v = l_min v to round-off, l_min being LAPACK's
    least eigenvalue (also where two eigenvalues are equal or one is 1e-8 of the others)."""
    from quickgrasp.sym3 import least_axis

    for a in _symmetric(np.random.default_rng(11), 400):
        v = np.array(least_axis(a[0, 0], a[0, 1], a[0, 2], a[1, 1], a[1, 2], a[2, 2]))
        least = np.linalg.eigvalsh(a)[0]
        assert abs(np.linalg.norm(v) - 1.0) < 1e-14
        assert np.linalg.norm(a @ v - least * v) < 1e-14 * max(1.0, np.abs(a).max())


def test_local_pca_compiled_and_numpy_give_the_same_bits_and_lapacks_answer():
    """Normals and curvature of every neighbourhood: the compiled and NumPy paths agree bit for bit,
    and with LAPACK's eigh to round-off (normal within 1e-7 rad, curvature to 1e-12), on a box's
    faces, edges and corners, a noisy ball and random neighbourhoods."""
    from quickgrasp import shapes
    from quickgrasp.native import NATIVE
    from quickgrasp.sym3 import local_pca

    rng = np.random.default_rng(12)
    clouds = [
        shapes.box((0.05, 0.08, 0.12), n=3000, rng=rng).points,
        shapes.sphere(0.04, n=3000, noise=0.001, rng=rng).points,
        rng.random((500, 3)),
    ]
    for pts in clouds:
        _, nbrs = cKDTree(pts).query(pts, k=16)
        nbrs = np.ascontiguousarray(nbrs, dtype=np.int64)
        normals, curvature = local_pca(pts, nbrs, 16)
        c_normals, c_curvature = np.empty((len(pts), 3)), np.empty(len(pts))
        NATIVE.local_pca(pts, nbrs, 16, c_normals, c_curvature)
        assert np.array_equal(normals, c_normals) and np.array_equal(curvature, c_curvature)
        nb = pts[nbrs]
        centred = nb - nb.mean(axis=1, keepdims=True)
        evals, evecs = np.linalg.eigh(np.swapaxes(centred, 1, 2) @ centred / 16)
        evals = np.maximum(evals, 0.0)
        clear = evals[:, 1] > 1e-3 * evals[:, 2]  # the least axis is well defined
        cos = np.abs(np.sum(normals * evecs[:, :, 0], axis=1))
        assert np.all(np.sqrt(np.maximum(0.0, 2.0 * (1.0 - cos[clear]))) < 1e-7)
        assert np.allclose(curvature, evals[:, 0] / evals.sum(axis=1), rtol=0, atol=1e-12)


def test_local_pca_of_some_rows_is_those_rows_of_every_points_own():
    """A neighbour table of a few rows (indices into all the points) gives those rows' normals
    and curvature, bit for bit, on both paths."""
    from quickgrasp.native import NATIVE
    from quickgrasp.sym3 import local_pca

    rng = np.random.default_rng(13)
    pts = rng.random((800, 3))
    _, nbrs = cKDTree(pts).query(pts, k=10)
    nbrs = np.ascontiguousarray(nbrs, dtype=np.int64)
    rows = rng.choice(len(pts), 57, replace=False)
    full = local_pca(pts, nbrs, 10)
    some = local_pca(pts, nbrs[rows], 10)
    c_normals, c_curvature = np.empty((len(rows), 3)), np.empty(len(rows))
    NATIVE.local_pca(pts, np.ascontiguousarray(nbrs[rows]), 10, c_normals, c_curvature)
    for normals, curvature in (some, (c_normals, c_curvature)):
        assert np.array_equal(normals, full[0][rows]) and np.array_equal(curvature, full[1][rows])


@pytest.mark.parametrize("lattice", [False, True], ids=["random", "lattice"])
def test_knn_in_runs_is_the_brute_force_answer_within_the_groups(lattice, monkeypatch):
    """The k nearest among a query's groups: the brute-force answer over exactly those points
    ((distance, point number) order, so lattice ties too), the same bits compiled and in NumPy,
    with short groups (fewer than k found) and empty slots (-1)."""
    rng = np.random.default_rng(14)
    n, groups_n = 600, 40
    pts = rng.random((n, 3))
    if lattice:
        pts = np.round(pts * 6) / 6
    owner = rng.integers(0, groups_n, n)
    kept = np.flatnonzero(rng.random(n) > 0.1)  # some points in no group
    members = kept[np.argsort(owner[kept], kind="stable")]
    starts = np.r_[0, np.cumsum(np.bincount(owner[kept], minlength=groups_n))]
    groups = np.stack([rng.choice(np.arange(-1, groups_n), 4, replace=False) for _ in range(90)])
    queries = rng.random((90, 3))
    index, count = spatial.knn_in_runs(pts, members, starts, groups, queries, 12)
    monkeypatch.setattr(spatial, "NATIVE", None)
    twin = spatial.knn_in_runs(pts, members, starts, groups, queries, 12)
    assert np.array_equal(index, twin[0]) and np.array_equal(count, twin[1])
    for q in range(len(queries)):
        pool = np.concatenate([members[starts[g] : starts[g + 1]] for g in groups[q] if g >= 0] + [np.zeros(0, int)])
        d2 = np.zeros(len(pool))
        for axis in range(3):
            d2 += (pts[pool, axis] - queries[q, axis]) ** 2
        want = pool[np.lexsort((pool, d2))][:12]
        assert count[q] == len(want)
        assert np.array_equal(index[q, : len(want)], want) and np.all(index[q, len(want) :] == n)


def test_region_growing_compiled_and_python_give_the_same_regions(monkeypatch):
    """The growing loop in C and its plain-Python twin: the same patches, bit for bit, on clean,
    noisy and partial clouds."""
    from quickgrasp import segment, shapes
    from quickgrasp.cloud import prepare_cloud

    rng = np.random.default_rng(13)
    clouds = [
        prepare_cloud(shapes.box((0.05, 0.08, 0.12), n=6000, rng=rng).points),
        prepare_cloud(shapes.box((0.05, 0.08, 0.12), n=6000, noise=0.0015, rng=rng).points),
        prepare_cloud(shapes.cylinder(0.035, 0.2, n=6000, rng=rng).points),
        prepare_cloud(shapes.sphere(0.04, n=4000, noise=0.0005, rng=rng).points),
    ]
    for cloud in clouds:
        compiled = segment.soft_region_growing(cloud)
        with monkeypatch.context() as m:
            m.setattr(segment, "NATIVE", None)
            twin = segment.soft_region_growing(cloud)
        assert len(compiled) >= 1
        assert np.array_equal(compiled.labels, twin.labels)
        assert np.array_equal(compiled.normals, twin.normals) and np.array_equal(compiled.residuals, twin.residuals)


def _blocked(pts, starts, lo, hi, rot, shift, tol) -> bool:
    """A point of box b's slab inside box b, its (y, z) faces moved inward by ``tol``."""
    for b in range(len(lo)):
        p = pts[starts[b] : starts[b + 1]]
        y, z = p @ rot[:, 1], p @ rot[:, 2] + shift
        if np.any((y > lo[b, 1] + tol) & (y < hi[b, 1] - tol) & (z > lo[b, 2] + tol) & (z < hi[b, 2] - tol)):
            return True
    return False


def test_first_free_compiled_and_numpy_give_the_same_approach(monkeypatch):
    """The gripper's collision test (quickgrasp.pose._first_free): the compiled loop and its NumPy twin
    pick the same approach on random slabs, boxes, rotations and back-offs, points on box faces
    included (strictly inside only), and both agree with a direct test of every point."""
    from quickgrasp import pose

    rng = np.random.default_rng(9)
    picks = []
    for _ in range(200):
        nb, ns = int(rng.integers(1, 6)), int(rng.integers(1, 17))
        counts = rng.integers(0, 40, nb)
        starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        pts = rng.uniform(-0.06, 0.06, (int(starts[-1]), 3))
        lo = rng.uniform(-0.05, 0.0, (nb, 3))
        hi = lo + rng.uniform(0.005, 0.05, (nb, 3))
        frames = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(ns)])
        shifts = np.where(rng.random(ns) < 0.5, 0.0, rng.uniform(0.0, 0.01, ns))
        if len(pts):  # a point exactly on a face of its box, seen from approach 0
            y = pts[0] @ frames[0][:, 1]
            lo[np.searchsorted(starts, 0, side="right") - 1, 1] = y
        feasible = np.flatnonzero(rng.random(ns) < 0.7).astype(np.int64)
        compiled = pose._first_free(pts, starts, lo, hi, frames, shifts, feasible)
        with monkeypatch.context() as m:
            m.setattr(pose, "NATIVE", None)
            twin = pose._first_free(pts, starts, lo, hi, frames, shifts, feasible)
        assert compiled == twin

        before = feasible if compiled < 0 else feasible[: int(np.flatnonzero(feasible == compiled)[0])]
        assert all(_blocked(pts, starts, lo, hi, frames[s], shifts[s], -1e-12) for s in before)
        assert compiled < 0 or not _blocked(pts, starts, lo, hi, frames[compiled], shifts[compiled], 1e-12)
        picks.append(compiled)
    assert -1 in picks and any(p >= 0 for p in picks)


@pytest.mark.parametrize("n", [1, 7, 511, 512, 30000])
def test_column_reductions_are_the_axis_forms(n):
    """quickgrasp.columns gives the bits of NumPy's axis reductions, below and above the length
    where it switches between them, for floats with NaN and infinite rows and for integers; its
    row dot products those of the axis-1 sum and of np.linalg.norm, its cross product np.cross's
    (broadcast too)."""
    from quickgrasp.columns import bounds, cross, finite_rows, row_dot

    rng = np.random.default_rng(n)
    a = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-3, 4, (n, 1))
    if n > 2:
        a[rng.integers(n, size=max(1, n // 10))] = np.nan
        a[0, 1], a[1, 2] = np.inf, -np.inf
    finite = a[np.isfinite(a).all(axis=1)]
    np.testing.assert_array_equal(finite_rows(a), np.isfinite(a).all(axis=1))
    if len(finite):
        lo, hi = bounds(finite)
        np.testing.assert_array_equal(lo, finite.min(axis=0))
        np.testing.assert_array_equal(hi, finite.max(axis=0))
    b = rng.normal(size=(n, 3))
    np.testing.assert_array_equal(row_dot(a, b), np.sum(a * b, axis=1))
    np.testing.assert_array_equal(row_dot(a, b[0]), np.sum(a * b[0], axis=1))
    np.testing.assert_array_equal(np.sqrt(row_dot(b, b)), np.linalg.norm(b, axis=1))
    np.testing.assert_array_equal(cross(a, b), np.cross(a, b))
    np.testing.assert_array_equal(cross(b[:, None, :], b[None, :4, :]), np.cross(b[:, None, :], b[None, :4, :]))
    cells = rng.integers(-(10**9), 10**9, (n, 3))
    np.testing.assert_array_equal(bounds(cells)[0], cells.min(axis=0))
    assert bounds(cells)[1].dtype == cells.dtype
    np.testing.assert_array_equal(bounds(cells)[1], cells.max(axis=0))


def test_slab_members_compiled_and_numpy_give_the_same_points(monkeypatch):
    """The pose search's candidate points per box (quickgrasp.pose._slab_members): compiled and
    NumPy give the same points, box after box, to the bit, with and without an index; and every
    point a box holds at some approach about the closing axis is among its members."""
    from quickgrasp import pose

    rng = np.random.default_rng(11)
    for t in range(100):
        pts = rng.uniform(-0.08, 0.08, (int(rng.integers(1, 800)), 3))
        index = None if t % 2 else np.sort(rng.choice(len(pts), int(rng.integers(0, len(pts) + 1)), replace=False))
        origin = rng.uniform(-0.01, 0.01, 3)
        x = rng.normal(size=3)
        x /= np.linalg.norm(x)
        nb = int(rng.integers(1, 6))
        lo = rng.uniform(-0.06, 0.0, (nb, 3))
        hi = lo + rng.uniform(0.005, 0.06, (nb, 3))
        back = float(rng.uniform(0.0, 0.01))
        members, starts = pose._slab_members(pts, index, origin, x, lo, hi, back)
        with monkeypatch.context() as m:
            m.setattr(pose, "NATIVE", None)
            twin, twin_starts = pose._slab_members(pts, index, origin, x, lo, hi, back)
        assert np.array_equal(starts, twin_starts) and np.array_equal(members, twin)
        assert members.dtype == np.float64 and members.flags.c_contiguous
        # Turn every point about x (a frame whose first column is x) and back off along z: any
        # point strictly inside box b at some angle and back-off must be a member of box b.
        local = (pts if index is None else pts[index]) - origin
        y0 = np.cross(x, [1.0, 0.0, 0.0] if abs(x[0]) < 0.9 else [0.0, 1.0, 0.0])
        y0 /= np.linalg.norm(y0)
        z0 = np.cross(x, y0)
        for b in range(nb):
            mine = {tuple(p) for p in members[starts[b] : starts[b + 1]]}
            for angle in np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False):
                y_ax = np.cos(angle) * y0 + np.sin(angle) * z0
                z_ax = np.cross(x, y_ax)
                for shift in (0.0, back):
                    q = np.stack([local @ x, local @ y_ax, local @ z_ax + shift], axis=1)
                    inside = np.all((q > lo[b] + 1e-12) & (q < hi[b] - 1e-12), axis=1)
                    assert all(tuple(p) in mine for p in local[inside])


def test_face_weights_compiled_and_numpy_give_the_same_bits(monkeypatch):
    """The predicted loss's Gaussian sums (quickgrasp.planner._face_weights), compiled and NumPy:
    the same bits, and equal to a direct sum over each query's neighbours."""
    from quickgrasp import planner
    from quickgrasp.cloud import prepare_cloud

    rng = np.random.default_rng(12)
    u = rng.normal(size=(4000, 3))
    cloud = prepare_cloud(0.04 * u / np.linalg.norm(u, axis=1, keepdims=True))
    queries = np.ascontiguousarray(cloud.points[rng.choice(len(cloud), 50)] + rng.normal(0, 0.002, (50, 3)))
    d = rng.normal(size=(50, 3))
    directions = np.ascontiguousarray(d / np.linalg.norm(d, axis=1, keepdims=True))
    sizes, members = cloud.tree.query_ball_flat(queries, 0.02)
    limits, sigma2 = np.array([0.01**2, 0.02**2]), np.array([0.004**2, 0.008**2])
    bad, total = planner._face_weights(cloud, queries, sizes, members, directions, 0.89, limits, sigma2)
    with monkeypatch.context() as m:
        m.setattr(planner, "NATIVE", None)
        twin_bad, twin_total = planner._face_weights(cloud, queries, sizes, members, directions, 0.89, limits, sigma2)
    assert np.array_equal(bad, twin_bad) and np.array_equal(total, twin_total)
    at = np.r_[0, np.cumsum(sizes)]
    for q in range(len(queries)):
        near = members[at[q] : at[q + 1]]
        d2 = np.sum((cloud.points[near] - queries[q]) ** 2, axis=1)
        out = -cloud.normals[near] @ directions[q] < 0.89
        for s in range(2):
            w = np.where(d2 <= limits[s], np.exp(-0.5 * d2 / sigma2[s]), 0.0)
            assert total[s, q] == pytest.approx(w.sum(), rel=1e-12, abs=1e-300)
            assert bad[s, q] == pytest.approx((w * out).sum(), rel=1e-12, abs=1e-300)
    assert (bad > 0).any() and (bad < total).any()


def test_compiled_kernels_refuse_inconsistent_arguments():
    """The new kernels check what they are given before they index with it: a clear ValueError for
    inconsistent sizes, counts or cell numbers that overflow, and non-finite boxes."""
    from quickgrasp import _native

    pts = np.zeros((4, 3))
    with pytest.raises(ValueError, match="point number out of range"):
        _native.slab_members(
            pts,
            np.array([0, 9]),
            True,
            np.zeros(3),
            np.array([1.0, 0, 0]),
            np.zeros((1, 3)),
            np.ones((1, 3)),
            0.0,
            1e-9,
            np.empty((2, 3)),
            np.empty(2, np.int64),
        )
    with pytest.raises(ValueError, match="add up"):
        _native.face_weights(
            pts,
            pts.copy(),
            np.zeros((1, 3)),
            np.array([3]),
            np.array([0, 1]),
            np.zeros((1, 3)),
            0.5,
            np.ones(1),
            np.ones(1),
            np.empty((1, 1)),
            np.empty((1, 1)),
        )
    with pytest.raises(ValueError, match="add up"):  # counts whose sum wraps around int64
        _native.face_weights(
            pts,
            pts.copy(),
            np.zeros((4, 3)),
            np.full(4, 2**62),
            np.zeros(0, np.int64),
            np.zeros((4, 3)),
            0.5,
            np.ones(1),
            np.ones(1),
            np.empty((1, 4)),
            np.empty((1, 4)),
        )
    with pytest.raises(ValueError, match="wrong size"):
        _native.outside_of(np.zeros(5, np.uint8), np.empty(8, np.uint8), 2, 2, 2)
    with pytest.raises(ValueError, match="too many cells"):  # a cell count that overflows
        _native.outside_of(np.zeros(1, np.uint8), np.empty(1, np.uint8), 2**32, 2**32, 1)
    with pytest.raises(ValueError, match="finite"):
        _native.slab_members(
            pts,
            np.zeros(0, np.int64),
            False,
            np.zeros(3),
            np.array([1.0, 0, 0]),
            np.full((1, 3), np.nan),
            np.ones((1, 3)),
            0.0,
            1e-9,
            np.empty((4, 3)),
            np.empty(2, np.int64),
        )


def _under_default_and_sse3_kernels(script: str) -> list:
    """``script``'s JSON output run with OpenBLAS's default kernel, then with its SSE3 one
    (``OPENBLAS_CORETYPE=Prescott``), each in a fresh interpreter."""
    import json
    import os

    runs = []
    for kernel in (None, "Prescott"):
        env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
        if kernel is not None:
            env["OPENBLAS_CORETYPE"] = kernel
        out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, env=env)
        runs.append(json.loads(out.stdout))
    return runs


#: Plans of five YCB meshes (30 000 points, seed 0), both grippers, floating and on a table: the
#: grasps' contacts and scores as JSON on stdout.
_BLAS_PLANS = """
import json, sys
import numpy as np
import quickgrasp as qg
from quickgrasp.mesh import load_mesh, sample_surface, ycb_mesh_path
out = []
for obj in ("035_power_drill", "011_banana", "048_hammer", "037_scissors", "003_cracker_box"):
    pts = sample_surface(load_mesh(ycb_mesh_path(obj)), 30000, np.random.default_rng(0))[0]
    for gripper in ("2f85", "3f-pinch"):
        for support in ("none", "auto"):
            plan = qg.plan(pts, gripper=gripper, config=qg.PlannerConfig(support_plane=support))
            out.append([plan.grasps.contacts.tolist(), plan.grasps.scores.tolist()])
json.dump(out, sys.stdout)
"""


@pytest.mark.ycb
def test_another_blas_kernel_picks_the_same_grasps():
    """NumPy's matrix products go through OpenBLAS, whose kernel for another CPU type rounds in
    other last bits: with OPENBLAS_CORETYPE=Prescott (SSE3) against the default kernel the same
    grasps come back in the same order, contacts and scores equal to 1e-12 (README, Usage). Skipped
    where the variable changes no bit (a BLAS without kernels to switch)."""

    from quickgrasp.ycb import ycb_objects

    if "035_power_drill" not in ycb_objects():
        pytest.skip("YCB meshes not found (set QUICKGRASP_YCB)")
    runs = _under_default_and_sse3_kernels(_BLAS_PLANS)
    assert len(runs[0]) == len(runs[1]) == 20
    if runs[0] == runs[1]:
        pytest.skip("OPENBLAS_CORETYPE changed no bit: this NumPy's BLAS does not switch kernels")
    for (contacts_a, scores_a), (contacts_b, scores_b) in zip(*runs):
        assert np.shape(contacts_a) == np.shape(contacts_b)
        np.testing.assert_allclose(contacts_b, contacts_a, rtol=0, atol=1e-12)
        np.testing.assert_allclose(scores_b, scores_a, rtol=0, atol=1e-12)


#: The reference surfaces Table I builds for five YCB meshes (its own seeds): each bounding-box
#: diagonal's bits, as ReferenceSurface gives it and as np.linalg.norm would, on stdout.
_BLAS_DIAGONALS = """
import json, sys
import numpy as np
from quickgrasp.evaluation import reference_surface
from quickgrasp.mesh import load_mesh, ycb_mesh_path
from quickgrasp.table1 import Table1Config, _object_seeds
cfg = Table1Config()
out = {}
for obj in ("056_tennis_ball", "002_master_chef_can", "011_banana", "010_potted_meat_can", "012_strawberry"):
    seq = _object_seeds(cfg.seed, obj)[1]
    rng = np.random.Generator(np.random.PCG64(seq))
    s = reference_surface(load_mesh(ycb_mesh_path(obj)), rng=rng, n=cfg.reference_points)
    span = s.points.max(axis=0) - s.points.min(axis=0)
    out[obj] = [s.bbox_diagonal.hex(), float(np.linalg.norm(span)).hex()]
json.dump(out, sys.stdout)
"""


@pytest.mark.ycb
def test_table1_relative_sigma_has_the_same_bits_under_every_blas_kernel():
    """Table I's relative σ scale the reference surface's bounding-box diagonal. Through
    np.linalg.norm (a BLAS dot) OpenBLAS's default and SSE3 kernels put it 1 ulp apart on some of
    these meshes (on this machine: the banana, the master chef can, the potted meat can, the
    strawberry, the tennis ball among the three kernels tried); ReferenceSurface.bbox_diagonal
    gives the same bits under both, and the square root of the summed squares of the span."""
    import math

    from quickgrasp.ycb import ycb_objects

    if "011_banana" not in ycb_objects():
        pytest.skip("YCB meshes not found (set QUICKGRASP_YCB)")
    runs = _under_default_and_sse3_kernels(_BLAS_DIAGONALS)
    assert runs[0].keys() == runs[1].keys() and len(runs[0]) == 5
    for obj in runs[0]:
        ours_a, _ = runs[0][obj]
        ours_b, _ = runs[1][obj]
        assert ours_a == ours_b, obj
        assert 0.05 < float.fromhex(ours_a) < 0.5, obj  # a YCB object's diagonal [m]
    # The norm's bits differ under the two kernels on at least one mesh where this BLAS switches kernels.
    norm_moved = [obj for obj in runs[0] if runs[0][obj][1] != runs[1][obj][1]]
    assert all(math.isclose(float.fromhex(runs[0][o][0]), float.fromhex(runs[0][o][1]), rel_tol=1e-15) for o in runs[0])
    if not norm_moved:
        pytest.skip("OPENBLAS_CORETYPE moved no norm's bit: nothing to compare against (the bits above agree)")
