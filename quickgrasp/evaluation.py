"""Robust force closure (paper §III-A, after Dex-Net): P(force closure) under contact perturbations."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from quickgrasp.closure import hull, nguyen, svd_rule
from quickgrasp.errors import ConfigError, InputError
from quickgrasp.mesh import TriangleMesh, sample_surface

__all__ = [
    "CLOSURE_TESTS",
    "EVAL_MODELS",
    "ReferenceSurface",
    "reference_surface",
    "ClosureTest",
    "RobustFC",
    "robust_force_closure",
]

#: Force-closure tests (DESIGN §3): the convex-hull test, the paper's SVD rule, Nguyen's.
CLOSURE_TESTS = ("hull", "svd", "nguyen")
#: Per-contact models the tests apply to every contact ("pinch3" is three "point" contacts).
EVAL_MODELS = ("point", "soft")


@dataclass(frozen=True)
class ReferenceSurface:
    """A dense sample of the true surface that perturbed contacts snap to.

    Attributes:
        points: (N, 3) float64 surface points, object frame [m].
        normals: (N, 3) float64 unit OUTWARD normals (the sampled faces' normals).
    """

    points: np.ndarray
    normals: np.ndarray
    _tree: cKDTree = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = np.ascontiguousarray(self.points, dtype=np.float64)
        n = np.ascontiguousarray(self.normals, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 4:
            raise InputError(f"reference points must be (N>=4, 3), got {p.shape}")
        if n.shape != p.shape:
            raise InputError(f"reference normals {n.shape} must match the points {p.shape}")
        if not (np.isfinite(p).all() and np.isfinite(n).all()):
            raise InputError("reference points and normals must be finite (drop NaN/Inf rows)")
        length = np.linalg.norm(n, axis=1, keepdims=True)
        if not (length > 1e-12).all():
            raise InputError("reference normals must be non-zero (drop degenerate faces)")
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "normals", n / length)
        object.__setattr__(self, "_tree", cKDTree(p))

    @property
    def bbox_diagonal(self) -> float:
        """Length of the axis-aligned bounding-box diagonal [m]."""
        return float(np.linalg.norm(self.points.max(axis=0) - self.points.min(axis=0)))

    def snap(self, query: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest surface sample of each query point.

        Args:
            query: (..., 3) points, object frame [m].

        Returns:
            points (..., 3) [m], INWARD unit normals (..., 3) (minus the outward face
            normal), distances (...,) [m].
        """
        q = np.asarray(query, dtype=np.float64)
        dist, idx = self._tree.query(q.reshape(-1, 3))
        shape = q.shape[:-1]
        return (self.points[idx].reshape(q.shape), -self.normals[idx].reshape(q.shape),
                dist.reshape(shape))


def reference_surface(mesh: TriangleMesh, *, rng: np.random.Generator, n: int = 200_000) -> ReferenceSurface:
    """Sample ``n`` area-weighted points of ``mesh`` with their face normals.

    At the default 200 000 samples the spacing is below 1 mm on every YCB object
    used in Table I (largest surface 0.11 m^2), well under the smallest σ (2 mm).

    Args:
        mesh: the ground-truth surface, faces wound counter-clockwise seen from outside.
        rng: the only source of randomness.
        n: number of samples.
    """
    if n < 4:
        raise ConfigError(f"reference_surface needs n >= 4 samples, got {n}")
    points, normals, _ = sample_surface(mesh, n, rng)
    return ReferenceSurface(points, normals)


@dataclass(frozen=True)
class ClosureTest:
    """Which force-closure test decides one trial, and its contact model.

    Attributes:
        test: "hull" (origin strictly inside the convex hull of the linearised contact
            wrenches, a true force-closure test), "svd" (the paper's rule: all six
            singular values of G above ``svd_threshold``; it ignores friction, so it is
            a rank test) or "nguyen" (two contacts: the contact line inside both
            exact friction cones).
        model: per-contact model, "point" (hard contact with Coulomb friction) or
            "soft" (adds torsion). Two hard point contacts are never force-closure
            under "hull" or "svd" (rank 5); the pinch-3 grasp is three "point" contacts.
        friction: Coulomb coefficient mu.
        torsion: soft-finger torsion coefficient [m].
        facets: edges of the linearised friction cone ("hull").
        svd_threshold: the paper's singular-value threshold ("svd"), in metres-units of G.
    """

    test: str = "hull"
    model: str = "soft"
    friction: float = 0.5
    torsion: float = 0.005
    facets: int = 8
    svd_threshold: float = 0.01

    def __post_init__(self) -> None:
        if self.test not in CLOSURE_TESTS:
            raise ConfigError(f"ClosureTest.test {self.test!r} is unknown; use one of {CLOSURE_TESTS}")
        if self.model not in EVAL_MODELS:
            raise ConfigError(
                f"ClosureTest.model {self.model!r} is unknown; use one of {EVAL_MODELS} "
                "(for the 3-finger pinch pass its three contacts with model 'point')")
        if not self.friction > 0:
            raise ConfigError(f"ClosureTest.friction must be > 0, got {self.friction!r}")
        if self.torsion < 0 or not self.svd_threshold > 0:
            raise ConfigError("ClosureTest.torsion must be >= 0 and svd_threshold > 0")
        if not isinstance(self.facets, int) or self.facets < 3:
            raise ConfigError(f"ClosureTest.facets must be an integer >= 3, got {self.facets!r}")

    @property
    def label(self) -> str:
        """Short name for tables, e.g. ``"hull/soft, mu=0.5"``."""
        return f"{self.test}/{self.model}, mu={self.friction:g}"

    def __call__(self, points: npt.ArrayLike, inward_normals: npt.ArrayLike, *,
                 com: npt.ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
        """Apply the test to grasps of k contacts.

        Args:
            points: (..., k, 3) contact points, object frame [m].
            inward_normals: (..., k, 3) unit normals pointing into the object.
            com: (3,) centre of mass [m].

        Returns:
            (...,) bool.
        """
        p = np.asarray(points, dtype=np.float64)
        n = np.asarray(inward_normals, dtype=np.float64)
        if self.test == "nguyen":
            if p.shape[-2] != 2:
                raise ConfigError(f"the Nguyen test takes two contacts, got {p.shape[-2]}; use 'hull'")
            return nguyen(p, n, friction=self.friction)
        if self.test == "svd":
            return svd_rule(p, n, com=com, model=self.model, threshold=self.svd_threshold)
        return hull(p, n, com=com, model=self.model, friction=self.friction, torsion=self.torsion,
                    facets=self.facets)


@dataclass(frozen=True)
class RobustFC:
    """Outcome of :func:`robust_force_closure`.

    Attributes:
        fraction: share of trials that were force-closure, in [0, 1].
        success: (T,) bool, one per trial.
        snapped: (T, k, 3) the perturbed contacts after snapping, object frame [m].
        sigma: perturbation standard deviation per axis [m].
        test: the closure test's label.
    """

    fraction: float
    success: np.ndarray
    snapped: np.ndarray
    sigma: float
    test: str

    @property
    def trials(self) -> int:
        """Number of perturbation trials."""
        return int(self.success.shape[0])


def robust_force_closure(contacts: npt.ArrayLike, surface: ReferenceSurface, *, sigma: float,
                         rng: np.random.Generator, trials: int = 100,
                         closure: ClosureTest = ClosureTest(),
                         com: npt.ArrayLike = (0.0, 0.0, 0.0)) -> RobustFC:
    """Probability of force closure under contact perturbations (DESIGN §3).

    Every trial adds independent ``N(0, sigma^2 I)`` noise to each of the k planned
    contacts, snaps each to the nearest reference-surface sample, takes that sample's
    normal (inward = minus the outward face normal) and applies ``closure``. At
    ``sigma = 0`` the contacts are only snapped, so the score uses the true normals,
    not the planner's estimates. The noise is drawn as one (T, k, 3) standard-normal
    array scaled by ``sigma``: the same generator state gives the same directions at
    every σ (common random numbers across σ and across planners). On parts thinner than
    about 2σ a contact can snap to the far side; that trial then fails, as in Dex-Net's metric.

    Args:
        contacts: (k, 3) planned contacts, object frame [m] (k = 2, or 3 for pinch-3).
        surface: the ground-truth surface.
        sigma: standard deviation per axis [m], >= 0.
        rng: the only source of randomness.
        trials: number of perturbations T (the paper: 100).
        closure: which test and contact model decides a trial.
        com: (3,) centre of mass [m]; the hull and Nguyen verdicts do not depend on it,
            the SVD rule does.

    Returns:
        :class:`RobustFC`.
    """
    c = np.asarray(contacts, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] < 2:
        raise InputError(f"contacts must be (k>=2, 3) points in metres, got {c.shape}")
    if not np.isfinite(c).all():
        raise InputError("contacts must be finite")
    sigma = float(sigma)
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ConfigError(f"sigma must be a finite length >= 0 [m], got {sigma!r}")
    if not isinstance(trials, (int, np.integer)) or trials < 1:
        raise ConfigError(f"trials must be a positive integer, got {trials!r}")
    noise = rng.standard_normal((int(trials),) + c.shape)
    _, idx = surface._tree.query((c[None] + sigma * noise).reshape(-1, 3))
    idx = idx.reshape(int(trials), c.shape[0])
    # Trials that snap to the same samples are the same grasp: test each distinct one once.
    unique, inverse = np.unique(idx, axis=0, return_inverse=True)
    verdict = np.asarray(closure(surface.points[unique], -surface.normals[unique], com=com), dtype=bool)
    success = verdict[inverse.reshape(-1)]
    snapped = surface.points[idx]
    return RobustFC(fraction=float(success.mean()), success=success, snapped=snapped,
                    sigma=sigma, test=closure.label)
