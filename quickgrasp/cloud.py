"""Preprocessing: validate, downsample, clean, and estimate normals and curvature."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from quickgrasp.checks import real_array
from quickgrasp.columns import bounds, finite_rows, row_dot, run_positions
from quickgrasp.config import PlannerConfig
from quickgrasp.errors import ConfigTypeError, InputError
from quickgrasp.graph import spanning_signs
from quickgrasp.native import NATIVE
from quickgrasp.spatial import PointIndex, knn_in_runs
from quickgrasp.sym3 import local_pca
from quickgrasp.voxel import dilate, fill_holes, voxel_downsample  # the one voxel averaging; re-exported

__all__ = ["Cloud", "prepare_cloud", "voxel_downsample", "grid_frame", "voxel_for"]

log = logging.getLogger(__name__)

#: Objects outside this size range [m] are almost surely in the wrong unit or garbage.
MAX_OBJECT_SIZE = 2.0
MIN_OBJECT_SIZE = 0.005


@dataclass(frozen=True)
class Cloud:
    """A cleaned, downsampled object cloud ready for segmentation.

    Attributes:
        points: (N, 3) float64, cloud frame [m].
        normals: (N, 3) float64 unit, outward.
        curvature: (N,) float64 surface variation ``l0 / (l0 + l1 + l2)`` in [0, 1/3].
        confidence: (N,) float64 reconstruction belief in [0, 1] (1 = observed).
        com: (3,) float64 centre of mass [m] (the caller's, else the centroid).
        voxel: voxel edge used for downsampling [m].
        n_input: points given (finite or not).
        tree: nearest-neighbour index over ``points``.
        neighbors: (N, K) int64 nearest-neighbour indices, sorted by distance, self first.
        spacing: median nearest-neighbour distance after downsampling [m] (the voxel on a
            dense cloud; larger on a cloud sparser than the voxel).
        raw_points: (R, 3) the finite input points [m] (not copied), or None.
        raw_owner: (R,) int64 index of the point each input point was averaged into (-1:
            dropped as an outlier), or None.
        raw_order: (R,) int64 the input point numbers sorted by ``raw_owner``, or None.
    """

    points: np.ndarray
    normals: np.ndarray
    curvature: np.ndarray
    confidence: np.ndarray
    com: np.ndarray
    voxel: float
    n_input: int
    tree: PointIndex
    neighbors: np.ndarray
    spacing: float = 0.0
    raw_points: np.ndarray | None = None
    raw_owner: np.ndarray | None = None
    raw_order: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @cached_property
    def input_normal_memo(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Per neighbour count k: the input points' normals (:func:`input_normals`) computed so
        far, (R, 3), and which are, (R,) bool."""
        return {}

    @cached_property
    def raw_runs(self) -> tuple[np.ndarray, np.ndarray]:
        """The input points by the cloud point they were averaged into: (R',) int64 input point
        numbers, cloud point after cloud point (dropped outliers left out), and (N + 1,) int64
        where each cloud point's run starts. Empty without ``raw_owner`` and ``raw_order``."""
        if self.raw_owner is None or self.raw_order is None:
            return np.zeros(0, dtype=np.int64), np.zeros(len(self) + 1, dtype=np.int64)
        order = self.raw_order[self.raw_owner[self.raw_order] >= 0]
        starts = np.zeros(len(self) + 1, dtype=np.int64)
        np.cumsum(np.bincount(self.raw_owner[order], minlength=len(self)), out=starts[1:])
        return order, starts

    @property
    def extent(self) -> np.ndarray:
        """(3,) axis-aligned size [m]."""
        lo, hi = bounds(self.points)
        return hi - lo

    @cached_property
    def radius(self) -> float:
        """Largest distance of a point from the centre of mass [m]."""
        rel = self.points - self.com
        return float(np.sqrt(row_dot(rel, rel).max()))


#: A gap along the normal of at least this much [m], and this many times the typical gap
#: between consecutive samples, separates two layers of a thin wall (noise fills gaps).
LAYER_GAP = 0.0004
LAYER_GAP_RATIO = 10.0


def outer_face(cloud: Cloud, index: np.ndarray, outward: np.ndarray) -> np.ndarray:
    """How far the outer face at each contact lies beyond the contact, along the outward
    normal [m] (0 when the contact is on it).

    A wall thinner than a voxel (a 1 mm cup) is averaged to its middle, or to its inner
    face; a closing pad meets the outer face. The input points averaged into the contact
    and its 8 nearest neighbours, within one voxel of the normal line, are sorted by their
    offset along the normal: when a clear gap (``LAYER_GAP``, and ``LAYER_GAP_RATIO``
    times the median gap, with a fifth of the points or more on each side) splits them
    into two layers, the outer layer's mean offset is
    returned; a single layer (one face, noisy or not) gives 0: its average is the surface.

    Args:
        index: (M,) int64 cloud point indices; outward: (M, 3) unit outward normals.

    Returns:
        (M,) float64 offsets >= 0 [m].
    """
    out = np.zeros(len(index))
    if cloud.raw_points is None or cloud.raw_owner is None or len(index) == 0:
        return out
    near = cloud.neighbors[index, : min(9, cloud.neighbors.shape[1])]  # (M, 9) self first
    # Every (contact, input point of those cloud points) pair at once, contact by contact.
    order, starts = cloud.raw_runs
    count = starts[near + 1] - starts[near]
    rows = order[run_positions(starts[near], count)]
    contact = np.repeat(np.arange(len(index)), count.sum(axis=1))
    rel = cloud.raw_points[rows] - cloud.points[index][contact]
    normal = outward[contact]
    d = row_dot(rel, normal)
    side = rel - d[:, None] * normal
    reach = max(cloud.voxel, cloud.spacing)
    keep = (np.sqrt(row_dot(side, side)) < reach) & (d > -reach)
    d, contact = d[keep], contact[keep]
    by = np.lexsort((d, contact))
    d, contact = d[by], contact[by]
    ends = np.searchsorted(contact, np.arange(len(index) + 1))
    # Every contact's gaps between consecutive offsets at once (gap i lies between d[i] and d[i + 1],
    # the j-th of its contact's n - 1).
    n = np.diff(ends)
    gaps = np.diff(d)
    owner = contact[:-1]
    j = np.arange(len(gaps)) - ends[owner]
    own = (contact[1:] == owner) & (n[owner] >= 4)
    # Layers, not stragglers: both sides of the gap hold at least a fifth of the points, so the
    # cut is the widest of the gaps j = lo - 1 .. n - lo - 1 (the first of equal ones).
    lo = np.maximum(1, n[owner] // 5)
    inner = np.flatnonzero(own & (j >= lo - 1) & (j <= n[owner] - lo - 1))
    if len(inner) == 0:
        return out
    by = inner[np.lexsort((j[inner], -gaps[inner], owner[inner]))]
    first = np.r_[True, owner[by[1:]] != owner[by[:-1]]]
    cut, who = by[first], owner[by[first]]
    # Each such contact's median gap (of all its n - 1), as np.median: the middle one, or the
    # mean of the two middle ones.
    mine = np.flatnonzero(own)
    ranked = mine[np.lexsort((gaps[mine], owner[mine]))]
    start = np.searchsorted(owner[ranked], who)
    count = n[who] - 1
    median = 0.5 * (gaps[ranked[start + (count - 1) // 2]] + gaps[ranked[start + count // 2]])
    layered = (gaps[cut] >= np.maximum(LAYER_GAP, LAYER_GAP_RATIO * median)) & (d[cut + 1] > 0)
    for m, c in zip(who[layered].tolist(), cut[layered].tolist()):
        out[m] = float(d[c + 1 : ends[m + 1]].mean())
    return out


def input_near(cloud: Cloud, centres: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The input points averaged into the cloud points within ``radius`` of each centre.

    Args:
        centres: (M, 3) [m]; radius: [m].

    Returns:
        (M,) int64 counts, the input point numbers (``raw_points`` rows) and their squared
        distances to their centre [m^2], centre after centre, each centre's nearest first, so
        that the input's order does not decide an order of summation.
    """
    if cloud.raw_points is None or len(centres) == 0:
        return np.zeros(len(centres), dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0)
    order, starts = cloud.raw_runs
    sizes, near = cloud.tree.query_ball_flat(centres, radius)
    length = starts[near + 1] - starts[near]
    rows = order[run_positions(starts[near], length)]
    owner = np.repeat(np.repeat(np.arange(len(centres)), sizes), length)
    rel = np.asarray(cloud.raw_points, dtype=np.float64)[rows] - centres[owner]
    d2 = row_dot(rel, rel)
    # Equal distances weigh alike, so their order cannot change a weighted sum.
    by = np.lexsort((d2, owner))
    return np.bincount(owner, minlength=len(centres)).astype(np.int64), rows[by], d2[by]


def input_normals(cloud: Cloud, rows: np.ndarray, k: int) -> np.ndarray:
    """Outward unit normals of input points at the input's own resolution: the least axis of
    each one's ``k`` nearest input points among those averaged into the 9 cloud points nearest
    its own (fewer where the input has fewer there), turned to agree with the normal of the
    cloud point it was averaged into.

    Args:
        rows: (Q,) int64 input point numbers averaged into a cloud point (``raw_owner >= 0``).

    Returns:
        (Q, 3) float64.
    """
    assert cloud.raw_points is not None and cloud.raw_owner is not None
    # Each input point's normal is computed once per cloud, whichever call asks first.
    r = len(cloud.raw_points)
    memo, done = cloud.input_normal_memo.setdefault(k, (np.zeros((r, 3)), np.zeros(r, dtype=bool)))
    todo = np.unique(rows[~done[rows]])
    if len(todo):
        memo[todo] = _input_normals(cloud, todo, k)
        done[todo] = True
    return memo[rows]


def _input_normals(cloud: Cloud, rows: np.ndarray, k: int) -> np.ndarray:
    assert cloud.raw_points is not None and cloud.raw_owner is not None
    order, starts = cloud.raw_runs
    pts = np.asarray(cloud.raw_points, dtype=np.float64)
    owner = cloud.raw_owner[rows]
    groups = cloud.neighbors[owner, : min(9, cloud.neighbors.shape[1])]
    nb, found = knn_in_runs(pts, order, starts, groups, pts[rows], k)
    normals = np.zeros((len(rows), 3))
    for c in np.unique(found).tolist():
        sel = np.flatnonzero(found == c)
        if c >= 3:
            normals[sel] = _pca(pts, nb[sel, :c], c)[0]
        else:  # too few input points to span a plane: the cloud point's normal
            normals[sel] = cloud.normals[owner[sel]]
    flip = row_dot(normals, cloud.normals[owner]) < 0
    normals[flip] *= -1.0
    return normals


def _check_array(name: str, value: npt.ArrayLike | None, n: int, width: int | None) -> np.ndarray | None:
    if value is None:
        return None
    arr = real_array(name, value)
    shape = (n, width) if width else (n,)
    if arr.shape != shape:
        raise InputError(f"{name} must have shape {shape} to match the points, got {arr.shape}")
    return arr


def _vector(name: str, value: npt.ArrayLike) -> np.ndarray:
    """A finite 3-vector [m] (``com``, ``viewpoint``)."""
    arr = real_array(name, value).reshape(-1)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise InputError(f"{name} must be a finite 3-vector in metres, got {value!r}")
    return arr


def _far_points(pts: np.ndarray) -> np.ndarray:
    """(N,) bool: points far outside the bulk of the cloud (stray returns, a 10^6 m outlier).

    Far means more than 10 times the 90th-percentile distance from the median point
    (Chebyshev), and more than the largest object size from it.
    """
    with np.errstate(all="ignore"):
        d = np.max(np.abs(pts - np.median(pts, axis=0)), axis=1)
        bulk = float(np.percentile(d, 90))
    return ~(d <= max(10.0 * bulk, MAX_OBJECT_SIZE))


#: Occupied voxels per (voxel edge)^2 of the box-proxy area (:func:`voxel_for`): a surface
#: crosses more cells than its area covers, and the proxy overestimates the area; calibrated
#: so that 30 000-point samples of the YCB objects keep 1 500 - 2 400 points (the two smallest, the
#: strawberry and the medium clamp, keep 1 000 - 1 450 at the 3 mm floor, ``MIN_VOXEL``).
VOXEL_AREA_FACTOR = 0.7


def _principal(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid (3,), principal variances (3,) largest first and axes (3, 3) as columns,
    each axis signed so that the third moment along it is positive (its largest component
    positive when that moment is ~0), right-handed."""
    n = len(points)
    ones = np.ones(n)
    origin = ones @ points / n  # BLAS sums: a strided mean is slower
    centred = points - origin
    evals, axes = np.linalg.eigh(centred.T @ centred / n)
    evals, axes = np.maximum(evals[::-1], 0.0), axes[:, ::-1].copy()
    proj = centred @ axes
    third = ones @ (proj * proj * proj) / n  # products: float ** is ~30x slower
    skew = third / np.maximum(evals, 1e-30) ** 1.5
    for j in range(3):
        sign = np.sign(skew[j]) if abs(skew[j]) > 1e-3 else np.sign(axes[np.argmax(np.abs(axes[:, j])), j])
        axes[:, j] *= sign if sign != 0 else 1.0
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return origin, evals, axes


def grid_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The voxel grid's frame: origin at the centroid, axes the principal axes, each signed
    so that the third moment along it is positive (largest component positive when it is
    ~0). Moves and turns with the object, so a rigid motion of the input moves the grid
    with it, and it varies continuously under resampling.

    Returns:
        origin (3,), rotation (3, 3) with the axes as columns.
    """
    origin, _, axes = _principal(points)
    return origin, axes


def _voxel_from_variances(variances: np.ndarray, config: PlannerConfig) -> float:
    a, b, c = np.sqrt(12.0 * variances)
    area = 2.0 * (a * b + b * c + c * a)
    return float(max(config.voxel_size, np.sqrt(VOXEL_AREA_FACTOR * area / config.max_points)))


def voxel_for(points: np.ndarray, config: PlannerConfig) -> float:
    """Voxel edge [m]: ``config.voxel_size``, or coarser so that a surface of the object's
    size keeps about ``max_points`` voxels. The size is a box proxy of the surface area from
    the principal spreads (``A = 2 (ab + bc + ca)``, ``a = sqrt(12 var)`` per axis), a
    continuous function of the object's extent that does not depend on the number of
    samples, their order, their frame or their precision.
    """
    return _voxel_from_variances(_principal(points)[1], config)


def _pca(points: np.ndarray, neighbors: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Local PCA over the k nearest neighbours: (n, 3) normals (unoriented) and (n,) curvature
    (:func:`quickgrasp.sym3.local_pca`, compiled when the package was built with a compiler: the same bits).

    Args:
        neighbors: (n, >= k) neighbour indices into ``points`` sorted by distance (a point's own:
            itself first); one row per normal wanted.
    """
    if NATIVE is None:
        return local_pca(points, neighbors, k)
    normals = np.empty((len(neighbors), 3))
    curvature = np.empty(len(neighbors))
    NATIVE.local_pca(
        np.ascontiguousarray(points), np.ascontiguousarray(neighbors, dtype=np.int64), k, normals, curvature
    )
    return normals, curvature


def _orient(
    points: np.ndarray, normals: np.ndarray, neighbors: np.ndarray, k: int, viewpoint: np.ndarray | None, spacing: float
) -> np.ndarray:
    """Orient normals consistently outward.

    With a viewpoint (partial cloud): toward the sensor. Otherwise (complete cloud):
    propagate along a minimum spanning tree of the k-NN graph weighted by
    ``1 - |n_i . n_j|`` (Hoppe et al. 1992), seeded in each connected component at the
    point farthest from the centroid, whose normal must point away from it. Handles
    concave parts (a banana's inner curve, a mug's inside) where "away from the centroid" fails.
    """
    if viewpoint is not None:
        flip = np.sum(normals * (viewpoint - points), axis=1) < 0
        return np.where(flip[:, None], -normals, normals)
    n = len(points)
    idx = neighbors[:, :k]
    k = idx.shape[1]
    rows = np.repeat(np.arange(n), k - 1)
    cols = idx[:, 1:].ravel()
    # n_i . n_j over the k-NN edges, a column at a time (the bits of the row sum, without
    # gathering whole rows)
    col = [np.ascontiguousarray(normals[:, j]) for j in range(3)]
    edge = idx[:, 1:]
    dots = ((col[0][:, None] * col[0][edge] + col[1][:, None] * col[1][edge]) + col[2][:, None] * col[2][edge]).ravel()
    # The tree's root in each connected component; each node's sign relative to it is the
    # product of the edge signs on its tree path (what a walk from the root would do).
    root, parity, _ = spanning_signs(n, rows, cols, 1.0 - np.abs(dots) + 1e-6, np.where(dots < 0, -1, 1))
    out = normals.copy()
    centroid = points.mean(axis=0)
    rel = points - centroid
    dist = row_dot(rel, rel)
    # Seed each component at its point farthest from the centroid (the lowest number among
    # equals), whose normal must point away from it.
    far = np.full(n, -np.inf)
    np.maximum.at(far, root, dist)
    seed = np.full(n, n)
    np.minimum.at(seed, root, np.where(dist == far[root], np.arange(n), n))
    seeds = seed[root]
    root_sign = np.where(np.sum(out[seeds] * (points[seeds] - centroid), axis=1) >= 0, 1.0, -1.0)
    out *= (parity * parity[seeds] * root_sign)[:, None]
    # A complete, closed surface has its normals pointing away from the inside on average.
    if np.mean(row_dot(out, rel)) < 0:
        out = -out
    return _orient_by_occupancy(points, out, spacing, neighbors[:, :k])


def _orient_by_occupancy(
    points: np.ndarray, normals: np.ndarray, spacing: float, neighbors: np.ndarray | None = None
) -> np.ndarray:
    """Correct orientations where a coarse occupancy grid says which side is outside.

    The MST propagation can flip whole regions across sharp, thin features (a can's
    recessed lid behind its rim). Voxelise the surface (cell ~ 2 point spacings, dilated
    once to close gaps), fill the enclosed volume, and look a few cells along +n and -n:
    where exactly one side is outside, that side is where the normal points. Where both
    sides are outside (a part thinner than the grid) the propagated normal stays.
    """
    lo, hi = bounds(points)
    cell = max(2.0 * spacing, float(np.max(hi - lo)) / 120.0)
    pad = 3
    shape = np.ceil((hi - lo) / cell).astype(int) + 1 + 2 * pad
    idx = np.floor((points - lo) / cell).astype(int) + pad
    occupied = np.zeros(shape, dtype=bool)
    occupied[tuple(idx.T)] = True
    occupied = dilate(occupied)
    solid = fill_holes(occupied)
    outside = ~solid
    step = 2.5 * cell

    def is_outside(q: np.ndarray) -> np.ndarray:
        j = np.floor((q - lo) / cell).astype(int) + pad
        j = np.clip(j, 0, shape - 1)
        return outside[tuple(j.T)]

    plus = is_outside(points + step * normals)
    minus = is_outside(points - step * normals)
    flip = minus & ~plus
    out = normals.copy()
    out[flip] = -out[flip]
    if neighbors is not None:
        # Both sides outside: a part thinner than the grid (a blade, a clamp jaw). Its
        # k-NN reach the opposite face, which lies behind the surface: point away from
        # the neighbours' centroid where that offset is clear (a single flat face gives ~0).
        thin = np.flatnonzero(plus & minus)
        if len(thin):
            offset = np.einsum("ij,ij->i", points[neighbors[thin]].mean(axis=1) - points[thin], out[thin])
            clear = np.abs(offset) > 0.25 * spacing
            sel = thin[clear & (offset > 0)]
            out[sel] = -out[sel]
    return out


def prepare_cloud(
    points: npt.ArrayLike,
    *,
    normals: npt.ArrayLike | None = None,
    confidence: npt.ArrayLike | None = None,
    com: npt.ArrayLike | None = None,
    viewpoint: npt.ArrayLike | None = None,
    config: PlannerConfig = PlannerConfig(),
) -> Cloud:
    """Validate and preprocess an object cloud (README, Method step 1, "Preprocess").

    Args:
        points: (N, 3) object points [m] (a completed cloud, or a partial one with ``viewpoint``).
        normals: optional (N, 3) outward normals; re-estimated when None.
        confidence: optional (N,) belief in [0, 1] per point.
        com: optional (3,) centre of mass; the centroid of the cleaned cloud otherwise.
        viewpoint: optional (3,) sensor position: normals are oriented toward it.
        config: planner parameters.

    Raises:
        InputError: empty, non-finite-only, too few points, degenerate (a line or a
            plane), or the wrong unit (object larger than 2 m or smaller than 5 mm).
    """
    if not isinstance(config, PlannerConfig):
        raise ConfigTypeError(f"config must be a PlannerConfig, got {type(config).__name__}")
    pts = real_array("points", points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (N, 3), got {pts.shape}")
    n_input = pts.shape[0]
    if n_input == 0:
        raise InputError("the cloud is empty: give at least a few hundred object points")
    nrm = _check_array("normals", normals, n_input, 3)
    conf = _check_array("confidence", confidence, n_input, None)
    com_in = None if com is None else _vector("com", com)
    vp = None if viewpoint is None else _vector("viewpoint", viewpoint)
    finite = finite_rows(pts)
    if not finite.any():
        raise InputError("every point is NaN or infinite: nothing to plan on")
    if nrm is not None:
        good = finite_rows(nrm)
        if not (finite & good).any():
            raise InputError(
                "every normal is NaN or infinite (the points are finite); give finite "
                "normals, or none: they are then estimated"
            )
        finite &= good
        # Unit length per point before voxel averaging (1e308-long normals would overflow).
        with np.errstate(all="ignore"):
            scale = np.max(np.abs(np.where(finite[:, None], nrm, 0.0)), axis=1, keepdims=True)
            nrm = np.where(scale > 0, nrm / np.where(scale > 0, scale, 1.0), 0.0)
            nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    if conf is not None:
        if not np.isfinite(conf[finite]).any():
            raise InputError("every confidence value is NaN or infinite; give values in [0, 1] or none")
        finite &= np.isfinite(conf)
        if conf[finite].size and (conf[finite].min() < 0 or conf[finite].max() > 1):
            raise InputError("confidence values must lie in [0, 1]")
    if not finite.all():
        log.info("dropped %d non-finite points", int((~finite).sum()))
        pts = pts[finite]
        nrm = None if nrm is None else nrm[finite]
        conf = None if conf is None else conf[finite]
    if len(pts) < config.min_points:
        raise InputError(
            f"only {len(pts)} finite points; the planner needs at least {config.min_points} "
            "(give a denser cloud or lower PlannerConfig.min_points)"
        )
    with np.errstate(all="ignore"):
        lo, hi = bounds(pts)
        size = float(np.max(hi - lo))
    if not size <= MAX_OBJECT_SIZE:
        far = _far_points(pts)
        rest = pts[~far]
        rest_size = float(np.max(rest.max(axis=0) - rest.min(axis=0))) if len(rest) else size
        if far.any() and rest_size <= MAX_OBJECT_SIZE:
            with np.errstate(all="ignore"):
                worst = float(np.max(np.abs(pts[far] - np.median(pts, axis=0))))
            raise InputError(
                f"{int(far.sum())} of {len(pts)} points lie far from the rest (up to {worst:.3g} m away; "
                f"the other points span {rest_size:.3g} m): outliers or stray returns. Remove them "
                "(crop to the object, or a statistical outlier filter) and plan again"
            )
        size = rest_size if far.any() else size
        hint = " It looks like millimetres: divide by 1000." if 20 < size < 5000 else ""
        raise InputError(
            f"the object is {size:.4g} units across, larger than {MAX_OBJECT_SIZE} m; points must be in metres.{hint}"
        )
    if size < MIN_OBJECT_SIZE:
        raise InputError(
            f"the object is {size:.3g} m across, smaller than {MIN_OBJECT_SIZE * 1000:.0f} mm; "
            "points must be in metres (is this a scaled or degenerate cloud?)"
        )
    origin, variances, axes = _principal(pts)
    spread = np.sqrt(variances)
    if spread[1] < 1e-4 * spread[0] + 1e-7:
        raise InputError("all points lie on a line: a grasp needs a surface with two sides")
    if spread[2] < 1e-3 * spread[0] + 1e-6:
        raise InputError(
            "all points lie on one plane: a grasp needs two opposite surfaces "
            "(give the complete object cloud, or a partial one with its far side completed)"
        )

    # Downsample on a grid that moves with the object, with a voxel set by the object's
    # size (not by the point count, which jumps with density). A safety net coarsens
    # further only for surfaces far larger than their box proxy (bounds the time).
    frame = (origin, axes)
    voxel = _voxel_from_variances(variances, config)
    for _ in range(8):
        pts_d, nrm_d, conf_d, owner, by_voxel = voxel_downsample(
            pts, voxel, nrm, conf, frame=frame, inverse=True, runs=True
        )
        count = len(pts_d)
        if count <= 3 * config.max_points:
            break
        voxel *= 1.05 * np.sqrt(count / config.max_points)

    # One k-NN query serves outlier removal, normals, orientation and region growing. It
    # fetches a few spare neighbours so that dropping outliers rarely needs a second query.
    k_all = min(max(config.outlier_neighbors + 1, config.normal_neighbors, config.region_neighbors + 1), len(pts_d))
    spare = 4
    tree = PointIndex(pts_d)
    k_query = min(k_all + spare, len(pts_d))
    # About one point per voxel face on a surface: the k-th neighbour lies near voxel * sqrt(k / pi).
    tree.expect_knn_distance(max(k_query, 8), voxel * np.sqrt(max(k_query, 8) / np.pi))
    dist, nbrs = tree.query(pts_d, k=k_query)
    if config.outlier_std > 0 and config.outlier_neighbors > 0 and len(pts_d) > config.outlier_neighbors + 1:
        mean_d = dist[:, 1 : config.outlier_neighbors + 1].mean(axis=1)
        keep = mean_d <= mean_d.mean() + config.outlier_std * mean_d.std()
        if not keep.all():
            log.info("removed %d outliers", int((~keep).sum()))
            pts_d = pts_d[keep]
            owner = np.where(keep, np.cumsum(keep) - 1, -1)[owner]
            nrm_d = None if nrm_d is None else nrm_d[keep]
            conf_d = None if conf_d is None else conf_d[keep]
            tree = PointIndex(pts_d)
            k_all = min(k_all, len(pts_d))
            # Renumber the kept neighbours (order by distance is unchanged); re-query only
            # when some row lost more than its spares.
            new_index = np.cumsum(keep) - 1
            rows_d, rows_n = dist[keep], nbrs[keep]
            valid = keep[rows_n]
            if np.all(valid.sum(axis=1) >= k_all):
                order = np.argsort(~valid, axis=1, kind="stable")[:, :k_all]
                dist = np.take_along_axis(rows_d, order, axis=1)
                nbrs = new_index[np.take_along_axis(rows_n, order, axis=1)]
            else:
                dist, nbrs = tree.query(pts_d, k=k_all)
    dist, nbrs = dist[:, :k_all], nbrs[:, :k_all]
    tree.note_neighbour_distances(dist)  # later k-NN queries need not probe for their grid
    if len(pts_d) < config.min_points:
        raise InputError(
            f"only {len(pts_d)} points remain after downsampling to {voxel * 1000:.1f} mm voxels; "
            f"the planner needs {config.min_points} (give a denser cloud or a smaller voxel_size)"
        )

    spacing = float(np.median(dist[:, 1]))
    k_n = config.normal_neighbors
    est, curvature = _pca(pts_d, nbrs, k_n)
    if nrm_d is not None:
        # Keep the caller's directions (averaged per voxel), oriented as given.
        norm = np.linalg.norm(nrm_d, axis=1, keepdims=True)
        bad = norm[:, 0] < 1e-9
        normals_out = np.where(bad[:, None], est, nrm_d / np.where(bad[:, None], 1.0, norm))
        if bad.any():
            normals_out = _orient(pts_d, normals_out, nbrs, k_n, vp, spacing)
    else:
        normals_out = _orient(pts_d, est, nbrs, k_n, vp, spacing)
    com_out = pts_d.mean(axis=0) if com_in is None else com_in
    lo, hi = bounds(pts_d)
    if np.any(com_out < lo - 0.5 * (hi - lo)) or np.any(com_out > hi + 0.5 * (hi - lo)):
        raise InputError(
            f"com {com_out.round(4).tolist()} lies far outside the object's bounding box "
            f"{lo.round(4).tolist()}..{hi.round(4).tolist()}; give it in the cloud's frame, in metres"
        )
    confidence_out = np.ones(len(pts_d)) if conf_d is None else np.clip(conf_d, 0.0, 1.0)
    return Cloud(
        points=pts_d,
        normals=normals_out,
        curvature=curvature,
        confidence=confidence_out,
        com=com_out,
        voxel=float(voxel),
        n_input=n_input,
        tree=tree,
        neighbors=nbrs,
        spacing=spacing,
        raw_points=pts,
        raw_owner=owner,
        raw_order=by_voxel,
    )
