"""Voxel averaging, the one implementation of both packages: the mean point (and per-point values) per voxel."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["WORLD_GRID", "voxel_downsample"]

#: The axis-aligned grid anchored at the frame's origin (cells ``floor(p / voxel)``), for clouds that
#: must merge the same way wherever they lie (the testbed's fused views).
WORLD_GRID: tuple[np.ndarray, np.ndarray] = (np.zeros(3), np.eye(3))


def _voxel_keys(points: np.ndarray, voxel: float, frame: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    local = points - points.min(axis=0) if frame is None else (points - frame[0]) @ frame[1]
    cells = np.floor(local / voxel).astype(np.int64)
    cells -= cells.min(axis=0)
    return np.ravel_multi_index(cells.T, cells.max(axis=0) + 1)


def voxel_downsample(
    points: np.ndarray,
    voxel: float,
    *extra: np.ndarray | None,
    frame: tuple[np.ndarray, np.ndarray] | None = None,
    inverse: bool = False,
) -> tuple[Any, ...]:  # arrays, and None for each extra passed as None
    """Average the points (and per-point extras) falling in each voxel.

    Deterministic: voxels are ordered by their integer coordinates.

    Args:
        points: (N, 3) float64 [m].
        voxel: edge [m], > 0.
        extra: per-point arrays (N, ...) averaged alike, or None (passed through).
        frame: optional grid (origin (3,), axes (3, 3)), e.g. :func:`quickgrasp.cloud.grid_frame` or
            :data:`WORLD_GRID`; default the axis-aligned grid at the points' lower corner.
        inverse: also return, last, the (N,) int64 voxel index of every input point.

    Returns:
        (points (M, 3), *extras) with extras that were None passed through as None.
    """
    keys = _voxel_keys(points, voxel, frame)  # one int64 per voxel, sortable
    _, owner, counts = np.unique(keys, return_inverse=True, return_counts=True)
    m = counts.shape[0]

    def mean(values: np.ndarray) -> np.ndarray:
        flat = values.reshape(len(values), -1)
        out = np.stack([np.bincount(owner, weights=flat[:, j], minlength=m) for j in range(flat.shape[1])], axis=1)
        return (out / counts[:, None]).reshape((m,) + values.shape[1:])

    result: list[np.ndarray | None] = [mean(points)]
    for e in extra:
        result.append(None if e is None else mean(e))
    if inverse:
        result.append(owner.astype(np.int64))
    return tuple(result)
