"""Soft region growing (paper §II-A): split the surface into near-planar patches, curved ones included."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quickgrasp.cloud import Cloud
from quickgrasp.config import PlannerConfig

__all__ = ["Patches", "soft_region_growing"]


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
    """

    labels: np.ndarray
    centroids: np.ndarray
    normals: np.ndarray
    residuals: np.ndarray
    sizes: np.ndarray
    members: tuple[np.ndarray, ...]

    def __len__(self) -> int:
        return int(self.sizes.shape[0])


def _fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    c = points.mean(axis=0)
    d = points - c
    evals, evecs = np.linalg.eigh(d.T @ d)
    return c, evecs[:, 0], float(np.sqrt(max(evals[0], 0.0) / len(points)))


def soft_region_growing(cloud: Cloud, config: PlannerConfig = PlannerConfig()) -> Patches:
    """Segment ``cloud`` into planar patches, deterministically.

    The paper's algorithm (§II-A) with a "soft" plane tolerance (README, Method step 2): the available
    point of least curvature (ties: lowest index) seeds a region; a k-NN neighbour
    joins when it is available, its normal is within ``angle_threshold`` of the
    current point's normal, and it lies within ``plane_tolerance`` of the region's
    running least-squares plane; it grows the region further when its curvature is
    below ``curvature_threshold``. Every visited neighbour leaves the available set.
    """
    pts = cloud.points
    n = len(pts)
    if cloud.neighbors.shape[1] >= min(config.region_neighbors + 1, n):
        idx = cloud.neighbors[:, 1 : config.region_neighbors + 1]
    else:
        idx = cloud.tree.query(pts, k=min(config.region_neighbors + 1, n))[1][:, 1:]
    # Pairwise normal test is independent of the region: vectorise it once.
    cos_ok = np.sum(cloud.normals[:, None, :] * cloud.normals[idx], axis=2) >= math.cos(
        math.radians(config.angle_threshold)
    )
    # The growing loop below is inherently sequential (each acceptance changes what is available) and
    # touches one point at a time, so it runs on plain Python lists and floats: indexing a list is ~3x
    # faster than indexing a NumPy array element by element (measured here). Keep it so for speed.
    neighbours = [row[ok].tolist() for row, ok in zip(idx, cos_ok)]
    grows = (cloud.curvature < config.curvature_threshold).tolist()
    px, py, pz = pts[:, 0].tolist(), pts[:, 1].tolist(), pts[:, 2].tolist()
    available = [True] * n
    order = np.lexsort((np.arange(n), cloud.curvature)).tolist()  # curvature, then index
    tol = config.plane_tolerance
    regions: list[list[int]] = []
    for seed in order:
        if not available[seed]:
            continue
        available[seed] = False
        region = [seed]
        # Running plane: refit whenever the region grew by a quarter since the last fit.
        cx, cy, cz = px[seed], py[seed], pz[seed]
        nx, ny, nz = (float(v) for v in cloud.normals[seed])
        next_fit = 4
        queue = [seed]
        head = 0
        while head < len(queue):
            cur = queue[head]
            head += 1
            for nb in neighbours[cur]:
                if not available[nb]:
                    continue
                if abs((px[nb] - cx) * nx + (py[nb] - cy) * ny + (pz[nb] - cz) * nz) > tol:
                    continue
                available[nb] = False
                region.append(nb)
                if grows[nb]:
                    queue.append(nb)
            if len(region) >= next_fit:
                c, normal, _ = _fit_plane(pts[region])
                cx, cy, cz = float(c[0]), float(c[1]), float(c[2])
                nx, ny, nz = float(normal[0]), float(normal[1]), float(normal[2])
                next_fit = int(len(region) * 1.25) + 1
        regions.append(region)

    labels = np.full(n, -1, dtype=np.int64)
    kept = [np.sort(np.asarray(r, dtype=np.int64)) for r in regions if len(r) >= config.min_patch_points]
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
    )
