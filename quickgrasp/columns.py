"""Reductions of an (N, d) array over its rows, one column at a time.

NumPy reduces a C-ordered (N, 3) array along axis 0 (``points.min(axis=0)``) or along its short
axis 1 (``np.isfinite(points).all(axis=1)``) with a strided inner loop: on 30 000 points that takes
~1 ms per call, where the same reduction of each column on its own takes 0.05 ms (numpy 2.4 on
the benchmark machine). Minima, maxima and logical reductions are exact, so these give the same
bits as the axis forms; the planner's preprocessing calls them on every input cloud. Row dot
products sum the columns left to right, as NumPy's axis-1 sum of three does, also to the bit.
Also the positions of many runs of an array at once (:func:`run_positions`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["bounds", "cross", "finite_rows", "row_dot", "run_positions"]


#: Rows below which the axis form is the faster (a column at a time costs ~4 us per column).
_SHORT = 512


def bounds(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d,) smallest and (d,) largest value of each column of the (N, d) array ``a`` (N > 0):
    ``a.min(axis=0), a.max(axis=0)``."""
    if len(a) < _SHORT:
        return a.min(axis=0), a.max(axis=0)
    cols = [a[:, j] for j in range(a.shape[1])]
    return np.array([c.min() for c in cols], dtype=a.dtype), np.array([c.max() for c in cols], dtype=a.dtype)


def finite_rows(a: np.ndarray) -> np.ndarray:
    """(N,) bool: every entry of the row is finite, ``np.isfinite(a).all(axis=1)`` for an (N, d) array."""
    if len(a) < _SHORT:
        return np.isfinite(a).all(axis=1)
    out = np.isfinite(a[:, 0])
    for j in range(1, a.shape[1]):
        out &= np.isfinite(a[:, j])
    return out


def row_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.sum(a * b, axis=-1)`` (broadcast), summed left to right over the last axis's d entries
    (NumPy's sum over a short last axis does the same, so the bits are equal): (N,) for (N, d)
    arrays, or for an (N, d) array and a (d,) vector."""
    out = a[..., 0] * b[..., 0]
    for j in range(1, a.shape[-1]):
        out = out + a[..., j] * b[..., j]
    return out


def run_positions(start: np.ndarray, length: np.ndarray) -> np.ndarray:
    """The positions ``start[i], ..., start[i] + length[i] - 1`` of every run, run after run:
    ``np.concatenate([np.arange(s, s + n) for s, n in zip(start, length)])`` in one pass.

    Args:
        start, length: (R,) int64, lengths >= 0.

    Returns:
        (sum of lengths,) int64.
    """
    start = np.asarray(start, dtype=np.int64).ravel()
    length = np.asarray(length, dtype=np.int64).ravel()
    return np.repeat(start - (np.cumsum(length) - length), length) + np.arange(int(length.sum()), dtype=np.int64)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` over a last axis of 3 (broadcast), written out: NumPy's own formula, so the
    same bits, without its axis moves (a third of its time on the planner's small batches)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)
