"""Symmetric 3x3 eigenproblems by cyclic Jacobi: a plane's normal, a neighbourhood's PCA.

The compiled kernels (``quickgrasp/_native.c``: the local PCA of :mod:`quickgrasp.cloud`, the
running plane of :mod:`quickgrasp.segment`) solve their 3x3 eigenproblems this way, and these
are their twins, operation for operation: plain Python floats for one matrix at a time, NumPy
arrays for a stack (elementwise IEEE arithmetic in both, no fused multiply-adds, like the C
compiled with ``-ffp-contract=off``), so either path gives the same bits. LAPACK's ``eigh``
would not: its answer depends on the library build.

Each sweep rotates away the entries (0, 1), (0, 2), (1, 2) in turn; the sweeps stop once the
squared off-diagonal norm is at most ``JACOBI_TOL`` times the diagonal's (the off-diagonal
entries are then 1e-16 of the diagonal: converged to rounding). Jacobi converges
quadratically: a 3x3 matrix takes 3 - 5 sweeps.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["JACOBI_SWEEPS", "JACOBI_TOL", "least_axis", "local_pca"]

#: Most sweeps (never reached: a 3x3 matrix converges in 3 - 5).
JACOBI_SWEEPS = 32
#: Stop when (off-diagonal norm)^2 <= JACOBI_TOL * (diagonal norm)^2.
JACOBI_TOL = 1e-32
_PAIRS = ((0, 1), (0, 2), (1, 2))


def _rotate(a: list[list[float]], v: list[list[float]], p: int, q: int) -> None:
    """The Jacobi rotation that zeroes ``a[p][q]``, applied to ``a`` and to the columns of ``v``."""
    apq = a[p][q]
    if apq == 0.0:
        return
    theta = (a[q][q] - a[p][p]) / (2.0 * apq)
    t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
    if theta < 0.0:
        t = -t
    c = 1.0 / math.sqrt(t * t + 1.0)
    s = t * c
    r = 3 - p - q
    arp, arq = a[r][p], a[r][q]
    a[r][p] = a[p][r] = c * arp - s * arq
    a[r][q] = a[q][r] = s * arp + c * arq
    a[p][p] = a[p][p] - t * apq
    a[q][q] = a[q][q] + t * apq
    a[p][q] = a[q][p] = 0.0
    for r in range(3):
        vrp, vrq = v[r][p], v[r][q]
        v[r][p] = c * vrp - s * vrq
        v[r][q] = s * vrp + c * vrq


def least_axis(xx: float, xy: float, xz: float, yy: float, yz: float, zz: float) -> tuple[float, float, float]:
    """The unit eigenvector of the least eigenvalue of the symmetric matrix with these entries
    (equal eigenvalues: the lower axis): the normal of a plane fit to points of that covariance."""
    a = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
    v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    for _ in range(JACOBI_SWEEPS):
        off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2]
        diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2]
        if off <= JACOBI_TOL * diag:
            break
        for p, q in _PAIRS:
            _rotate(a, v, p, q)
    j = 0
    if a[1][1] < a[j][j]:
        j = 1
    if a[2][2] < a[j][j]:
        j = 2
    return v[0][j], v[1][j], v[2][j]


def _jacobi_stack(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (N, 3) (the final diagonal, in no order) and eigenvectors (N, 3, 3) (columns)
    of a stack of symmetric matrices (N, 3, 3); each matrix stops at its own sweep."""
    a = a.copy()
    n = len(a)
    v = np.zeros((n, 3, 3))
    v[:, [0, 1, 2], [0, 1, 2]] = 1.0
    active = np.ones(n, dtype=bool)
    with np.errstate(over="ignore"):  # theta^2 overflows for a negligible a[p][q]: then t = 0
        for _ in range(JACOBI_SWEEPS):
            off = a[:, 0, 1] * a[:, 0, 1] + a[:, 0, 2] * a[:, 0, 2] + a[:, 1, 2] * a[:, 1, 2]
            diag = a[:, 0, 0] * a[:, 0, 0] + a[:, 1, 1] * a[:, 1, 1] + a[:, 2, 2] * a[:, 2, 2]
            active &= ~(off <= JACOBI_TOL * diag)
            if not active.any():
                break
            for p, q in _PAIRS:
                ix = np.flatnonzero(active & (a[:, p, q] != 0.0))
                if len(ix) == 0:
                    continue
                m, w = a[ix], v[ix]
                apq = m[:, p, q]
                theta = (m[:, q, q] - m[:, p, p]) / (2.0 * apq)
                t = 1.0 / (np.abs(theta) + np.sqrt(theta * theta + 1.0))
                t = np.where(theta < 0.0, -t, t)
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                r = 3 - p - q
                arp, arq = m[:, r, p].copy(), m[:, r, q].copy()
                m[:, r, p] = m[:, p, r] = c * arp - s * arq
                m[:, r, q] = m[:, q, r] = s * arp + c * arq
                m[:, p, p] = m[:, p, p] - t * apq
                m[:, q, q] = m[:, q, q] + t * apq
                m[:, p, q] = m[:, q, p] = 0.0
                vrp, vrq = w[:, :, p].copy(), w[:, :, q].copy()
                w[:, :, p] = c[:, None] * vrp - s[:, None] * vrq
                w[:, :, q] = s[:, None] * vrp + c[:, None] * vrq
                a[ix], v[ix] = m, w
    return a[:, [0, 1, 2], [0, 1, 2]], v


def local_pca(points: np.ndarray, neighbors: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``neighbors`` (usually one per point, its own), over its first ``k``: the
    unit least axis of their covariance (an unoriented normal) and the surface variation
    ``l0 / (l0 + l1 + l2)`` (eigenvalues clipped at 0, added least first; 0 where all are 0).
    Mean and products are summed in neighbour order.

    Args:
        points: (N, 3) float64.
        neighbors: (n, >= k) int64 neighbour numbers into ``points`` (a point's own: itself first).

    Returns:
        (n, 3) normals and (n,) curvature.
    """
    nb = points[neighbors[:, :k]]  # (N, k, 3)
    mean = np.zeros((len(neighbors), 3))
    for j in range(k):
        mean = mean + nb[:, j]
    mean = mean / k
    d = nb - mean[:, None]
    sums = [np.zeros(len(neighbors)) for _ in range(6)]
    entries = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
    for j in range(k):
        for e, (r, c) in enumerate(entries):
            sums[e] = sums[e] + d[:, j, r] * d[:, j, c]
    cov = np.empty((len(neighbors), 3, 3))
    for e, (r, c) in enumerate(entries):
        cov[:, r, c] = cov[:, c, r] = sums[e] / k
    evals, evecs = _jacobi_stack(cov)
    # The least eigenvalue's column (equal ones: the lower), as the compiled twin picks it.
    j0 = np.zeros(len(neighbors), dtype=np.int64)
    j0 = np.where(evals[:, 1] < evals[np.arange(len(neighbors)), j0], 1, j0)
    j0 = np.where(evals[:, 2] < evals[np.arange(len(neighbors)), j0], 2, j0)
    rows = np.arange(len(neighbors))
    normals = evecs[rows, :, j0]
    clipped = np.where(evals > 0.0, evals, 0.0)
    e0 = clipped[rows, j0]
    total = e0
    for r in range(3):
        total = total + np.where(j0 == r, 0.0, clipped[:, r])
    curvature = np.where(total > 0.0, e0 / np.where(total > 0.0, total, 1.0), 0.0)
    return normals, curvature
