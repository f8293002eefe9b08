"""Approximate symmetries of an object's surface, and distances between grasps up to them.

A can's grasps around its axis, or a box's at either end, are the same grasp: which one a
planner picks on a given sample says nothing about its repeatability. :func:`find_symmetry`
tests the surface against its own mirror images across the three principal planes and its
turns about the three principal axes; :func:`symmetric_distance` is the distance between two
points after the best of those symmetries is applied to one of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from quickgrasp.spatial import PointIndex

__all__ = ["Symmetry", "find_symmetry", "symmetric_distance", "SYMMETRY_TOLERANCE"]

#: A mirror image or turn of the surface counts as the surface when its points lie this close
#: to it on average [m]; a scanned box's mirror images lie 1.6-2.1 mm off, an object's
#: asymmetric end (a mustard bottle's cap, a chips can's lid) 2.7 mm or more.
SYMMETRY_TOLERANCE = 0.0025
#: Turns tested about each principal axis [rad] (none a multiple of pi/2, so a box's
#: quarter turn does not pass for a round section).
TURNS = (0.5, 1.2, 2.0, 2.9)


@dataclass(frozen=True)
class Symmetry:
    """Symmetries of a surface in its principal frame.

    Attributes:
        centre: (3,) centroid of the surface sample [m].
        axes: (3, 3) principal axes as columns, smallest spread first.
        mirror: (3,) bool: the plane through ``centre`` normal to axis k maps the surface onto itself.
        round: (3,) bool: every turn about axis k maps the surface onto itself.
    """

    centre: np.ndarray
    axes: np.ndarray
    mirror: np.ndarray
    round: np.ndarray

    @property
    def kind(self) -> str:
        """``"sphere"``, ``"axis"`` (round about one axis), ``"mirror xN"`` or ``"none"``."""
        if self.round.sum() >= 2:
            return "sphere"
        if self.round.any():
            return "axis"
        if self.mirror.any():
            return f"mirror x{int(self.mirror.sum())}"
        return "none"

    @staticmethod
    def none() -> Symmetry:
        """No symmetry: :func:`symmetric_distance` is the plain distance."""
        return Symmetry(np.zeros(3), np.eye(3), np.zeros(3, bool), np.zeros(3, bool))


def _turn(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def find_symmetry(points: npt.ArrayLike, tolerance: float = SYMMETRY_TOLERANCE) -> Symmetry:
    """Mirror planes and round axes of a dense, uniform surface sample (e.g. 20 000 points).

    Each candidate symmetry maps the sample; it holds when the mapped points' mean distance
    to the nearest sample point is at most ``tolerance``. A round axis must hold for every
    turn in :data:`TURNS`.

    Args:
        points: (N, 3) surface samples [m], N >= 10.

    Returns:
        :class:`Symmetry`.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 10:
        raise ValueError(f"find_symmetry needs (N >= 10, 3) points, got shape {pts.shape}")
    centre = pts.mean(axis=0)
    q = pts - centre
    _, axes = np.linalg.eigh(np.cov(q.T))
    index = PointIndex(q)

    def off(mapped: np.ndarray) -> float:
        d, _ = index.query(mapped, k=1)
        return float(np.mean(d))

    mirror = np.array([off(q - 2.0 * np.outer(q @ axes[:, k], axes[:, k])) <= tolerance for k in range(3)])
    round_ = np.array([all(off(q @ _turn(axes[:, k], a).T) <= tolerance for a in TURNS) for k in range(3)])
    return Symmetry(centre=centre, axes=axes, mirror=mirror, round=round_)


def symmetric_distance(symmetry: Symmetry, a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """Distance between points ``a`` and ``b`` [m] after the symmetry that brings ``b``
    nearest ``a``: on a sphere, the difference of their distances to the centre; about a
    round axis, of their heights along it and distances from it; across mirror planes, of
    the absolute coordinates along the mirrored axes.
    """
    u = (np.asarray(a, dtype=float) - symmetry.centre) @ symmetry.axes
    v = (np.asarray(b, dtype=float) - symmetry.centre) @ symmetry.axes
    if symmetry.round.sum() >= 2:
        return float(abs(np.linalg.norm(u) - np.linalg.norm(v)))
    if symmetry.round.any():
        k = int(np.argmax(symmetry.round))
        others = [i for i in range(3) if i != k]
        du = abs(abs(u[k]) - abs(v[k])) if symmetry.mirror[k] else abs(u[k] - v[k])
        dr = abs(np.linalg.norm(u[others]) - np.linalg.norm(v[others]))
        return float(np.hypot(du, dr))
    d = np.where(symmetry.mirror, np.abs(np.abs(u) - np.abs(v)), np.abs(u - v))
    return float(np.linalg.norm(d))
