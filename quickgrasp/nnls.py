"""Non-negative least squares for the planner's small problems (6 rows, tens of columns).

Lawson and Hanson's active-set method (*Solving Least Squares Problems*, 1974, ch. 23):
grow the set of positive variables by the most promising column, solve the unconstrained
problem on that set, and step back along the segment to the last feasible point whenever
the solution leaves the orthant. It terminates in finitely many steps with the exact
optimum. Written here because ``scipy.optimize`` costs 0.3 s to import, six times the
``plan()`` that needs it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from quickgrasp.native import NATIVE

__all__ = ["nnls", "nnls_batch"]


def nnls(a: npt.ArrayLike, b: npt.ArrayLike) -> tuple[np.ndarray, float]:
    """``argmin_{x >= 0} ||A x - b||``: :func:`nnls_batch` for one problem.

    Args:
        a: (m, n) matrix.
        b: (m,) right-hand side.

    Returns:
        ``(x, rnorm)``: (n,) the solution and the residual norm ``||A x - b||``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.shape != (a.shape[0],):
        raise ValueError(f"need a (m, n) matrix and an (m,) vector, got {a.shape} and {b.shape}")
    x, rnorm = nnls_batch(a[None], b[None])
    return x[0], float(rnorm[0])


def _lawson_hanson(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """One problem in NumPy, each subproblem by least squares on the passive columns: the
    fallback of the batched NumPy solver where a passive Gram matrix is singular."""
    n = a.shape[1]
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    scale = max(1.0, float(np.abs(a).max(initial=0.0)) * max(1.0, float(np.abs(b).max(initial=0.0))))
    tol = 10.0 * np.finfo(float).eps * scale * max(a.shape)
    # Each subproblem is solved by least squares on the passive columns (not through
    # A^T A, which would square their condition number).
    at = a.T
    residual = b.copy()
    for _ in range(3 * n):
        w = at @ residual  # the negative gradient
        w[passive] = -np.inf
        j = int(np.argmax(w))
        if w[j] <= tol:
            break
        passive[j] = True
        while True:
            idx = np.flatnonzero(passive)
            z = np.linalg.lstsq(a[:, idx], b, rcond=None)[0]
            if z.min() > 0:
                x[:] = 0.0
                x[idx] = z
                break
            # Step from x toward z only as far as feasibility allows; drop the variables
            # that reach zero.
            xi = x[idx]
            neg = z <= 0
            alpha = float(np.min(xi[neg] / (xi[neg] - z[neg])))
            x[idx] = xi + alpha * (z - xi)
            drop = idx[(x[idx] <= tol) | (neg & (alpha >= 1.0))]
            x[drop] = 0.0
            passive[drop] = False
            if not passive.any():
                break
        residual = b - a @ x
    return x


def nnls_batch(a: npt.ArrayLike, b: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Non-negative least squares for a stack of problems.

    Each problem follows its own Lawson-Hanson path, so its answer does not depend on what
    else is in the stack. Compiled (``quickgrasp/_native.c``: a loop per problem, each
    subproblem by Householder QR) where the package was built with it; otherwise in NumPy,
    all problems stepped together, each subproblem through the passive columns' Gram matrix
    (a stack where one is singular goes problem by problem, by least squares). The two agree
    to round-off (about 1e-14 on the planner's problems).

    Args:
        a: (B, m, n) matrices.
        b: (B, m) right-hand sides.

    Returns:
        ``(x, rnorm)``: (B, n) solutions and (B,) residual norms.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 3 or b.shape != a.shape[:2]:
        raise ValueError(f"need (B, m, n) matrices and (B, m) vectors, got {a.shape} and {b.shape}")
    count, m, n = a.shape
    if count == 0:
        return np.zeros((0, n)), np.zeros(0)
    if NATIVE is not None and m <= 64:
        x = np.zeros((count, n))
        NATIVE.nnls(np.ascontiguousarray(a), np.ascontiguousarray(b), x, count, m, n)
    else:
        try:
            x = _batch(a, b)
        except np.linalg.LinAlgError:
            x = np.stack([_lawson_hanson(ai, bi) for ai, bi in zip(a, b)])
    residual = b - np.einsum("bmn,bn->bm", a, x)
    return x, np.sqrt(np.einsum("bm,bm->b", residual, residual))


def _batch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    count, m, n = a.shape
    at = np.swapaxes(a, 1, 2)
    gram = at @ a  # (B, n, n)
    atb = np.einsum("bnm,bm->bn", at, b)
    scale = np.maximum(1.0, np.abs(a).max(axis=(1, 2)) * np.maximum(1.0, np.abs(b).max(axis=1)))
    tol = 10.0 * np.finfo(float).eps * scale * max(m, n)  # (B,)
    x = np.zeros((count, n))
    passive = np.zeros((count, n), dtype=bool)
    todo = np.arange(count)
    eye = np.eye(n, dtype=bool)
    for _ in range(3 * n):
        w = atb[todo] - np.einsum("bij,bj->bi", gram[todo], x[todo])
        w[passive[todo]] = -np.inf
        j = np.argmax(w, axis=1)
        go = w[np.arange(len(todo)), j] > tol[todo]
        todo, j = todo[go], j[go]
        if len(todo) == 0:
            break
        passive[todo, j] = True
        inner = todo
        while len(inner):
            p = passive[inner]
            # Gram restricted to the passive set, identity elsewhere: z is 0 off the set.
            sub = np.where(p[:, :, None] & p[:, None, :], gram[inner], eye)
            z = np.linalg.solve(sub, np.where(p, atb[inner], 0.0)[..., None])[..., 0]
            bad = p & (z <= 0)
            ok = ~bad.any(axis=1)
            x[inner[ok]] = np.where(p[ok], z[ok], 0.0)
            inner, p, z, bad = inner[~ok], p[~ok], z[~ok], bad[~ok]
            if len(inner) == 0:
                break
            # Step toward z as far as feasibility allows; drop what reaches zero.
            xi = x[inner]
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(bad, xi / (xi - z), np.inf)
            alpha = ratio.min(axis=1)
            xi = xi + alpha[:, None] * (z - xi)
            drop = p & ((xi <= tol[inner, None]) | (bad & (alpha[:, None] >= 1.0)))
            xi[drop | ~p] = 0.0
            x[inner] = xi
            passive[inner] = p & ~drop
            inner = inner[passive[inner].any(axis=1)]
    return x
