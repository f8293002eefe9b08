"""Soft region growing (paper §II-A): split the surface into near-planar patches, curved ones included."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quickgrasp.cloud import Cloud
from quickgrasp.config import PlannerConfig
from quickgrasp.native import NATIVE
from quickgrasp.sym3 import least_axis

__all__ = ["Patches", "soft_region_growing", "surface_noise"]

#: The region-growing plane tolerance is at least this many times the cloud's measured noise.
NOISE_FACTOR = 3.0
#: On a noisy cloud the curvature threshold is at least this many times the curvature the noise
#: alone gives a flat neighbourhood (1.5: most points of a noisy face grow).
NOISE_CURVATURE_FACTOR = 1.5
#: Neighbours of the local quadric fits that measure the noise (the point itself included).
NOISE_NEIGHBOURS = 16
NOISE_SAMPLES = 200


@dataclass(frozen=True)
class Patches:
    """Planar patches of a cloud.

    Attributes:
        labels: (N,) int64 patch index per point, -1 for points in no patch
            (regions smaller than ``min_patch_points``).
        centroids: (P, 3) least-squares plane centroids [m].
        normals: (P, 3) unit plane normals, oriented like the points' outward normals.
        residuals: (P,) RMS distance of the patch's points to its plane [m].
        sizes: (P,) number of points.
        members: P arrays of point indices, sorted.
        noise: the cloud's surface noise along its normals [m] (:func:`surface_noise`).
    """

    labels: np.ndarray
    centroids: np.ndarray
    normals: np.ndarray
    residuals: np.ndarray
    sizes: np.ndarray
    members: tuple[np.ndarray, ...]
    noise: float = 0.0

    def __len__(self) -> int:
        return int(self.sizes.shape[0])


def _fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    c = points.mean(axis=0)
    d = points - c
    evals, evecs = np.linalg.eigh(d.T @ d)
    return c, evecs[:, 0], float(np.sqrt(max(evals[0], 0.0) / len(points)))


def surface_noise(cloud: Cloud) -> tuple[float, float]:
    """Noise of the surface along its normals [m], as the sampling left it after downsampling.

    The ``NOISE_NEIGHBOURS`` nearest neighbours of every few points (``NOISE_SAMPLES`` at
    most), in the point's tangent frame, get a least-squares quadric
    ``w = a u^2 + b uv + c v^2 + d u + e v + f`` (which absorbs the curvature: a clean can
    or ball leaves ~0); the RMS residual per point (over k - 6 degrees of freedom) is the
    noise there. Edges and parts thinner than the neighbourhood, where no
    quadric fits, leave large residuals on a minority of points, so the 10th percentile over
    the cloud is returned: 30 000-point samples of the YCB meshes give at most 0.4 mm, a 1.5 mm-noise box 1.2 mm.

    Returns:
        The noise [m], and the curvature (surface variation) it alone gives a flat
        neighbourhood: its square over the median total variance of the neighbourhoods.
    """
    k = min(NOISE_NEIGHBOURS, cloud.neighbors.shape[1])
    if k < 8:
        return 0.0, 0.0
    # Every few points (a fixed stride, at most NOISE_SAMPLES of them): a percentile needs no more.
    at = np.arange(0, len(cloud), max(1, -(-len(cloud) // NOISE_SAMPLES)))
    rel = cloud.points[cloud.neighbors[at, :k]] - cloud.points[at, None]  # (M, k, 3)
    n = cloud.normals[at]
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    u = np.einsum("nkj,nj->nk", rel, t1)
    v = np.einsum("nkj,nj->nk", rel, t2)
    w = np.einsum("nkj,nj->nk", rel, n)
    design = np.stack([u * u, u * v, v * v, u, v, np.ones_like(u)], axis=2)  # (N, k, 6)
    # Normal equations, scaled per point so that the tiny squared terms stay well conditioned.
    scale = np.maximum(np.sqrt(np.mean(u * u + v * v, axis=1)), 1e-12)[:, None]
    design = design / np.stack([scale**2, scale**2, scale**2, scale, scale, np.ones_like(scale)], axis=2)
    gram = np.swapaxes(design, 1, 2) @ design + 1e-12 * np.eye(6)
    coef = np.linalg.solve(gram, np.einsum("nki,nk->ni", design, w)[..., None])[..., 0]
    resid = w - np.einsum("nki,ni->nk", design, coef)
    rms = np.sqrt(np.sum(resid * resid, axis=1) / (k - 6))
    noise = float(np.percentile(rms, 10))
    centred = rel - rel.mean(axis=1, keepdims=True)
    total = float(np.median(np.sum(centred * centred, axis=(1, 2)) / k))
    return noise, noise * noise / max(total, 1e-30)


#: The running plane of a growing region is first fitted at this many points, then refitted
#: whenever the region grew by REFIT_GROWTH since (a handful of fits per region).
FIRST_FIT = 4
REFIT_GROWTH = 1.25


def _grow_python(
    points: np.ndarray,
    normals: np.ndarray,
    indptr: np.ndarray,
    indices: np.ndarray,
    grows: np.ndarray,
    order: np.ndarray,
    tol: float,
) -> tuple[np.ndarray, int]:
    """:func:`grow_regions` in plain Python floats (IEEE doubles, no fused multiply-adds: the
    compiled loop's arithmetic, so the same regions bit for bit). Lists, not arrays: indexing a
    list element by element is ~3x faster."""
    n = len(points)
    px, py, pz = points[:, 0].tolist(), points[:, 1].tolist(), points[:, 2].tolist()
    nrm = normals.tolist()
    starts, flat, grow = indptr.tolist(), indices.tolist(), grows.tolist()
    available = [True] * n
    region = [0] * n
    count = 0
    for seed in order.tolist():
        if not available[seed]:
            continue
        available[seed] = False
        region[seed] = count
        size = 1
        # The running plane: sums of the members' offsets from the seed (the seed adds 0).
        ox, oy, oz = px[seed], py[seed], pz[seed]
        sx = sy = sz = sxx = sxy = sxz = syy = syz = szz = 0.0
        cx, cy, cz = ox, oy, oz
        nx, ny, nz = nrm[seed]
        next_fit = FIRST_FIT
        queue = [seed]
        head = 0
        while head < len(queue):
            cur = queue[head]
            head += 1
            for nb in flat[starts[cur] : starts[cur + 1]]:
                if not available[nb]:
                    continue
                x, y, z = px[nb], py[nb], pz[nb]
                if abs((x - cx) * nx + (y - cy) * ny + (z - cz) * nz) > tol:
                    continue
                available[nb] = False
                region[nb] = count
                size += 1
                dx, dy, dz = x - ox, y - oy, z - oz
                sx += dx
                sy += dy
                sz += dz
                sxx += dx * dx
                sxy += dx * dy
                sxz += dx * dz
                syy += dy * dy
                syz += dy * dz
                szz += dz * dz
                if grow[nb]:
                    queue.append(nb)
            if size >= next_fit:
                m = float(size)
                mx, my, mz = sx / m, sy / m, sz / m
                nx, ny, nz = least_axis(
                    sxx / m - mx * mx,
                    sxy / m - mx * my,
                    sxz / m - mx * mz,
                    syy / m - my * my,
                    syz / m - my * mz,
                    szz / m - mz * mz,
                )
                cx, cy, cz = ox + mx, oy + my, oz + mz
                next_fit = int(size * REFIT_GROWTH) + 1
        count += 1
    return np.asarray(region, dtype=np.int64), count


def grow_regions(
    points: np.ndarray,
    normals: np.ndarray,
    indptr: np.ndarray,
    indices: np.ndarray,
    grows: np.ndarray,
    order: np.ndarray,
    tol: float,
) -> tuple[np.ndarray, int]:
    """The growing loop of :func:`soft_region_growing`: inherently sequential (each acceptance
    changes what is available), compiled when the package was built with a compiler.

    Each point of ``order`` that no region took yet seeds one; a neighbour (``indices[indptr[i]:
    indptr[i + 1]]`` of point ``i``, in that order) joins when no region took it and it lies
    within ``tol`` of the region's running least-squares plane (refitted at ``FIRST_FIT``
    points, then whenever the region grew by ``REFIT_GROWTH``); it grows the region further
    when ``grows`` says so. Every neighbour that joins leaves the available set.

    Returns:
        (N,) region number of each point (regions numbered in seeding order) and the number of regions.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    indptr = np.ascontiguousarray(indptr, dtype=np.int64)
    indices = np.ascontiguousarray(indices, dtype=np.int64)
    grows = np.ascontiguousarray(grows, dtype=np.uint8)
    order = np.ascontiguousarray(order, dtype=np.int64)
    if NATIVE is None:
        return _grow_python(points, normals, indptr, indices, grows, order, float(tol))
    region = np.empty(len(points), dtype=np.int64)
    count = NATIVE.grow_regions(points, normals, indptr, indices, grows, order, float(tol), region)
    return region, int(count)


def soft_region_growing(cloud: Cloud, config: PlannerConfig = PlannerConfig()) -> Patches:
    """Segment ``cloud`` into planar patches, deterministically.

    The paper's algorithm (§II-A) with a "soft" plane tolerance (README, Method step 2): the available
    point of least curvature (ties: lowest index) seeds a region; a k-NN neighbour
    joins when it is available, its normal is within ``angle_threshold`` of the
    current point's normal, and it lies within ``plane_tolerance`` of the region's
    running least-squares plane; it grows the region further when its curvature is
    below ``curvature_threshold``. Every visited neighbour leaves the available set.

    The thresholds adapt to the cloud's measured noise (:func:`surface_noise`): when
    ``NOISE_FACTOR`` times the noise exceeds ``plane_tolerance`` (a noisy cloud, a depth
    camera's), the plane tolerance becomes that, and the curvature threshold at least
    ``NOISE_CURVATURE_FACTOR`` times the curvature the noise alone gives a flat neighbourhood,
    so a noisy face stays one patch instead of breaking into seeds that never grow. Clean
    clouds (30 000-point samples of the YCB meshes: at most 1.6 mm) keep the fixed thresholds.
    """
    pts = cloud.points
    n = len(pts)
    if cloud.neighbors.shape[1] >= min(config.region_neighbors + 1, n):
        idx = cloud.neighbors[:, 1 : config.region_neighbors + 1]
    else:
        idx = cloud.tree.query(pts, k=min(config.region_neighbors + 1, n))[1][:, 1:]
    # Pairwise normal test is independent of the region: vectorise it once.
    # Column by column (row_dot's sum, the same bits as NumPy's over the short last axis): one
    # (N, K) gather per axis instead of an (N, K, 3) one.
    nx, ny, nz = (np.ascontiguousarray(cloud.normals[:, a]) for a in range(3))
    cos_ok = (nx[:, None] * nx[idx] + ny[:, None] * ny[idx]) + nz[:, None] * nz[idx] >= math.cos(
        math.radians(config.angle_threshold)
    )
    noise, noise_curvature = surface_noise(cloud)
    tol = config.plane_tolerance
    c_th = config.curvature_threshold
    if NOISE_FACTOR * noise > tol:  # a noisy cloud: both thresholds follow the noise
        tol = NOISE_FACTOR * noise
        c_th = max(c_th, NOISE_CURVATURE_FACTOR * noise_curvature)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(cos_ok.sum(axis=1), out=indptr[1:])
    region_of, count = grow_regions(
        pts,
        cloud.normals,
        indptr,
        idx[cos_ok],
        cloud.curvature < c_th,
        np.lexsort((np.arange(n), cloud.curvature)),  # curvature, then index
        tol,
    )
    sizes = np.bincount(region_of, minlength=count)
    by_region = np.argsort(region_of, kind="stable")  # each region's points, ascending
    first = np.cumsum(sizes) - sizes
    big = np.flatnonzero(sizes >= config.min_patch_points)
    kept = [by_region[a : a + m] for a, m in zip(first[big].tolist(), sizes[big].tolist())]

    labels = np.full(n, -1, dtype=np.int64)
    centroids, normals, residuals = [], [], []
    for i, members in enumerate(kept):
        labels[members] = i
        c, normal, rms = _fit_plane(pts[members])
        if normal @ cloud.normals[members].sum(axis=0) < 0:
            normal = -normal
        centroids.append(c)
        normals.append(normal)
        residuals.append(rms)
    p = len(kept)
    return Patches(
        labels=labels,
        centroids=np.asarray(centroids, dtype=float).reshape(p, 3),
        normals=np.asarray(normals, dtype=float).reshape(p, 3),
        residuals=np.asarray(residuals, dtype=float),
        sizes=np.asarray([len(m) for m in kept], dtype=np.int64),
        members=tuple(kept),
        noise=noise,
    )
