"""Seeded point clouds of analytic shapes (box, cylinder, sphere, ellipsoid), centred at the origin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quickgrasp.errors import InputError

__all__ = ["ShapeCloud", "box", "cylinder", "sphere", "ellipsoid"]


@dataclass(frozen=True)
class ShapeCloud:
    """Samples of an analytic surface: ``points`` (N, 3) [m], outward unit ``normals`` (N, 3),
    and ``distance(q)``, the exact (or, for the ellipsoid, first-order) distance of
    query points to the surface [m]."""

    name: str
    params: tuple[float, ...]
    points: np.ndarray
    normals: np.ndarray

    def distance(self, q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if self.name == "box":
            h = np.asarray(self.params) / 2
            d = np.abs(q) - h
            outside = np.linalg.norm(np.maximum(d, 0), axis=1)
            inside = np.minimum(d.max(axis=1), 0)
            return np.abs(outside + inside)
        if self.name == "cylinder":
            r, height = self.params
            dr = np.hypot(q[:, 0], q[:, 1]) - r
            dz = np.abs(q[:, 2]) - height / 2
            outside = np.hypot(np.maximum(dr, 0), np.maximum(dz, 0))
            return np.abs(outside + np.minimum(np.maximum(dr, dz), 0))
        if self.name == "sphere":
            return np.abs(np.linalg.norm(q, axis=1) - self.params[0])
        a = np.asarray(self.params)
        f = np.sum((q / a) ** 2, axis=1) - 1.0
        grad = np.linalg.norm(2 * q / a**2, axis=1)
        return np.abs(f) / np.maximum(grad, 1e-12)


def _check(name: str, values: tuple[float, ...]) -> None:
    if not all(np.isfinite(v) and v > 0 for v in values):
        raise InputError(f"{name} dimensions must be positive metres, got {values}")


def _noisy(points: np.ndarray, normals: np.ndarray, noise: float, rng: np.random.Generator) -> np.ndarray:
    if noise > 0:
        points = points + rng.normal(0.0, noise, size=(len(points), 1)) * normals
    return points


def box(
    size: tuple[float, float, float] = (0.06, 0.05, 0.12),
    *,
    n: int = 6000,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> ShapeCloud:
    """Uniform samples of a box's six faces; ``size`` = full edge lengths (x, y, z) [m]."""
    edges = tuple(float(s) for s in size)
    _check("box", edges)
    rng = rng if rng is not None else np.random.default_rng(0)
    sx, sy, sz = edges
    areas = np.array([sy * sz, sy * sz, sx * sz, sx * sz, sx * sy, sx * sy])
    face = rng.choice(6, size=n, p=areas / areas.sum())
    u = rng.random((n, 2)) - 0.5
    pts = np.zeros((n, 3))
    nrm = np.zeros((n, 3))
    for f in range(6):
        m = face == f
        axis, sign = f // 2, 1.0 if f % 2 == 0 else -1.0
        others = [a for a in range(3) if a != axis]
        pts[m, axis] = sign * edges[axis] / 2
        pts[m, others[0]] = u[m, 0] * edges[others[0]]
        pts[m, others[1]] = u[m, 1] * edges[others[1]]
        nrm[m, axis] = sign
    return ShapeCloud("box", edges, _noisy(pts, nrm, noise, rng), nrm)


def cylinder(
    radius: float = 0.033,
    height: float = 0.2,
    *,
    n: int = 6000,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> ShapeCloud:
    """Uniform samples of a closed cylinder along z [m]."""
    _check("cylinder", (radius, height))
    rng = rng if rng is not None else np.random.default_rng(0)
    side, cap = 2 * np.pi * radius * height, np.pi * radius**2
    part = rng.choice(3, size=n, p=np.array([side, cap, cap]) / (side + 2 * cap))
    pts = np.zeros((n, 3))
    nrm = np.zeros((n, 3))
    theta = rng.random(n) * 2 * np.pi
    s = part == 0
    pts[s] = np.c_[radius * np.cos(theta[s]), radius * np.sin(theta[s]), (rng.random(s.sum()) - 0.5) * height]
    nrm[s] = np.c_[np.cos(theta[s]), np.sin(theta[s]), np.zeros(s.sum())]
    for p, sign in ((1, 1.0), (2, -1.0)):
        c = part == p
        r = radius * np.sqrt(rng.random(c.sum()))
        pts[c] = np.c_[r * np.cos(theta[c]), r * np.sin(theta[c]), np.full(c.sum(), sign * height / 2)]
        nrm[c, 2] = sign
    return ShapeCloud("cylinder", (float(radius), float(height)), _noisy(pts, nrm, noise, rng), nrm)


def sphere(
    radius: float = 0.033, *, n: int = 6000, noise: float = 0.0, rng: np.random.Generator | None = None
) -> ShapeCloud:
    """Uniform samples of a sphere [m]."""
    _check("sphere", (radius,))
    rng = rng if rng is not None else np.random.default_rng(0)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return ShapeCloud("sphere", (float(radius),), _noisy(radius * v, v, noise, rng), v)


def ellipsoid(
    semi_axes: tuple[float, float, float] = (0.035, 0.025, 0.045),
    *,
    n: int = 6000,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> ShapeCloud:
    """Area-uniform samples of an ellipsoid (rejection on the surface-area element) [m]."""
    a = np.asarray(semi_axes, dtype=float)
    _check("ellipsoid", tuple(a))
    rng = rng if rng is not None else np.random.default_rng(0)
    chunks = []
    got = 0
    g_max = a.max() / a.min()
    while got < n:
        v = rng.normal(size=(2 * n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        # Area element of x = a * v relative to the sphere: |grad| scaled, bounded by g_max.
        g = np.linalg.norm(v / a, axis=1) * np.prod(a) / a.min() ** 2 / a.max()
        keep = rng.random(2 * n) * g_max < g * (a.max() / a.min())
        chunks.append(v[keep])
        got += int(keep.sum())
    v = np.concatenate(chunks)[:n]
    pts = v * a
    nrm = pts / a**2
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return ShapeCloud("ellipsoid", tuple(float(x) for x in a), _noisy(pts, nrm, noise, rng), nrm)
