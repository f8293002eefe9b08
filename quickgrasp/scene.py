"""An object out of a scene cloud: the support plane found and removed, the object's points kept.

A depth camera sees the table as well as the object. :func:`extract_object` finds the table as the
lowest dense layer of points along ``up`` (their heights binned; the lowest bin holding at least half
as many points as the fullest), fits a plane to that layer by least squares, drops the plane and what
lies under it, and keeps one cluster of what stands on it: the largest, or the one nearest a point the
caller picks. Clusters that do not reach down to the plane (a robot's hand above the table) stand on
nothing and are left out. Where the kept cluster holds a support of its own (a floor was taken for the
table, and the table with its legs stands on it; a tray on the table), the search goes on inside it.
Deterministic: no sampling, and the same points in any order give the same object, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from quickgrasp.errors import InputError

__all__ = ["SceneObject", "extract_object", "LAYER_BIN", "MAX_TILT_DEG", "MIN_OBJECT_POINTS"]

#: Height bins of the search for the support plane [m].
LAYER_BIN = 0.002
#: The support plane's normal may lean this far from ``up`` [deg].
MAX_TILT_DEG = 25.0
#: The plane keeps this share of the scene at least: less is not a table the object stands on.
MIN_PLANE_SHARE = 0.05
#: The plane's points are those within this many RMS residuals of it, clipped to [MIN_MARGIN,
#: MAX_MARGIN]: what stands higher is the object's (a flat object 8 mm tall keeps most of itself).
MARGIN_RMS = 2.5
MIN_MARGIN = 0.0015
MAX_MARGIN = 0.004
#: A flat support: the refits' band of points near the plane stays within this [m], and the fitted
#: plane's RMS residual below MAX_PLANE_RMS; a wider one is not a table top.
MAX_BAND = 0.010
MAX_PLANE_RMS = 0.004
#: The most refits of the plane to the points near it.
MAX_REFITS = 20
#: Points under the plane's interior (its occupied cells of this size, all 8 neighbours occupied too)
#: may be at most this share of the scene: more, and the layer is an object's top face, not a table.
BELOW_CELL = 0.02
MAX_BELOW_SHARE = 0.05
#: The support plane spans at least this many times the area of the object on it (seen from above).
PLANE_OVER_FOOTPRINT = 1.5
#: An object stands on the plane when its lowest point is within this of the plane's margin [m].
STANDING_GAP = 0.02
#: A kept object has at least this many points.
MIN_OBJECT_POINTS = 50
#: Points closer than this many spacings of the table's points (their 90th percentile) are one cluster.
LINK_SPACINGS = 3.0
#: ``pick`` must lie within this of the object it picks [m].
PICK_REACH = 0.05
#: Supports searched for inside the kept cluster, at most.
MAX_DEPTH = 3


@dataclass(frozen=True)
class SceneObject:
    """What :func:`extract_object` found.

    Attributes:
        index: (M,) int64 rows of the scene cloud that are the object, ascending.
        plane_normal: (3,) unit normal of the support plane, on ``up``'s side.
        plane_offset: the plane is ``{p : plane_normal . p = plane_offset}`` [m].
        plane_rms: RMS distance of the plane's points from it [m].
        plane_points: scene points on the plane (within ``margin`` of it).
        margin: points up to this height above the plane count as the plane [m].
        clusters: objects standing on the plane (clusters of at least ``MIN_OBJECT_POINTS`` points
            that reach down to it).
    """

    index: np.ndarray
    plane_normal: np.ndarray
    plane_offset: float
    plane_rms: float
    plane_points: int
    margin: float
    clusters: int


class _NothingStands(InputError):
    """No object reaches down to the layer found; ``above``: the rows above it (None: none)."""

    def __init__(self, message: str, above: np.ndarray | None) -> None:
        super().__init__(message)
        self.above = above


def _fit_plane(points: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Least-squares plane through ``points``: unit normal, offset, and each point's signed distance."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = vt[-1]
    if normal[int(np.argmax(np.abs(normal)))] < 0:
        normal = -normal
    offset = float(normal @ centre)
    return normal, offset, points @ normal - offset


def _basis(normal: np.ndarray) -> np.ndarray:
    """(3, 2) two unit axes across ``normal``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(normal, e1)])


def _footprint(points: np.ndarray, normal: np.ndarray) -> float:
    """Area [m^2] of the convex hull of ``points`` projected on the plane across ``normal`` (0 when flat)."""
    from scipy.spatial import ConvexHull, QhullError

    if len(points) < 3:
        return 0.0
    try:
        return float(ConvexHull(points @ _basis(normal)).volume)  # in 2D, the hull's area
    except QhullError:
        return 0.0


def _under_interior(plane_pts: np.ndarray, below: np.ndarray, normal: np.ndarray) -> int:
    """How many of the ``below`` points lie under the plane's interior: cells of ``BELOW_CELL`` the
    plane's points occupy, with all 8 neighbours occupied (a table's front edge and the floor beyond
    it lie under its border or outside it)."""
    if not len(below) or not len(plane_pts):
        return 0
    basis = _basis(normal)
    flat = plane_pts @ basis
    lo = flat.min(axis=0)
    cells = np.floor((flat - lo) / BELOW_CELL).astype(np.int64) + 1
    shape = cells.max(axis=0) + 2
    occupied = np.zeros(shape, dtype=bool)
    occupied[cells[:, 0], cells[:, 1]] = True
    interior = occupied.copy()
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            interior &= np.roll(np.roll(occupied, dx, axis=0), dy, axis=1)
    b = np.floor((below @ basis - lo) / BELOW_CELL).astype(np.int64) + 1
    inside = np.all((b >= 0) & (b < shape), axis=1)
    return int(np.sum(interior[b[inside, 0], b[inside, 1]]))


def extract_object(
    points: npt.ArrayLike, *, up: npt.ArrayLike = (0.0, 0.0, 1.0), pick: npt.ArrayLike | None = None
) -> SceneObject:
    """Find the support plane of a scene cloud and the object standing on it.

    Args:
        points: (N, 3) scene cloud [m], in a frame where ``up`` points away from the table (a robot's
            base frame: +z); non-finite rows are skipped.
        up: the table's normal, roughly (within ``MAX_TILT_DEG``), pointing from the table to the object:
            its sign matters.
        pick: a point [m] near the object to keep when several stand on the plane (within
            ``PICK_REACH`` of it); None: the largest.

    Raises:
        InputError: no flat layer of points faces ``up`` (no table, or ``up`` is not its normal: the
            message gives the normal it found); the layer has many points under it (an object's top)
            or is no wider than what stands on it (the object's own bottom face); nothing of
            ``MIN_OBJECT_POINTS`` points stands on it; nothing lies near ``pick``.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"a scene cloud is (N, 3) points; got shape {pts.shape}")
    u = np.asarray(up, dtype=np.float64).reshape(-1)
    if u.shape != (3,) or not np.all(np.isfinite(u)) or not np.linalg.norm(u) > 0:
        raise InputError(f"up must be a finite, non-zero 3-vector; got {up!r}")
    u = u / np.linalg.norm(u)
    p = None
    if pick is not None:
        p = np.asarray(pick, dtype=np.float64).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(f"pick must be a finite point X Y Z [m]; got {pick!r}")
    rows = np.flatnonzero(np.all(np.isfinite(pts), axis=1))
    if len(rows) < MIN_OBJECT_POINTS:
        raise InputError(f"a scene cloud needs {MIN_OBJECT_POINTS} finite points at least; got {len(rows)}")
    # One fixed order of the points (x, then y, then z): every sum below runs in it, whatever the input's.
    rows = rows[np.lexsort(pts[rows].T[::-1])]
    for depth in range(MAX_DEPTH):
        try:
            found = _extract(pts[rows], u, p)
            break
        except _NothingStands as exc:
            # Nothing reaches down to this layer (a floor under the table, seen without the table's legs):
            # the support is higher up, among the points above it.
            if exc.above is None or len(exc.above) < MIN_OBJECT_POINTS or depth == MAX_DEPTH - 1:
                raise InputError(str(exc)) from None
            rows = rows[exc.above]
    for _ in range(MAX_DEPTH - 1):
        # A support inside the object kept (the table standing on a floor taken for the table, a tray):
        # the search goes on on it. A single object has none: its lowest layer is no wider than it.
        try:
            inner = _extract(pts[rows[found.index]], u, p)
        except InputError:
            break
        found = _remap(inner, found.index)
    found = _remap(found, rows)
    return replace(found, index=np.sort(found.index))


def _remap(found: SceneObject, rows: np.ndarray) -> SceneObject:
    """``found`` with its index into ``rows``'s cloud."""
    return replace(found, index=rows[found.index])


def _extract(pts: np.ndarray, u: np.ndarray, pick: np.ndarray | None) -> SceneObject:
    """:func:`extract_object` on finite points, one support."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    height = pts @ u
    # Bins from a low percentile, not the lowest point: one outlier far below moves no bin edge.
    low, high = np.percentile(height, [0.1, 99.9])
    inside = (height >= low) & (height <= high + LAYER_BIN)
    counts = np.bincount(np.floor((height[inside] - low) / LAYER_BIN).astype(np.int64))
    # The lowest bin nearly as full as the fullest: the table, not an object's large top face.
    layer = int(np.flatnonzero(counts >= 0.5 * counts.max())[0])
    sel = np.abs(height - (low + (layer + 0.5) * LAYER_BIN)) <= 1.5 * LAYER_BIN
    # Refit on the points near the plane until they stay the same: the layer's first guess is a slice at
    # one height (of a level table: all of it; of a leaning one: a strip), its edges may hold an object's.
    for _ in range(MAX_REFITS):
        normal, offset, dist = _fit_plane(pts[sel])
        rms = float(np.sqrt(np.mean(dist**2)))
        band = min(max(3.0 * rms, 0.5 * LAYER_BIN), MAX_BAND)
        grown = np.abs(pts @ normal - offset) <= band
        if np.array_equal(grown, sel):
            break
        sel = grown
    if normal @ u < 0:
        normal, offset = -normal, -offset
    tilt = float(np.degrees(np.arccos(np.clip(normal @ u, -1.0, 1.0))))
    margin = min(max(MARGIN_RMS * rms, MIN_MARGIN), MAX_MARGIN)
    above = pts @ normal - offset
    # The plane's own points: within the margin, or 3 RMS where the noise is wider (clipped margin).
    plane_band = max(margin, 3.0 * rms)
    on_plane = np.abs(above) <= plane_band
    plane_points = int(np.sum(on_plane))
    rows = np.flatnonzero(above > margin)  # what may stand on it
    found_normal = f"[{normal[0]:.3f}, {normal[1]:.3f}, {normal[2]:.3f}]"
    n_below = int(np.sum(above < -3.0 * max(margin, rms)))
    if n_below > max(len(rows), MAX_BELOW_SHARE * len(pts)):
        raise InputError(
            f"no support plane in the scene cloud: most of it ({n_below} of {len(pts)} points) lies under the "
            f"densest low layer along up [{u[0]:.3f}, {u[1]:.3f}, {u[2]:.3f}] ({offset:.3f} m): does up point into "
            f"the table (then set up = [{-normal[0]:.3f}, {-normal[1]:.3f}, {-normal[2]:.3f}] in a --config file), "
            "or is the layer an object's top face (then crop the cloud to the table and the object)?"
        )
    if tilt > MAX_TILT_DEG or plane_points < MIN_PLANE_SHARE * len(pts) or rms > MAX_PLANE_RMS:
        raise InputError(
            f"no support plane in the scene cloud along up [{u[0]:.3f}, {u[1]:.3f}, {u[2]:.3f}]: its densest low "
            f"layer holds {plane_points} of {len(pts)} points, RMS {1e3 * rms:.1f} mm, normal {found_normal} "
            f"({tilt:.0f} deg from up). If that is the table, set up = {found_normal} in a --config file; else "
            "crop the cloud to the table and the object (lengths in metres), or give the object's own cloud "
            "without --scene"
        )
    under = _under_interior(pts[on_plane], pts[above < -plane_band], normal)
    if under > MAX_BELOW_SHARE * len(pts):
        raise InputError(
            f"no support plane in the scene cloud: {under} of its {len(pts)} points lie under its densest low layer "
            f"({plane_points} points, {offset:.3f} m along up: an object's top face, or outliers under a table); "
            "give the object's own cloud without --scene, or crop the cloud to the table and the object"
        )
    if len(rows) < MIN_OBJECT_POINTS:
        raise _NothingStands(
            f"nothing stands on the support plane ({offset:.3f} m along up): {len(rows)} points lie more than "
            f"{1e3 * margin:.1f} mm above it (an object needs {MIN_OBJECT_POINTS}); is the object in the cloud?",
            None,
        )
    kept = pts[rows]
    # The scene's point spacing, on the plane (what stands on it may be sparse noise of the table).
    flat = pts[on_plane]
    spacing = float(np.percentile(cKDTree(flat).query(flat, k=2)[0][:, 1], 90))
    tree = cKDTree(kept)
    pairs = tree.query_pairs(LINK_SPACINGS * max(spacing, 1e-6), output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(kept), len(kept)))
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    # Each cluster's rank by its first point in the order of height, x, y, z: ties between clusters
    # then do not depend on the rows' order.
    first = np.full(len(sizes), len(kept))
    order = np.lexsort((kept[:, 2], kept[:, 1], kept[:, 0], above[rows]))
    np.minimum.at(first, labels[order], np.arange(len(kept)))
    lowest = np.full(len(sizes), np.inf)
    np.minimum.at(lowest, labels, above[rows])
    standing = np.flatnonzero((sizes >= MIN_OBJECT_POINTS) & (lowest <= margin + STANDING_GAP))
    if not len(standing):
        raise _NothingStands(
            f"nothing stands on the support plane ({offset:.3f} m along up): of the {len(rows)} points above it, "
            f"no cluster of {MIN_OBJECT_POINTS} points reaches down to it (the largest has {int(sizes.max())} "
            "points); is the object in the cloud?",
            rows,
        )
    if pick is not None:
        members = np.flatnonzero(np.isin(labels, standing))
        d = np.linalg.norm(kept[members] - pick, axis=1)
        nearest = int(np.lexsort((first[labels[members]], d))[0])
        if d[nearest] > PICK_REACH:
            raise InputError(
                f"no object within {1e3 * PICK_REACH:.0f} mm of --pick: the nearest standing on the table is "
                f"{d[nearest]:.3f} m away (at {np.round(kept[members[nearest]], 3).tolist()}); is the pick in the "
                "cloud's frame?"
            )
        chosen = int(labels[members[nearest]])
    else:
        chosen = int(standing[np.lexsort((first[standing], -sizes[standing]))[0]])
    index = rows[labels == chosen]
    if _footprint(pts[on_plane], normal) < PLANE_OVER_FOOTPRINT * _footprint(pts[index], normal):
        raise InputError(
            f"no support plane in the scene cloud: its lowest dense layer ({plane_points} points, {offset:.3f} m "
            "along up) is no wider than the object on it (the object's own bottom face?); crop the cloud to the "
            "table and the object, or give the object's own cloud without --scene"
        )
    return SceneObject(
        index=index,
        plane_normal=normal,
        plane_offset=offset,
        plane_rms=rms,
        plane_points=plane_points,
        margin=margin,
        clusters=len(standing),
    )
