"""Stability cost (paper §II-D): how well a grasp balances pseudo-forces at the centre of mass."""

from __future__ import annotations

import itertools

import numpy as np
import numpy.typing as npt

from quickgrasp.config import COSTS
from quickgrasp.contact import grasp_matrix, primitive_wrenches
from quickgrasp.errors import ConfigError
from quickgrasp.nnls import nnls, nnls_batch

__all__ = [
    "AXES",
    "OCTANTS",
    "residuals_nnls",
    "residual_exact",
    "residuals",
    "antipodal_inside",
    "grip_load",
    "stability_cost",
]

#: The six signed unit axes; every octant is spanned by three of them.
AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
#: (8, 3) indices into AXES: octant (sx, sy, sz) uses axes sx*x, sy*y, sz*z.
OCTANTS = np.array(
    [
        [0 if sx > 0 else 1, 2 if sy > 0 else 3, 4 if sz > 0 else 5]
        for sx, sy, sz in itertools.product((1, -1), repeat=3)
    ]
)


def residuals_nnls(wrenches: npt.ArrayLike, *, magnitude: float = 1.0) -> np.ndarray:
    """Normalised residuals of balancing each signed-axis pseudo-force.

    For the pure force ``F = magnitude * a`` at the centre of mass (zero torque) the
    residual is ``min_{lambda >= 0} ||W lambda + F||^2 / ||F||^2``: 0 when the grasp can
    balance it, 1 when it cannot push against it at all. With a linearised cone this
    is a non-negative least-squares problem (Lawson-Hanson, :func:`quickgrasp.nnls.nnls`).

    At the optimum the cone projection gives ``||G f*||^2 - ||F||^2 = -residual``, so the
    paper's term ``f^T G^T G f - F^T F`` is the residual with its sign flipped.

    Args:
        wrenches: (..., 6, E) primitive wrenches (see :func:`primitive_wrenches`).
        magnitude: pseudo-force magnitude [N].

    Returns:
        (..., 6) float64 residuals in [0, 1], one per entry of :data:`AXES`.
    """
    w = np.asarray(wrenches, dtype=float)
    batch = w.shape[:-2]
    flat = w.reshape((-1,) + w.shape[-2:])
    # One problem per grasp and axis: the grasp's wrenches against -magnitude * axis.
    mats = np.repeat(flat, len(AXES), axis=0)
    target = np.zeros((len(mats), 6))
    target[:, :3] = -magnitude * np.tile(AXES, (flat.shape[0], 1))
    _, rnorm = nnls_batch(mats, target)
    out = (rnorm * rnorm / (magnitude * magnitude)).reshape(flat.shape[0], len(AXES))
    return out.reshape(batch + (len(AXES),))


def residual_exact(
    points: npt.ArrayLike,
    inward_normals: npt.ArrayLike,
    force: npt.ArrayLike,
    *,
    com: npt.ArrayLike = (0, 0, 0),
    model: str = "point",
    friction: float = 0.5,
    torsion: float = 0.005,
    torque_length: float = 1.0,
) -> float:
    """Reference residual on the exact (quadratic) friction cone, solved with SLSQP.

    Slow; used to check :func:`residuals_nnls`. Same normalisation: ``||G f + F||^2 / ||F||^2``.
    """
    from scipy.optimize import minimize  # local: a slow reference, not the planner's path

    g = grasp_matrix(points, inward_normals, com=com, model=model, torque_length=torque_length)
    m = 4 if model == "soft" else 3
    k = g.shape[1] // m
    target = np.zeros(6)
    target[:3] = np.asarray(force, dtype=float)
    norm2 = float(target @ target)

    def objective(f: np.ndarray) -> float:
        r = g @ f + target
        return float(r @ r)

    def gradient(f: np.ndarray) -> np.ndarray:
        return 2.0 * g.T @ (g @ f + target)

    cons = []
    for c in range(k):
        s = c * m

        def cone(f: np.ndarray, s: int = s) -> float:
            # mu^2 fn^2 - |ft|^2 >= 0 with fn >= 0 (below) is the exact Coulomb cone.
            return friction**2 * f[s + 2] ** 2 - f[s] ** 2 - f[s + 1] ** 2

        cons.append({"type": "ineq", "fun": cone})
        cons.append({"type": "ineq", "fun": lambda f, s=s: f[s + 2]})
        if model == "soft":
            cons.append({"type": "ineq", "fun": lambda f, s=s: torsion * f[s + 2] - f[s + 3]})
            cons.append({"type": "ineq", "fun": lambda f, s=s: torsion * f[s + 2] + f[s + 3]})
    best = np.inf
    # SLSQP is local on this non-smooth problem: start from rest, from a squeeze, and
    # from the linearised (inscribed, so feasible) NNLS optimum, which it can only improve.
    facets = 16
    angles = 2.0 * np.pi * np.arange(facets) / facets
    edges = np.stack([friction * np.cos(angles), friction * np.sin(angles), np.ones(facets)])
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
    lam, _ = nnls(w, -target)
    warm = np.zeros(g.shape[1])
    per = facets * (2 if model == "soft" else 1)
    for c in range(k):
        lc = lam[c * per : (c + 1) * per]
        if model == "soft":
            warm[c * m : c * m + 3] = edges @ (lc[:facets] + lc[facets:])
            warm[c * m + 3] = torsion * (lc[:facets].sum() - lc[facets:].sum())
        else:
            warm[c * m : c * m + 3] = edges @ lc
    starts = [np.zeros(g.shape[1]), warm]
    squeeze = np.zeros(g.shape[1])
    squeeze[2::m] = np.sqrt(norm2)
    starts.append(squeeze)
    for x0 in starts:
        res = minimize(
            objective, x0, jac=gradient, constraints=cons, method="SLSQP", options={"ftol": 1e-12, "maxiter": 500}
        )
        if res.success or res.status == 9:
            f = res.x.copy()
            f[2::m] = np.maximum(f[2::m], 0.0)
            best = min(best, objective(f))
    return best / norm2


def stability_cost(residuals: npt.ArrayLike, cost: str = "sum") -> np.ndarray:
    """Combine the six axis residuals into one cost per grasp (lower is better).

    ``"paper"``: the paper's ``sum over the 8 octants of the product over its 3 axes``;
    ``"sum"``: the mean of the 24 octant terms, i.e. of the six residuals;
    ``"max"``: the worst residual.

    Args:
        residuals: (..., 6) from :func:`residuals_nnls`.

    Returns:
        (...,) float64.
    """
    r = np.asarray(residuals, dtype=float)
    if cost == "paper":
        return np.prod(r[..., OCTANTS], axis=-1).sum(axis=-1)
    if cost == "sum":
        return r.mean(axis=-1)
    if cost == "max":
        return r.max(axis=-1)
    raise ConfigError(f"unknown cost {cost!r}; use one of {COSTS}")


def _span_residuals(w: np.ndarray, magnitude: float) -> np.ndarray:
    """Residuals when the contact set reaches every wrench in the span of ``w``:
    the squared distance of each pseudo-force to that span (batched SVD)."""
    u, s, _ = np.linalg.svd(w, full_matrices=False)  # (B, 6, r)
    tol = s[..., :1] * 1e-9 + 1e-12
    u = u * (s[..., None, :] > tol[..., None, :])
    forces = np.zeros((6, len(AXES)))
    forces[:3] = AXES.T * magnitude  # (6, 6) columns are F_w
    proj = u @ (np.swapaxes(u, -1, -2) @ forces)  # (B, 6, 6)
    diff = forces - proj
    return np.einsum("bij,bij->bj", diff, diff) / magnitude**2


def antipodal_inside(points: npt.ArrayLike, inward_normals: npt.ArrayLike, half_angle: float) -> np.ndarray:
    """Nguyen's two-contact condition: the contact line lies inside both cones.

    Args:
        points, inward_normals: (..., 2, 3).
        half_angle: cone half-angle [rad] (``atan(mu)`` for the exact cone).

    Returns:
        (...,) bool.
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(inward_normals, dtype=float)
    line = p[..., 1, :] - p[..., 0, :]
    line /= np.maximum(np.linalg.norm(line, axis=-1, keepdims=True), 1e-15)
    cos = np.cos(half_angle)
    return (np.sum(n[..., 0, :] * line, axis=-1) > cos) & (np.sum(-n[..., 1, :] * line, axis=-1) > cos)


def residuals(
    points: npt.ArrayLike,
    inward_normals: npt.ArrayLike,
    *,
    com: npt.ArrayLike,
    model: str = "point",
    friction: float = 0.5,
    torsion: float = 0.005,
    facets: int = 8,
    torque_length: float = 1.0,
    magnitude: float = 1.0,
) -> np.ndarray:
    """Axis residuals (..., 6) of two- or three-contact grasps, vectorised.

    Same numbers as :func:`residuals_nnls` on the linearised cone. Where the contact
    line lies strictly inside both linearised cones (a squeeze can make any tangential
    force, so the reachable wrenches are a linear subspace), the residual is the
    distance to that subspace and one batched SVD gives it; the remaining grasps go
    through NNLS one by one.

    Args:
        points, inward_normals: (..., k, 3) contact points [m] and inward unit normals.
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(inward_normals, dtype=float)
    batch = p.shape[:-2]
    p = p.reshape((-1,) + p.shape[-2:])
    n = n.reshape((-1,) + n.shape[-2:])
    w = primitive_wrenches(
        p, n, com=com, model=model, friction=friction, torsion=torsion, facets=facets, torque_length=torque_length
    )
    out = np.empty((p.shape[0], len(AXES)))
    # Inscribed pyramid: its smallest angular radius is atan(mu cos(pi / facets)).
    half = np.arctan(friction * np.cos(np.pi / facets)) - 1e-6
    if p.shape[-2] == 2:
        inside = antipodal_inside(p, n, half)
        if inside.any():
            out[inside] = _span_residuals(w[inside], magnitude)
    elif p.shape[-2] == 3:
        # Pinch: finger A squeezes B and C. When both lines A-B and A-C lie strictly
        # inside the cones, each squeeze reaches a 5-D wrench subspace; two different
        # ones add up to all of R^6, so every pseudo-force is balanced.
        inside = antipodal_inside(p[:, [0, 1]], n[:, [0, 1]], half) & antipodal_inside(p[:, [0, 2]], n[:, [0, 2]], half)
        inside &= np.linalg.matrix_rank(w) == 6
        out[inside] = 0.0
    else:
        inside = np.zeros(p.shape[0], dtype=bool)
    if (~inside).any():
        out[~inside] = residuals_nnls(w[~inside], magnitude=magnitude)
    out = np.clip(out, 0.0, 1.0)
    out[out < 1e-12] = 0.0  # round-off of an exactly balanced force, not a residual
    return out.reshape(batch + (len(AXES),))


def grip_load(
    points: npt.ArrayLike,
    com: npt.ArrayLike,
    up: npt.ArrayLike,
    friction: float,
    torsion: float,
    spacing: float = 0.0,
) -> np.ndarray:
    """Squeeze force two soft pads (or a pinch) need to lift the object, per unit of its weight.

    The weight acts at ``com`` along ``-up``; about the grasp centre ``m`` (the contacts'
    midpoint) it is a force and the torque ``tau = (com - m) x (-up)`` per unit weight. With
    a squeeze force F on each pad: friction carries the weight, ``2 mu F >= 1``; the pads'
    torsional friction carries the torque about the closing line, ``2 torsion F >=
    |tau . l|``; opposite tangential forces ``w`` apart carry the torque about the axes
    across it, ``mu F w >= |tau - (tau . l) l|``. F is the largest of the three (a lower
    bound: the three share each pad's friction). A closing line through the COM's vertical
    needs ``1 / (2 mu)``; one 0.1 m beside it, along a handle, ``0.1 / (2 torsion)`` (10 with a
    5 mm torsional coefficient): the grasp turns in the pads unless squeezed ten times harder.

    A pinch (``spacing > 0``): finger A presses with F at the first contact, fingers B and C
    with F / 2 each, ``spacing`` apart at the second. Their opposite tangential forces, up to
    ``mu F / 2`` each, add a couple ``mu F spacing / 2`` about the closing line: ``(2 torsion +
    mu spacing / 2) F >= |tau . l|``. 0.1 m beside the COM, a 45 mm pinch with mu 0.5 needs
    ``0.1 / (2 torsion + mu spacing / 2) = 4.7`` (2.1 times less than two pads). Across the line
    it holds what two pads hold: pressing B harder than C turns the object about the axis across
    the line and the B-C axis, the approach, which on a level pinch from above is not where the
    weight's torque across the line points.

    Args:
        points: (..., 2, 3) contact points [m] (a pinch: finger A and the centre of B and C).
        com: (3,) centre of mass [m]. up: (3,) unit vector against gravity.
        friction: Coulomb coefficient mu. torsion: torsional coefficient [m] (torque limit
            = torsion x normal force, at every finger).
        spacing: a pinch's B-C spacing [m]; 0: two pads.

    Returns:
        (...,) float64 >= 1 / (2 mu), dimensionless.
    """
    p = np.asarray(points, dtype=float)
    line = p[..., 1, :] - p[..., 0, :]
    width = np.linalg.norm(line, axis=-1)
    line = line / np.maximum(width, 1e-15)[..., None]
    tau = np.cross(np.asarray(com, dtype=float) - p.mean(axis=-2), -np.asarray(up, dtype=float))
    about_line = np.einsum("...j,...j->...", tau, line)
    across = np.linalg.norm(tau - about_line[..., None] * line, axis=-1)
    return np.maximum.reduce(
        [
            np.full(width.shape, 0.5 / friction),
            np.abs(about_line) / (2.0 * max(torsion, 1e-12) + 0.5 * friction * spacing),
            across / (friction * np.maximum(width, 1e-15)),
        ]
    )
