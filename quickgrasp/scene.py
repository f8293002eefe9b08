"""An object out of a scene cloud: the support plane found and removed, the object's points kept.

A depth camera sees the table as well as the object. :func:`extract_object` finds the table as the
lowest dense layer of points along ``up`` (their heights binned, the lowest bin holding at least half
as many points as the fullest), fits a plane to that layer by least squares, drops the plane and what
lies under it, and keeps one cluster of what stands on it: the largest, or the one nearest a point the
caller picks. Deterministic: no sampling, the same points give the same object in any order.
"""

from __future__ import annotations

from dataclasses import dataclass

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
#: The support plane spans at least this many times the area of what stands on it (seen from above).
PLANE_OVER_FOOTPRINT = 1.5
#: At most this share of the scene lies under the support plane (outliers, a table's edge).
MAX_BELOW_SHARE = 0.02
#: A kept object has at least this many points.
MIN_OBJECT_POINTS = 50
#: The most refits of the plane to the points near it.
MAX_REFITS = 20
#: Points within this many RMS residuals of the plane (and at least ``MIN_MARGIN``) are the plane's.
MARGIN_RMS = 3.0
MIN_MARGIN = 0.002
#: Points closer than this many median point spacings join one cluster.
LINK_SPACINGS = 3.0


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
        clusters: clusters standing on the plane (of at least ``MIN_OBJECT_POINTS`` points).
    """

    index: np.ndarray
    plane_normal: np.ndarray
    plane_offset: float
    plane_rms: float
    plane_points: int
    margin: float
    clusters: int


def _footprint(points: np.ndarray, normal: np.ndarray) -> float:
    """Area [m^2] of the convex hull of ``points`` projected on the plane across ``normal`` (0 when flat)."""
    from scipy.spatial import ConvexHull, QhullError

    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    flat = points @ np.column_stack([e1, np.cross(normal, e1)])
    if len(flat) < 3:
        return 0.0
    try:
        return float(ConvexHull(flat).volume)  # in 2D, the hull's area
    except QhullError:
        return 0.0


def _fit_plane(points: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Least-squares plane through ``points``: unit normal, offset, and each point's signed distance."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = vt[-1]
    offset = float(normal @ centre)
    return normal, offset, points @ normal - offset


def extract_object(
    points: npt.ArrayLike, *, up: npt.ArrayLike = (0.0, 0.0, 1.0), pick: npt.ArrayLike | None = None
) -> SceneObject:
    """Find the support plane of a scene cloud and the object standing on it.

    Args:
        points: (N, 3) scene cloud [m], in a frame where ``up`` points away from the table (a robot's
            base frame: +z).
        up: the table's normal, roughly (within ``MAX_TILT_DEG``).
        pick: a point [m] near the object to keep when several stand on the plane; None: the largest.

    Raises:
        InputError: no dense layer of points faces ``up`` (no table: give the object's cloud without
            ``scene``, or set ``up``), or nothing of ``MIN_OBJECT_POINTS`` points stands on it.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < MIN_OBJECT_POINTS:
        raise InputError(f"a scene cloud needs (N, 3) points, N >= {MIN_OBJECT_POINTS}; got shape {pts.shape}")
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    height = pts @ u
    low = float(height.min())
    counts = np.bincount(np.floor((height - low) / LAYER_BIN).astype(np.int64))
    # The lowest bin nearly as full as the fullest: the table, not an object's large top face.
    layer = int(np.flatnonzero(counts >= 0.5 * counts.max())[0])
    sel = np.abs(height - (low + (layer + 0.5) * LAYER_BIN)) <= 1.5 * LAYER_BIN
    # Refit on the points near the plane until they stay the same: the layer's first guess is a slice at
    # one height (of a level table: all of it; of a leaning one: a strip), its edges may hold an object's.
    for _ in range(MAX_REFITS):
        normal, offset, dist = _fit_plane(pts[sel])
        rms = float(np.sqrt(np.mean(dist**2)))
        grown = np.abs(pts @ normal - offset) <= max(MARGIN_RMS * rms, 0.5 * LAYER_BIN)
        if np.array_equal(grown, sel):
            break
        sel = grown
    if normal @ u < 0:
        normal, offset = -normal, -offset
    tilt = float(np.degrees(np.arccos(np.clip(normal @ u, -1.0, 1.0))))
    margin = max(MARGIN_RMS * rms, MIN_MARGIN)
    above = pts @ normal - offset
    plane_points = int(np.sum(np.abs(above) <= margin))
    if tilt > MAX_TILT_DEG or plane_points < MIN_PLANE_SHARE * len(pts):
        raise InputError(
            f"no support plane in the scene cloud: its densest low layer along up {tuple(u.round(3).tolist())} "
            f"holds {plane_points} of {len(pts)} points and leans {tilt:.0f} deg from up; give the object's own "
            "cloud (without --scene), or set up (--config) to the table's normal in the cloud's frame"
        )
    below = int(np.sum(above < -margin))
    if below > max(MIN_OBJECT_POINTS, MAX_BELOW_SHARE * len(pts)):
        raise InputError(
            f"no support plane in the scene cloud: {below} of its {len(pts)} points lie under its densest low layer "
            f"({plane_points} points, {offset:.3f} m along up: an object's face, not a table); give the object's own "
            "cloud without --scene, or set up (--config) to the table's normal in the cloud's frame"
        )
    rows = np.flatnonzero(above > margin)
    if len(rows) < MIN_OBJECT_POINTS:
        raise InputError(
            f"nothing stands on the support plane: {len(rows)} points lie more than {1e3 * margin:.1f} mm above "
            f"it (an object needs {MIN_OBJECT_POINTS}); is the object in the cloud?"
        )
    kept = pts[rows]
    # The scene's point spacing, on the plane (what stands on it may be sparse noise of the table).
    flat = pts[np.abs(above) <= margin]
    spacing = float(np.median(cKDTree(flat).query(flat, k=2)[0][:, 1]))
    tree = cKDTree(kept)
    pairs = tree.query_pairs(LINK_SPACINGS * max(spacing, 1e-6), output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(kept), len(kept)))
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    # Number the clusters by their first point in the input's order of height, x, y, z: the labels
    # then do not depend on the rows' order.
    first = np.full(len(sizes), len(kept))
    order = np.lexsort((kept[:, 2], kept[:, 1], kept[:, 0], above[rows]))
    np.minimum.at(first, labels[order], np.arange(len(kept)))
    big = np.flatnonzero(sizes >= MIN_OBJECT_POINTS)
    if not len(big):
        raise InputError(
            f"nothing stands on the support plane: {len(rows)} points above it, in clusters of at most "
            f"{int(sizes.max())} points (an object needs {MIN_OBJECT_POINTS})"
        )
    if pick is not None:
        p = np.asarray(pick, dtype=np.float64).reshape(3)
        d = np.linalg.norm(kept - p, axis=1)
        candidates = np.flatnonzero(np.isin(labels, big))
        chosen = int(labels[candidates[np.lexsort((first[labels[candidates]], d[candidates]))[0]]])
    else:
        chosen = int(big[np.lexsort((first[big], -sizes[big]))[0]])
    index = rows[labels == chosen]
    if _footprint(pts[np.abs(above) <= margin], normal) < PLANE_OVER_FOOTPRINT * _footprint(pts[index], normal):
        raise InputError(
            f"no support plane in the scene cloud: its lowest dense layer ({plane_points} points, {offset:.3f} m "
            "along up) is no wider than what stands on it (a floor under the table, or the object's own bottom "
            "face); crop the cloud to the table and the object, or give the object's own cloud without --scene"
        )
    return SceneObject(
        index=index,
        plane_normal=normal,
        plane_offset=offset,
        plane_rms=rms,
        plane_points=plane_points,
        margin=margin,
        clusters=len(big),
    )
