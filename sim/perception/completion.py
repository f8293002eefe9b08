"""Partial object cloud -> cloud for the planner: oracle, multiview, mirror or none, with per-point confidence."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from quickgrasp.voxel import WORLD_GRID, voxel_downsample
from sim.errors import ConfigError, SimError
from sim.perception.camera import CameraRenderer, Frame, backproject, look_at, object_mask, project
from sim.perception.depth_noise import D455_NOISE, DepthNoise
from sim.perception.superquadric import (
    FreeSpace,
    Superquadric,
    fit_superquadric,
    inside_superquadric,
    principal_horizontal,
    radial_distance,
    sample_superquadric,
    surface_normals,
)
from sim.transforms import transform_points

if TYPE_CHECKING:
    from sim.world.objects import SimObject
    from sim.world.scene import CameraMount, Scene

__all__ = [
    "COMPLETION_METHODS",
    "CompletionConfig",
    "CompletedCloud",
    "complete",
    "oracle_cloud",
    "partial_cloud",
    "mirror_cloud",
    "MIRROR_MODES",
    "multiview_cloud",
    "voxel_merge",
    "superquadric_cloud",
    "CompletionError",
    "completion_error",
]

log = logging.getLogger(__name__)

COMPLETION_METHODS: tuple[str, ...] = ("none", "oracle", "multiview", "mirror", "superquadric")
MIRROR_MODES: tuple[str, ...] = ("axis", "plane")
#: Where a part of a shape one superquadric cannot take may be cut (``superquadric_cloud``): after j
#: twentieths of its points in their order along the cut's direction, j = 2 .. 18.
CUT_TWENTIETHS: tuple[int, ...] = tuple(range(2, 19))
#: A part is cut only where that frees at least this share of the volume of its upright box.
CUT_MIN_GAIN = 0.1


@dataclass(frozen=True)
class CompletionConfig:
    """How to turn the observed object pixels into the planner's cloud.

    Attributes:
        method: "superquadric" (the default, below), "none" (the single-view partial cloud),
            "oracle" (dense samples of the object mesh in its simulated pose: the paper's
            simulation protocol), "multiview" (fusion of
            ``views`` virtual D455 views around the object) or "mirror" (the partial cloud plus
            its symmetric image about the estimated vertical object axis, see ``mirror_cloud``) or
            "superquadric" (the partial cloud plus the hidden side of a superquadric fitted to it
            standing on the table, see ``superquadric_cloud``).
        oracle_points: number of surface samples for "oracle".
        views: number of views for "multiview", the scene camera included (>= 2); the others
            sit on the circle the scene camera describes around the vertical axis through the
            object, evenly spaced in azimuth.
        voxel: edge [m] of the voxel grid that merges the fused "multiview" cloud (mean of the
            points per voxel); 0 keeps every point.
        mirror_confidence: confidence of mirrored points, in [0, 1] (observed points have 1).
        mirror_mode: "axis" (turn the observed half 180 deg about the vertical object axis) or
            "plane" (reflect it through the vertical plane through that axis facing the camera).
        reconstructed_confidence: confidence of the "superquadric" points that were not observed.
        bounded_confidence: confidence of the reconstructed "superquadric" points the frame bounds
            from outside: moved 5 mm out along the shape's normal they would lie where the camera
            saw empty space (a side seen edge-on, next to the silhouette), so the true surface is
            not far beyond them; the others (a far side, the underside) keep
            ``reconstructed_confidence``.
        spacing: mean distance [m] between the reconstructed "superquadric" surface points.
    """

    method: str = "superquadric"
    oracle_points: int = 4096
    views: int = 4
    voxel: float = 0.002
    mirror_confidence: float = 0.5
    mirror_mode: str = "axis"
    reconstructed_confidence: float = 0.5
    bounded_confidence: float = 0.85
    spacing: float = 0.002

    def __post_init__(self) -> None:
        if self.method not in COMPLETION_METHODS:
            raise ConfigError(f"completion method {self.method!r} is unknown; allowed: {', '.join(COMPLETION_METHODS)}")
        if int(self.oracle_points) != self.oracle_points or self.oracle_points < 1:
            raise ConfigError(f"CompletionConfig.oracle_points must be a positive integer, got {self.oracle_points!r}")
        if int(self.views) != self.views or self.views < 2:
            raise ConfigError(f"CompletionConfig.views must be an integer >= 2, got {self.views!r}")
        if not (math.isfinite(self.voxel) and 0 <= self.voxel <= 0.05):
            raise ConfigError(f"CompletionConfig.voxel must be in [0, 0.05] metres, got {self.voxel!r}")
        if not 0 <= self.mirror_confidence <= 1:
            raise ConfigError(f"CompletionConfig.mirror_confidence must be in [0, 1], got {self.mirror_confidence!r}")
        if not 0 <= self.reconstructed_confidence <= 1:
            raise ConfigError(
                f"CompletionConfig.reconstructed_confidence must be in [0, 1], got {self.reconstructed_confidence!r}"
            )
        if not 0 <= self.bounded_confidence <= 1:
            raise ConfigError(f"CompletionConfig.bounded_confidence must be in [0, 1], got {self.bounded_confidence!r}")
        if not (math.isfinite(self.spacing) and 0.0005 <= self.spacing <= 0.02):
            raise ConfigError(f"CompletionConfig.spacing must be in [0.0005, 0.02] metres, got {self.spacing!r}")
        if self.mirror_mode not in MIRROR_MODES:
            raise ConfigError(
                f"CompletionConfig.mirror_mode {self.mirror_mode!r} is unknown; allowed: {', '.join(MIRROR_MODES)}"
            )


@dataclass(frozen=True)
class CompletedCloud:
    """The planner's input cloud.

    Attributes:
        points: (N, 3) float64 world [m].
        confidence: (N,) float64 in [0, 1]; 1 for observed (or oracle) points.
        method: the completion method that made it.
        n_observed: how many points came from the sensor (or the oracle) rather than inference.
    """

    points: np.ndarray
    confidence: np.ndarray
    method: str
    n_observed: int


def oracle_cloud(obj: SimObject, object_pose: npt.ArrayLike, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) world points sampled area-uniformly on ``obj``'s visual mesh at ``object_pose`` ((7,) wxyz)."""
    points, _ = obj.sample_surface(int(n), rng)
    return transform_points(points, object_pose)


@dataclass(frozen=True)
class CompletionError:
    """How near a completed cloud lies to the true surface (``completion_error``).

    Attributes:
        reconstructed_median, reconstructed_p90: median and 90th percentile of the reconstructed points'
            distances to the true surface [m] (None: no reconstructed points).
        coverage: share of the true surface, its underside on the table left out, within ``reach`` of a
            cloud point.
        reach: [m], see above.
    """

    reconstructed_median: float | None
    reconstructed_p90: float | None
    coverage: float
    reach: float


def completion_error(
    cloud: CompletedCloud, surface: npt.ArrayLike, table_z: float, *, reach: float = 0.005
) -> CompletionError:
    """``cloud`` against ``surface``, (M, 3) world points sampled on the true surface (``oracle_cloud``):
    the reconstructed points' distances to it, and how much of it (but for the points within ``reach`` of
    the table, the underside the object stands on) has a cloud point within ``reach``."""
    from scipy.spatial import cKDTree

    true = np.asarray(surface, dtype=np.float64).reshape(-1, 3)
    recon = cloud.points[cloud.n_observed :]
    median = p90 = None
    if len(recon):
        d = cKDTree(true).query(recon)[0]
        median, p90 = float(np.median(d)), float(np.percentile(d, 90))
    sides = true[true[:, 2] > table_z + reach]
    covered = cKDTree(cloud.points).query(sides)[0] <= reach if len(cloud.points) else np.zeros(len(sides), bool)
    return CompletionError(median, p90, float(np.mean(covered)) if len(sides) else 0.0, reach)


def partial_cloud(frame: Frame, geom_ids: npt.ArrayLike) -> np.ndarray:
    """(N, 3) world points of the valid depth pixels segmented as ``geom_ids`` (the object's geoms)."""
    return backproject(frame, object_mask(frame, np.asarray(geom_ids)))


def voxel_merge(
    points: np.ndarray, voxel: float, confidence: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Mean point (and mean confidence) per occupied voxel of edge ``voxel`` [m]; deterministic order."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    conf = np.ones(len(points)) if confidence is None else np.asarray(confidence, dtype=np.float64)
    if voxel <= 0 or len(points) == 0:
        return points, conf
    merged, merged_conf = voxel_downsample(points, voxel, conf, frame=WORLD_GRID)
    return merged, merged_conf


def _mirror(points: np.ndarray, centre: np.ndarray, n: np.ndarray, mode: str) -> np.ndarray:
    """``points`` turned 180 deg about the vertical axis through ``centre`` ("axis"), or reflected
    through the vertical plane through ``centre`` with horizontal normal ``n`` ("plane")."""
    if mode == "axis":
        out = points.copy()
        out[:, :2] = 2.0 * centre[:2] - points[:, :2]
        return out
    return points - 2.0 * ((points - centre) @ n)[:, None] * n


def _free_space_violations(points: np.ndarray, frame: Frame, tol: float) -> int:
    """How many ``points`` lie more than ``tol`` [m] in front of the surface the frame observed."""
    uv, z = project(points, frame.intrinsics, frame.T_world_cam)
    u = np.round(uv[:, 0]).astype(np.int64, copy=False)
    v = np.round(uv[:, 1]).astype(np.int64, copy=False)
    K = frame.intrinsics
    inside = (z > 0) & (u >= 0) & (u < K.width) & (v >= 0) & (v < K.height)
    observed = frame.depth[v[inside], u[inside]]
    return int(np.count_nonzero((observed > 0) & (z[inside] < observed - tol)))


def mirror_cloud(
    points: np.ndarray,
    frame: Frame,
    *,
    confidence: float = 0.5,
    mode: str = "axis",
    step: float = 0.001,
    tol: float = 0.004,
) -> tuple[np.ndarray, np.ndarray]:
    """Symmetry completion of a single-view partial cloud of an object standing on a table.

    The hidden half is the observed half turned 180 deg about the object's vertical axis
    (``mode="axis"``: two-fold symmetry, true for boxes, cylinders, bottles and lying
    ellipsoids at any yaw) or reflected through the vertical plane through that axis facing
    the camera (``mode="plane"``: true for bodies of revolution and for boxes seen face-on).

    The axis: across the view (horizontal m, perpendicular to the viewing direction n) it
    halves the observed extent, since both side silhouettes are seen. Along n it is found by
    free-space carving (after Bohg et al., "Mind the gap", ICRA 2011): candidate positions
    every ``step`` metres are rejected when their mirrored points would lie more than ``tol``
    in front of a surface the camera saw (floating before the object or poking out beside it),
    and the axis is the middle of the accepted positions.

    Args:
        points: (N, 3) observed object points, world [m] (from ``frame``).
        frame: the frame they came from (its depth image is the free-space evidence).
        confidence: confidence of the mirrored points.
        mode: "axis" or "plane".
        step, tol: search step and free-space tolerance [m].

    Returns:
        (points, confidence): (2N, 3) observed then mirrored points, and (2N,) 1 then ``confidence``.
    """
    if mode not in MIRROR_MODES:
        raise SimError(f"mirror mode {mode!r} is unknown; allowed: {', '.join(MIRROR_MODES)}")
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        return p, np.zeros(0)
    view = p.mean(axis=0) - frame.T_world_cam[:3, 3]
    n = np.array([view[0], view[1], 0.0])
    if np.linalg.norm(n) < 1e-6:
        raise SimError(
            "mirror completion needs an oblique view: the camera looks straight down at the "
            "object, so no vertical symmetry axis can be placed; move the camera or use 'multiview'"
        )
    n /= np.linalg.norm(n)
    m = np.array([-n[1], n[0], 0.0])
    along, across = p @ n, p @ m
    c_m = 0.5 * (across.min() + across.max())
    width = across.max() - across.min()
    candidates = np.arange(along.min(), along.max() + width + step, step)
    allowed = max(3, int(0.005 * len(p)))
    violations = np.array(
        [_free_space_violations(_mirror(p, c_n * n + c_m * m, n, mode), frame, tol) for c_n in candidates]
    )
    feasible = candidates[violations <= allowed]
    if len(feasible):
        c_n = float(0.5 * (feasible.min() + feasible.max()))
    else:
        c_n = float(candidates[np.argmin(violations)])
        log.warning(
            "mirror: no axis position is free of contradictions (best %d of %d points); using it anyway",
            violations.min(),
            len(p),
        )
    centre = c_n * n + c_m * m
    log.debug("mirror axis at %s (accepted %d of %d positions)", centre[:2], len(feasible), len(candidates))
    mirrored = _mirror(p, centre, n, mode)
    conf = np.concatenate([np.ones(len(p)), np.full(len(p), float(confidence))])
    return np.vstack([p, mirrored]), conf


def superquadric_cloud(
    points: np.ndarray,
    frame: Frame,
    table_z: float,
    rng: np.random.Generator,
    *,
    mask: np.ndarray | None = None,
    confidence: float = 0.5,
    bounded_confidence: float | None = 0.85,
    bound_step: float = 0.005,
    spacing: float = 0.002,
    seen_radius: float = 0.004,
    tol: float = 0.004,
    pieces: int = 4,
    split_rms: float = 0.006,
    split_gain: float = 0.6,
) -> tuple[np.ndarray, np.ndarray, tuple[Superquadric, ...]]:
    """Shape completion of a single-view partial cloud of an object resting on a table.

    A superquadric standing on the table (``sim.perception.superquadric``) is fitted to the observed
    points; its surface is sampled (``rng``) and the samples that are neither near an observed point
    (within ``seen_radius``) nor contradicted by the frame's free space (more than ``tol`` in front of
    the surface the camera saw at their pixel, or outside the object's silhouette ``mask`` where nothing
    hides them; ``sim.perception.superquadric.FreeSpace``) are the reconstructed hidden side: the far side
    and the underside down to the table, which one view above the table never sees. The same free space
    bounds the fit, so the hidden extent is where the camera saw past the object.

    A shape one superquadric cannot take (curved, or T-shaped: a banana, a hammer, a drill; the fit's rms
    radial distance above ``split_rms``) that lies along the table (the observed points longer across
    their principal horizontal direction than they are high: the pieces stand side by side on the table,
    so a standing bottle, whose neck makes its fit miss, is not cut) is cut into up to ``pieces`` parts,
    each fitted on its own: from the whole, the part whose best straight cut frees the most volume of the
    upright box around it is cut there, while that frees a tenth of the box (``_segments``), so a drill's
    handle, body and battery each become a part; the pieces replace the single fit when the observed
    points' rms distance to their nearest piece is below ``split_gain`` times the single fit's, and the
    samples of a piece that lie inside another are dropped (no faces inside the object). The first pieces
    were ``pieces`` segments of equal point counts across the principal direction: on ``ycb_camera_batch``
    QuickGrasp's lifts on the 15 objects the 2F-85 spans went 107 -> 134 of 150 (2, 3 and 5 such pieces:
    119, 129, 131). Those cut a drill lying on its side across handle and body together, and the part that
    held both came out as one box reaching past the handle into the hidden space (the handle's far face
    missing at the centre of mass): its grasps were taken at the drill's ends and slipped. Cut by volume (and
    with the fit's start for a lying cylinder), the reconstructed points of its ten poses lie nearer the
    true surface (the 90th percentile of their distances 11.8-20.2 -> 6.7-10.3 mm). QuickGrasp then holds
    136 and 140 of 150 trials on the poses of root seeds 2026 and 2027 (127 and 128 before): on the three
    seeds' poses with ycb_camera_batch's, the drill 7 -> 22 of 30, the scissors 15 -> 16, the hammer, the
    banana and the clamp 77 -> 86 of 90. Without the test of the length, the trio's standing bottle (rms
    8 mm, 63 mm across, 205 mm high) was cut too, and 2 of its 20 QuickGrasp trials and 3 of the sampler's
    failed; with it the trio's trials are the same as unsplit.

    Args:
        points: (N, 3) observed object points, world [m] (from ``frame``).
        frame: the frame they came from (free-space evidence, and the viewing direction).
        table_z: world z of the support plane [m].
        rng: the completion stream (surface samples).
        mask: (H, W) bool object pixels of ``frame`` (the silhouette), or None (depth evidence only).
        confidence: confidence of the reconstructed points (observed points have 1).
        bounded_confidence: confidence of the reconstructed points the frame bounds from outside (moved
            ``bound_step`` out along the shape's normal, they would lie in the free space: a side seen
            edge-on, beside the silhouette, or the top edge of a far side), whose true surface cannot lie
            much beyond them; None: every reconstructed point has ``confidence``. A grasp across a far
            side (whose depth one view does not measure) then ranks below one across two sides the
            silhouette pins: a YCB foam brick (50 x 75 mm) seen with its 50 mm end face-on was fitted
            68-69 mm long and grasped across that length (dropped, missed); now across its 50 mm width.
        bound_step: [m], see above.
        spacing: mean spacing of the surface samples [m].
        seen_radius, tol: [m], see above.
        pieces: at most this many parts of a shape one superquadric cannot take (1: never split).
        split_rms: [m], split_gain: see above.

    Returns:
        (points, confidence, shapes): (N + M, 3) observed then reconstructed points, (N + M,) 1 then
        ``bounded_confidence`` or ``confidence``, and the fitted shape, or its pieces.
    """
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    fit_pts, _ = voxel_merge(p, 0.005)
    view = p.mean(axis=0) - frame.T_world_cam[:3, 3]
    free_space = FreeSpace.from_mask(frame.depth, frame.intrinsics.K, frame.T_world_cam, mask, tol)
    sq = fit_superquadric(fit_pts, table_z, view_dir=view, free_space=free_space)
    shapes: tuple[Superquadric, ...] = (sq,)
    if pieces > 1 and sq.rms > split_rms and _length_along_table(fit_pts) > float(fit_pts[:, 2].max() - table_z):
        split = _fit_pieces(fit_pts, table_z, view, free_space, pieces)
        if split is not None:
            rms = float(np.sqrt(np.mean(np.min([radial_distance(q, fit_pts) for q in split], axis=0) ** 2)))
            log.debug("superquadric: %d pieces, rms %.1f mm against %.1f mm", pieces, 1000 * rms, 1000 * sq.rms)
            if rms < split_gain * sq.rms:
                shapes = split
    parts = [sample_superquadric(q, spacing, rng) for q in shapes]
    if len(shapes) > 1:
        parts = [
            part[~np.any([inside_superquadric(q, part) for j, q in enumerate(shapes) if j != i], axis=0)]
            for i, part in enumerate(parts)
        ]
    owner = np.concatenate([np.full(len(part), i) for i, part in enumerate(parts)])
    samples = np.vstack(parts)
    hidden = cKDTree(p).query(samples, distance_upper_bound=seen_radius)[0] > seen_radius
    samples, owner = samples[hidden], owner[hidden]
    keep = ~(free_space.violation(samples) > 0)
    recon, owner = samples[keep], owner[keep]
    rconf = np.full(len(recon), float(confidence))
    if bounded_confidence is not None:
        # Where the camera would have seen the surface had it been bound_step further out: the
        # true surface lies at most about that far beyond the sample.
        normals = np.empty_like(recon)
        for i, q in enumerate(shapes):
            normals[owner == i] = surface_normals(q, recon[owner == i])
        rconf[free_space.violation(recon + bound_step * normals) > 0] = float(bounded_confidence)
    log.debug(
        "superquadric: %d observed + %d reconstructed points (%d carved by free space)",
        len(p),
        len(recon),
        int((~keep).sum()),
    )
    conf = np.concatenate([np.ones(len(p)), rconf])
    return np.vstack([p, recon]), conf, shapes


def _principal_horizontal(points: np.ndarray) -> np.ndarray:
    """(N,) coordinates of ``points`` along their principal horizontal direction (about their centroid)."""
    return (points[:, :2] - points[:, :2].mean(axis=0)) @ principal_horizontal(points)


def _length_along_table(points: np.ndarray) -> float:
    """Extent [m] of ``points`` along their principal horizontal direction."""
    along = _principal_horizontal(points)
    return float(along.max() - along.min())


def _upright_box(points: np.ndarray, table_z: float) -> tuple[float, np.ndarray]:
    """The smallest upright box standing on the table that holds ``points``, its footprint the least-area
    rectangle about their horizontal convex hull: its volume [m^3] and (2,) its footprint's long side."""
    from scipy.spatial import ConvexHull, QhullError

    xy = points[:, :2]
    height = max(float(points[:, 2].max() - table_z), 0.0)
    try:
        hull = xy[ConvexHull(xy).vertices]
    except QhullError:  # fewer than three points, or all on one line: no area
        return 0.0, principal_horizontal(points)
    side = np.diff(np.vstack([hull, hull[:1]]), axis=0)
    u = side / np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-15)  # one side of the hull each
    v = np.column_stack([-u[:, 1], u[:, 0]])
    a, b = hull @ u.T, hull @ v.T  # (V, E): the hull's corners along each side and across it
    la, lb = np.ptp(a, axis=0), np.ptp(b, axis=0)
    k = int(np.argmin(la * lb))  # the least-area rectangle has a side along one of the hull's
    return float(la[k] * lb[k]) * height, (u[k] if la[k] >= lb[k] else v[k])


def _best_cut(
    points: np.ndarray, table_z: float, min_points: int
) -> tuple[float, tuple[float, np.ndarray, np.ndarray] | None]:
    """The volume of the upright box around ``points`` (:func:`_upright_box`), and the cut of them that
    leaves the least summed volume of the two parts' boxes: straight across one of four horizontal
    directions (the points' principal one, the long side of their box's footprint, and the two across
    them), after one of CUT_TWENTIETHS of the points in their order along it, each part keeping
    ``min_points``: (that volume, the two parts' indices, sorted), or None when no cut keeps ``min_points``
    on both sides."""
    whole, side = _upright_box(points, table_z)
    major = principal_horizontal(points)
    n = len(points)
    best = None
    for d in (major, np.array([-major[1], major[0]]), side, np.array([-side[1], side[0]])):
        order = np.argsort(points[:, :2] @ d, kind="stable")
        for j in CUT_TWENTIETHS:
            k = n * j // 20
            if k < min_points or n - k < min_points:
                continue
            volume = _upright_box(points[order[:k]], table_z)[0] + _upright_box(points[order[k:]], table_z)[0]
            if best is None or volume < best[0]:
                best = (volume, np.sort(order[:k]), np.sort(order[k:]))
    return whole, best


def _segments(points: np.ndarray, table_z: float, pieces: int, min_gain: float = CUT_MIN_GAIN) -> list[np.ndarray]:
    """Up to ``pieces`` parts of ``points`` (index arrays): from all of them, repeatedly cut the part whose
    best cut (:func:`_best_cut`) frees the most volume of its upright box, while that is at least
    ``min_gain`` of the box; each part keeps 5 % of the points (at least 10)."""
    min_points = max(10, len(points) // 20)

    def part(index: np.ndarray) -> tuple[np.ndarray, float, tuple[np.ndarray, np.ndarray] | None]:
        """``index``, the volume its best cut frees (0 below ``min_gain``) and the two parts."""
        volume, cut = _best_cut(points[index], table_z, min_points)
        if cut is None:
            return index, 0.0, None
        gain = volume - cut[0]
        return index, (gain if gain >= min_gain * volume else 0.0), (index[cut[1]], index[cut[2]])

    parts = [part(np.arange(len(points)))]
    while len(parts) < pieces:
        i = max(range(len(parts)), key=lambda j: parts[j][1])  # the first of equal gains
        _, gain, halves = parts[i]
        if gain <= 0.0 or halves is None:
            break
        parts[i : i + 1] = [part(h) for h in halves]
    return [index for index, _, _ in parts]


def _fit_pieces(
    points: np.ndarray, table_z: float, view: np.ndarray, free_space: FreeSpace, pieces: int
) -> tuple[Superquadric, ...] | None:
    """Superquadrics fitted to the parts of ``points`` that :func:`_segments` cuts (up to ``pieces``), or
    None when it leaves them whole."""
    segments = _segments(points, table_z, pieces)
    if len(segments) < 2:
        return None
    return tuple(
        fit_superquadric(points[seg], table_z, view_dir=view, free_space=free_space, taper=False) for seg in segments
    )


def _orbit(camera: CameraMount, pivot: np.ndarray, angle: float) -> CameraMount:
    """``camera`` rotated by ``angle`` [rad] about the vertical axis through ``pivot``, still aimed at it."""
    from dataclasses import replace

    c, s = math.cos(angle), math.sin(angle)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    eye = Rz @ (np.asarray(camera.pos) - pivot) + pivot
    pos, quat = look_at(eye, pivot)
    return replace(camera, name=f"{camera.name}_view{int(round(math.degrees(angle)))}", pos=pos, quat=quat)


def multiview_cloud(
    scene: Scene,
    camera: CameraMount,
    views: int,
    *,
    rng: np.random.Generator | None,
    noise: DepthNoise = D455_NOISE,
    first: Frame | None = None,
    voxel: float = 0.002,
) -> np.ndarray:
    """Fused object cloud of ``views`` D455 views on the scene camera's orbit around the object.

    Args:
        scene: the scene (its object pose is the orbit's pivot).
        camera: the scene camera (view 0).
        views: total number of views (>= 2).
        rng: camera-noise stream (None: ideal depth).
        noise: depth model.
        first: an already rendered frame from ``camera`` to use as view 0 (else it is rendered).
        voxel: merge voxel edge [m] (0: keep every point).

    Returns:
        (N, 3) float64 world [m].
    """
    pivot = np.asarray(scene.object_pose()[:3], dtype=np.float64)
    clouds = []
    with CameraRenderer(scene.model, camera.width, camera.height) as cam:
        for i in range(views):
            if i == 0 and first is not None:
                frame = first
            else:
                mount = camera if i == 0 else _orbit(camera, pivot, 2.0 * math.pi * i / views)
                frame = cam.render(scene.data, mount, rng=rng, noise=noise)
            cloud = partial_cloud(frame, scene.object_geom_ids)
            log.debug("multiview: view %d of %d gave %d object points", i, views, len(cloud))
            clouds.append(cloud)
    merged, _ = voxel_merge(np.vstack(clouds), voxel)
    return merged


def complete(
    config: CompletionConfig,
    *,
    scene: Scene,
    frame: Frame,
    camera: CameraMount,
    obj: SimObject | None = None,
    rng: np.random.Generator | None = None,
    camera_rng: np.random.Generator | None = None,
    noise: DepthNoise = D455_NOISE,
) -> CompletedCloud:
    """The planner's cloud for the object in ``scene`` seen in ``frame`` from ``camera``.

    Args:
        config: completion method and parameters.
        scene: the settled scene (object pose, object geom ids, model for extra views).
        frame: the scene camera's frame.
        camera: the mount that took ``frame``.
        obj: the object (needed by "oracle"; defaults to ``scene.obj``).
        rng: completion stream (needed by "oracle" for its surface samples).
        camera_rng: camera-noise stream for the extra "multiview" renders (None: ideal depth).
        noise: depth model of the extra views.

    Raises:
        SimError: missing inputs for the method, or no object pixel in the frame.
    """
    method = config.method
    if method == "oracle":
        obj = obj if obj is not None else getattr(scene, "obj", None)
        if obj is None or rng is None:
            raise SimError(
                "completion 'oracle' needs the SimObject (obj= or scene.obj) and the completion stream (rng=)"
            )
        pts = oracle_cloud(obj, scene.object_pose(), config.oracle_points, rng)
        return CompletedCloud(pts, np.ones(len(pts)), method, len(pts))
    observed = partial_cloud(frame, scene.object_geom_ids)
    if len(observed) == 0:
        raise SimError(
            f"the object is not visible from camera {frame.camera!r} (no valid object pixel); "
            "aim the camera at the object or move it beyond the minimum range"
        )
    if method == "none":
        return CompletedCloud(observed, np.ones(len(observed)), method, len(observed))
    if method == "mirror":
        pts, conf = mirror_cloud(observed, frame, confidence=config.mirror_confidence, mode=config.mirror_mode)
        return CompletedCloud(pts, conf, method, len(observed))
    if method == "superquadric":
        if rng is None:
            raise SimError("completion 'superquadric' needs the completion stream (rng=) for its surface samples")
        pts, conf, _ = superquadric_cloud(
            observed,
            frame,
            scene.table_top_z,
            rng,
            mask=object_mask(frame, scene.object_geom_ids),
            confidence=config.reconstructed_confidence,
            bounded_confidence=config.bounded_confidence,
            spacing=config.spacing,
        )
        return CompletedCloud(pts, conf, method, len(observed))
    pts = multiview_cloud(scene, camera, config.views, rng=camera_rng, noise=noise, first=frame, voxel=config.voxel)
    return CompletedCloud(pts, np.ones(len(pts)), method, len(pts))
