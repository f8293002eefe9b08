"""Voxel grids: averaging (the one implementation of both packages: the mean point, and
per-point values, per voxel), and the two morphology steps the planner's occupancy test
needs (6-connected dilation and hole filling), in NumPy (``scipy.ndimage`` costs 0.4 s to
import); hole filling is compiled (:mod:`quickgrasp.native`) where the build has it."""

from __future__ import annotations

from typing import Any

import numpy as np

from quickgrasp.columns import bounds
from quickgrasp.native import NATIVE

__all__ = ["WORLD_GRID", "voxel_downsample", "dilate", "fill_holes"]

#: The axis-aligned grid anchored at the frame's origin (cells ``floor(p / voxel)``), for clouds that
#: must merge the same way wherever they lie (the testbed's fused views).
WORLD_GRID: tuple[np.ndarray, np.ndarray] = (np.zeros(3), np.eye(3))


def _voxel_keys(points: np.ndarray, voxel: float, frame: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    local = points - bounds(points)[0] if frame is None else (points - frame[0]) @ frame[1]
    cells = np.floor(local / voxel).astype(np.int64)
    lo, hi = bounds(cells)
    cells -= lo
    return np.ravel_multi_index(cells.T, hi - lo + 1)


def voxel_downsample(
    points: np.ndarray,
    voxel: float,
    *extra: np.ndarray | None,
    frame: tuple[np.ndarray, np.ndarray] | None = None,
    inverse: bool = False,
    runs: bool = False,
) -> tuple[Any, ...]:  # arrays, and None for each extra passed as None
    """Average the points (and per-point extras) falling in each voxel.

    Deterministic: voxels are ordered by their integer coordinates.

    Args:
        points: (N, 3) float64 [m].
        voxel: edge [m], > 0.
        extra: per-point arrays (N, ...) averaged alike, or None (passed through).
        frame: optional grid (origin (3,), axes (3, 3)), e.g. :func:`quickgrasp.cloud.grid_frame` or
            :data:`WORLD_GRID`; default the axis-aligned grid at the points' lower corner.
        inverse: also return the (N,) int64 voxel index of every input point.
        runs: also return, last, the (N,) int64 input point numbers voxel after voxel (within
            a voxel in no particular order).

    Returns:
        (points (M, 3), *extras) with extras that were None passed through as None.
    """
    keys = _voxel_keys(points, voxel, frame)  # one int64 per voxel, sortable
    order = np.argsort(keys)
    ordered = keys[order]
    first = np.ones(len(keys), dtype=bool)
    np.not_equal(ordered[1:], ordered[:-1], out=first[1:])
    owner = np.empty(len(keys), dtype=np.int64)
    owner[order] = np.cumsum(first) - 1
    counts = np.diff(np.r_[np.flatnonzero(first), len(keys)])
    m = counts.shape[0]

    def mean(values: np.ndarray) -> np.ndarray:
        flat = values.reshape(len(values), -1)
        out = np.stack([np.bincount(owner, weights=flat[:, j], minlength=m) for j in range(flat.shape[1])], axis=1)
        return (out / counts[:, None]).reshape((m,) + values.shape[1:])

    result: list[np.ndarray | None] = [mean(points)]
    for e in extra:
        result.append(None if e is None else mean(e))
    if inverse:
        result.append(owner)
    if runs:
        result.append(order.astype(np.int64, copy=False))
    return tuple(result)


def dilate(mask: np.ndarray) -> np.ndarray:
    """One step of binary dilation with the face-connected (6-neighbour in 3-D) cross.

    The same as ``scipy.ndimage.binary_dilation(mask)``; cells beyond the array are empty.
    """
    mask = np.asarray(mask, dtype=bool)
    out = mask.copy()
    for axis in range(mask.ndim):
        lo = [slice(None)] * mask.ndim
        hi = [slice(None)] * mask.ndim
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        out[tuple(lo)] |= mask[tuple(hi)]
        out[tuple(hi)] |= mask[tuple(lo)]
    return out


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """The mask with every empty region that does not reach the array's border filled
    (face connectivity), as ``scipy.ndimage.binary_fill_holes(mask)``.

    The outside is grown from the border one axis at a time: an empty run along an axis
    that touches the outside is outside as a whole. Sweeping the axes in turn until nothing
    changes reaches the same fixed point as a cell-by-cell flood fill, in a few sweeps
    instead of as many steps as the longest path.
    """
    mask = np.asarray(mask, dtype=bool)
    empty = ~mask
    if NATIVE is not None and mask.ndim == 3 and mask.size:
        # Compiled: a breadth-first flood fill from the border's empty cells (the same cells).
        outside = np.empty(mask.shape, dtype=np.uint8)
        NATIVE.outside_of(np.ascontiguousarray(empty).view(np.uint8), outside, *mask.shape)
        return outside == 0
    outside = np.zeros_like(mask)
    for axis in range(mask.ndim):
        first: list[int | slice] = [slice(None)] * mask.ndim
        last: list[int | slice] = [slice(None)] * mask.ndim
        first[axis], last[axis] = 0, -1
        outside[tuple(first)] |= empty[tuple(first)]
        outside[tuple(last)] |= empty[tuple(last)]
    stable = 0
    axis = 0
    while stable < mask.ndim:
        grown = _fill_runs(outside, empty, axis)
        stable = stable + 1 if np.array_equal(grown, outside) else 0
        outside = grown
        axis = (axis + 1) % mask.ndim
    return ~outside


def _fill_runs(outside: np.ndarray, empty: np.ndarray, axis: int) -> np.ndarray:
    """Mark outside every run of empty cells along ``axis`` that has an outside cell."""
    e = np.moveaxis(empty, axis, -1).reshape(-1, empty.shape[axis])
    o = np.moveaxis(outside, axis, -1).reshape(-1, empty.shape[axis])
    # Number the runs: a new run starts at each empty cell whose predecessor is not empty
    # (a line's first cell starts one too); full cells get run -1.
    starts = e.copy()
    starts[:, 1:] &= ~e[:, :-1]
    run = np.cumsum(starts.ravel()) - 1
    run = np.where(e.ravel(), run, -1)
    hit = np.zeros(int(starts.sum()) + 1, dtype=bool)
    hit[run[o.ravel() & e.ravel()]] = True
    grown = (hit[run] & e.ravel()).reshape(e.shape)
    shape = list(np.moveaxis(empty, axis, -1).shape)
    return np.moveaxis(grown.reshape(shape), -1, axis)
