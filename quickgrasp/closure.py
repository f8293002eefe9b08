"""Force-closure tests: Nguyen's two-contact test, the convex-hull test and the paper's SVD rule."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from quickgrasp.contact import grasp_matrix, primitive_wrenches
from quickgrasp.errors import ConfigError
from quickgrasp.nnls import nnls_batch
from quickgrasp.quality import antipodal_inside

__all__ = ["nguyen", "hull", "least_friction", "svd_rule", "hull_margin", "positively_spans"]


def nguyen(points: npt.ArrayLike, inward_normals: npt.ArrayLike, *, friction: float = 0.5) -> np.ndarray:
    """Nguyen (1988): two frictional contacts form a force-closure grasp when the line
    between them lies inside both friction cones (for soft fingers in 3-D; hard point
    contacts still cannot resist spin about that line).

    Args:
        points: (..., 2, 3) contact points [m]; inward_normals: (..., 2, 3) unit normals.

    Returns:
        (...,) bool.
    """
    return antipodal_inside(points, inward_normals, float(np.arctan(friction)))


def positively_spans(wrenches: npt.ArrayLike, *, tol: float = 1e-9) -> bool:
    """True when the columns of ``wrenches`` (6, E) positively span R^6: the origin lies
    strictly inside their convex hull, so the grasp is force closure.

    ``W`` positively spans R^6 iff ``rank(W) = 6`` and some ``lam > 0`` has ``W lam = 0``;
    the latter holds iff ``-W 1`` lies in the cone of W (then ``lam = mu + 1`` with
    ``W mu = -W 1``, ``mu >= 0``), which one small NNLS decides.
    """
    return bool(_positively_span(np.asarray(wrenches, dtype=float)[None], tol)[0])


def hull_margin(wrenches: npt.ArrayLike) -> float:
    """How strictly the origin lies inside the convex hull of the wrench columns.

    Solves ``max t  s.t.  W lam = 0, sum(lam) = 1, lam_i >= t`` (an LP, slower than
    :func:`positively_spans`; kept as its reference). A positive optimum with
    ``rank(W) = 6`` means force closure.

    Args:
        wrenches: (6, E) primitive wrenches.

    Returns:
        t* (> 0 inside, <= 0 on the boundary or outside); -inf when W is rank-deficient.
    """
    from scipy.optimize import linprog  # local: the LP reference, not the planner's path

    w = np.asarray(wrenches, dtype=float)
    if np.linalg.matrix_rank(w, tol=1e-9 * max(1.0, np.abs(w).max())) < 6:
        return -np.inf
    e = w.shape[1]
    c = np.zeros(e + 1)
    c[-1] = -1.0
    a_eq = np.zeros((7, e + 1))
    a_eq[:6, :e] = w
    a_eq[6, :e] = 1.0
    b_eq = np.zeros(7)
    b_eq[6] = 1.0
    a_ub = np.hstack([-np.eye(e), np.ones((e, 1))])  # t - lam_i <= 0
    res = linprog(
        c, A_ub=a_ub, b_ub=np.zeros(e), A_eq=a_eq, b_eq=b_eq, bounds=[(0, None)] * e + [(None, None)], method="highs"
    )
    if res.status != 0:
        return -np.inf
    return float(res.x[-1])


def hull(
    points: npt.ArrayLike,
    inward_normals: npt.ArrayLike,
    *,
    com: npt.ArrayLike = (0, 0, 0),
    model: str = "point",
    friction: float = 0.5,
    torsion: float = 0.005,
    facets: int = 8,
    torque_length: float = 1.0,
) -> np.ndarray:
    """General test: the origin lies strictly inside the convex hull of the linearised
    contact wrenches (any number of contacts, point or soft-finger).

    Args:
        points, inward_normals: (..., k, 3).

    Returns:
        (...,) bool.
    """
    w = primitive_wrenches(
        points,
        inward_normals,
        com=com,
        model=model,
        friction=friction,
        torsion=torsion,
        facets=facets,
        torque_length=torque_length,
    )
    return _positively_span(w.reshape((-1,) + w.shape[-2:])).reshape(w.shape[:-2])


def least_friction(
    points: npt.ArrayLike,
    inward_normals: npt.ArrayLike,
    frictions: npt.ArrayLike,
    *,
    com: npt.ArrayLike = (0, 0, 0),
    model: str = "point",
    torsion: float = 0.005,
    facets: int = 8,
    torque_length: float = 1.0,
) -> np.ndarray:
    """The least of the ascending friction coefficients ``frictions`` at which :func:`hull`
    calls the contacts force closure, as an index (``len(frictions)`` where none does).

    With ``facets >= 2`` the pyramids at a smaller coefficient lie inside those at a larger one,
    so the verdict is monotone in the coefficient and a bisection decides it; and for any
    coefficient > 0 the wrenches span the same space (each contact's edges are the same linear
    map of those at 1), so the rank is checked once.

    Args:
        points, inward_normals: (..., k, 3).
        frictions: (L,) ascending coefficients > 0.
        facets: edges of each pyramid, >= 2.

    Returns:
        (...,) int64 in [0, L].
    """
    mus = np.asarray(frictions, dtype=float)
    if mus.ndim != 1 or len(mus) == 0 or not (mus > 0).all() or (np.diff(mus) <= 0).any():
        raise ConfigError(f"frictions must be ascending coefficients > 0, got {frictions!r}")
    if facets < 2:
        raise ConfigError(f"facets must be >= 2 for a verdict monotone in the friction, got {facets}")
    p = np.asarray(points, dtype=float)
    n = np.asarray(inward_normals, dtype=float)
    shape = p.shape[:-2]
    p, n = p.reshape((-1,) + p.shape[-2:]), n.reshape((-1,) + n.shape[-2:])

    def wrenches(rows: np.ndarray | slice, friction: float | np.ndarray) -> np.ndarray:
        return primitive_wrenches(
            p[rows],
            n[rows],
            com=com,
            model=model,
            friction=friction,
            torsion=torsion,
            facets=facets,
            torque_length=torque_length,
        )

    out = np.full(len(p), len(mus), dtype=np.int64)
    top = _positively_span(wrenches(slice(None), float(mus[-1])))
    # Bisection on [lo, hi]: closure at hi is known, at lo - 1 it is not.
    lo = np.zeros(len(p), dtype=np.int64)
    hi = np.full(len(p), len(mus) - 1, dtype=np.int64)
    live = np.flatnonzero(top & (lo < hi))
    while len(live):
        mid = (lo[live] + hi[live]) // 2
        holds = _in_cone(wrenches(live, mus[mid]))
        hi[live[holds]] = mid[holds]
        lo[live[~holds]] = mid[~holds] + 1
        live = live[lo[live] < hi[live]]
    out[top] = hi[top]
    return out.reshape(shape)


def _positively_span(w: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """:func:`positively_spans` for a (B, 6, E) stack, its NNLS problems solved together."""
    if len(w) == 0:
        return np.zeros(0, dtype=bool)
    # The cone test first (each row's NNLS on its own), the rank (an SVD each) only where it passes.
    out = _in_cone(w, tol)
    if out.any():
        scale = np.maximum(1.0, np.abs(w).max(axis=(1, 2)))
        out[out] = np.linalg.matrix_rank(w[out], tol=1e-9 * scale[out]) == 6
    return out


def _in_cone(w: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """(B,) bool for a (B, 6, E) stack: ``-W 1`` lies in the cone of W's columns (one NNLS each)."""
    scale = np.maximum(1.0, np.abs(w).max(axis=(1, 2)))
    _, rnorm = nnls_batch(w, -w.sum(axis=2))
    return rnorm <= tol * scale * np.sqrt(w.shape[2])


def svd_rule(
    points: npt.ArrayLike,
    inward_normals: npt.ArrayLike,
    *,
    com: npt.ArrayLike = (0, 0, 0),
    model: str = "point",
    threshold: float = 0.01,
) -> np.ndarray:
    """The paper's rule (§III-A): all six singular values of G (paper units, metres)
    exceed ``threshold``. It ignores friction, so it is a rank test, not force closure:
    with two hard point contacts G has rank 5 and the rule never passes.

    Returns:
        (...,) bool.
    """
    g = grasp_matrix(points, inward_normals, com=com, model=model)
    s = np.linalg.svd(g, compute_uv=False)
    return (s.shape[-1] >= 6) & np.all(s[..., :6] > threshold, axis=-1)
