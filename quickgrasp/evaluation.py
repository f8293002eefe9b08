"""Robust force closure (paper §III-A, after Dex-Net): P(force closure) under contact perturbations."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from quickgrasp.closure import hull, nguyen, svd_rule
from quickgrasp.contact_models import PER_CONTACT_MODELS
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
    "CONTACT_RULES",
    "Ceiling",
    "best_achievable",
]

#: How a perturbed contact becomes a contact on the true surface: ``"snap"`` (the nearest
#: surface sample, the paper's §III-A) or ``"jaw"`` (the pads close along the perturbed axis and the
#: first surface each meets is its contact, as in Dex-Net).
CONTACT_RULES = ("snap", "jaw")
#: Jaw closing: march step along the axis and the distance to a surface sample that
#: counts as touching [m] (the reference samples are < 1 mm apart).
JAW_STEP = 0.0005
JAW_HIT = 0.001

#: Force-closure tests (README, Evaluation): the convex-hull test, the paper's SVD rule, Nguyen's.
CLOSURE_TESTS = ("hull", "svd", "nguyen")
#: Per-contact models the tests apply to every contact ("pinch3" is three "point" contacts).
EVAL_MODELS = PER_CONTACT_MODELS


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
        """Length of the axis-aligned bounding-box diagonal [m], the same bits under every BLAS:
        summed in Python, not by ``np.linalg.norm``'s dot, which OpenBLAS's kernels for different
        CPU types (``OPENBLAS_CORETYPE``) round 1 ulp apart on some meshes (Table I's relative σ)."""
        dx, dy, dz = (self.points.max(axis=0) - self.points.min(axis=0)).tolist()
        return math.sqrt(dx * dx + dy * dy + dz * dz)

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
        return (self.points[idx].reshape(q.shape), -self.normals[idx].reshape(q.shape), dist.reshape(shape))

    def jaw_contacts(self, contacts: npt.ArrayLike, opening: float) -> tuple[np.ndarray, np.ndarray]:
        """Where closing jaws first meet the surface.

        The closing axis runs from contact 0 to the mean of the others. Each finger moves
        along that axis on the line through its own contact, finger 0 from
        ``-opening / 2`` (from the grasp centre) toward +axis, the others from
        ``+opening / 2`` toward -axis; its contact is the surface sample nearest the first
        point of its path within ``JAW_HIT`` of the surface. On a thin wall that is the outer face.

        Args:
            contacts: (T, k, 3) contacts (e.g. perturbed ones), object frame [m].
            opening: jaw travel, the gripper's full opening [m].

        Returns:
            (T, k) int64 sample indices and (T,) bool: False where a finger met nothing,
            or started inside the object (the object is wider than the opening there).
        """
        c = np.asarray(contacts, dtype=np.float64)
        axis = c[:, 1:].mean(axis=1) - c[:, 0]
        axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-12)
        centre = c.mean(axis=1)
        t = np.arange(-0.5 * opening, 0.5 * opening + 0.5 * JAW_STEP, JAW_STEP)  # (M,)
        along = np.einsum("tkj,tj->tk", centre[:, None] - c, axis)  # (T, k)
        path = c[:, :, None, :] + (along[:, :, None] + t[None, None, :])[..., None] * axis[:, None, None, :]
        dist, idx = self._tree.query(path.reshape(-1, 3), distance_upper_bound=JAW_HIT)
        hit = np.isfinite(dist).reshape(path.shape[:3])  # (T, k, M)
        idx = np.where(np.isfinite(dist), idx, 0).reshape(path.shape[:3])
        m = len(t)
        first = np.where(hit[:, :1].any(axis=2), np.argmax(hit[:, :1], axis=2), m)  # finger 0: from -end
        last = np.where(hit[:, 1:].any(axis=2), m - 1 - np.argmax(hit[:, 1:, ::-1], axis=2), -1)
        step = np.concatenate([first, last], axis=1)  # (T, k)
        valid = (first[:, 0] > 0) & (first[:, 0] < m) & np.all((last > first) & (last < m - 1), axis=1)
        chosen = np.take_along_axis(idx, np.clip(step, 0, m - 1)[..., None], axis=2)[..., 0]
        return chosen, valid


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
                "(for the 3-finger pinch pass its three contacts with model 'point')"
            )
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

    def __call__(
        self, points: npt.ArrayLike, inward_normals: npt.ArrayLike, *, com: npt.ArrayLike = (0.0, 0.0, 0.0)
    ) -> np.ndarray:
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
        return hull(p, n, com=com, model=self.model, friction=self.friction, torsion=self.torsion, facets=self.facets)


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


def robust_force_closure(
    contacts: npt.ArrayLike,
    surface: ReferenceSurface,
    *,
    sigma: float,
    rng: np.random.Generator,
    trials: int = 100,
    closure: ClosureTest = ClosureTest(),
    com: npt.ArrayLike = (0.0, 0.0, 0.0),
    contact_rule: str = "snap",
    opening: float | None = None,
) -> RobustFC:
    """Probability of force closure under contact perturbations (the paper's §III-A, after Dex-Net).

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
        contact_rule: ``"snap"`` (nearest surface sample) or ``"jaw"`` (the pads close
            along the perturbed axis; :meth:`ReferenceSurface.jaw_contacts`; a trial whose
            fingers meet nothing, or start inside the object, fails).
        opening: jaw travel for ``"jaw"`` [m] (the gripper's full opening).

    Returns:
        :class:`RobustFC`.
    """
    if contact_rule not in CONTACT_RULES:
        raise ConfigError(f"contact_rule {contact_rule!r} is unknown; use one of {CONTACT_RULES}")
    if contact_rule == "jaw" and not (opening is not None and opening > 0):
        raise ConfigError("contact_rule 'jaw' needs the gripper's opening [m] > 0")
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
    moved = c[None] + sigma * noise
    if contact_rule == "jaw":
        assert opening is not None  # checked above
        idx, valid = surface.jaw_contacts(moved, float(opening))
    else:
        _, idx = surface._tree.query(moved.reshape(-1, 3))
        idx = idx.reshape(int(trials), c.shape[0])
        valid = np.ones(int(trials), dtype=bool)
    # Trials that snap to the same samples are the same grasp: test each distinct one once.
    unique, inverse = np.unique(idx, axis=0, return_inverse=True)
    verdict = np.asarray(closure(surface.points[unique], -surface.normals[unique], com=com), dtype=bool)
    success = verdict[inverse.reshape(-1)] & valid
    snapped = surface.points[idx]
    return RobustFC(fraction=float(success.mean()), success=success, snapped=snapped, sigma=sigma, test=closure.label)


@dataclass(frozen=True)
class Ceiling:
    """Outcome of :func:`best_achievable`.

    Attributes:
        fraction: robust force closure of the selected grasp, re-scored on trials
            independent of those that selected it (so the selection does not inflate it).
        contacts: (k, 3) the selected grasp's contacts [m].
        candidates: antipodal candidates that were screened.
        screened_best: the selected grasp's score on the screening trials (biased upward).
    """

    fraction: float
    contacts: np.ndarray
    candidates: int
    screened_best: float


def _antipodal(
    surface: ReferenceSurface,
    pick: np.ndarray,
    axis: np.ndarray,
    lateral: np.ndarray,
    max_width: float,
    closure: ClosureTest,
    pinch_spacing: float,
    com: npt.ArrayLike,
) -> np.ndarray:
    """Grasps through the surface samples ``pick`` along ``axis`` (M, 3): (M', k, 3) contacts
    of those whose jaws meet the sample first, fit ``max_width`` and pass ``closure`` exactly."""
    from quickgrasp.contact import pinch3_contacts  # local: evaluation stays light to import

    pts, out_n = surface.points, surface.normals
    p = pts[pick]
    # Jaws centred half the opening beyond p, starting 5 mm outside p: finger 0 comes in
    # through p, finger 1 from the far side.
    probe = np.stack([p, p + max_width * axis], axis=1)
    idx, valid = surface.jaw_contacts(probe, max_width + 0.01)
    near = np.linalg.norm(pts[idx[:, 0]] - p, axis=1) < 2 * JAW_HIT
    two = pts[idx]
    width = np.linalg.norm(two[:, 1] - two[:, 0], axis=1)
    ok = valid & near & (width <= max_width) & (width > 2 * JAW_HIT)
    ok &= nguyen(two, -out_n[idx], friction=closure.friction)
    if pinch_spacing <= 0:
        return two[ok]
    grasps, _ = pinch3_contacts(two[ok], -out_n[idx][ok], lateral[ok], pinch_spacing)
    # B and C snap to the surface, and the pinch's contacts are the points they snap to (as the
    # planner's are: the cloud points nearest its fingers); it must be force closure before any
    # noise. Scored from the fingers' positions instead, 5 to 19 mm beside a convex surface on
    # the scissors' rings or the clamp's sides, each perturbed contact snapped back with its move
    # shrunk by R / (R + d) (d off a surface of curvature radius R): less noise than sigma, and a
    # ceiling no contact on the surface reaches (Table I's scissors at 2 mm: 0.98, now 0.87).
    _, snap = surface._tree.query(grasps.reshape(-1, 3))
    snap = snap.reshape(grasps.shape[:2])
    exact = np.asarray(closure(pts[snap], -out_n[snap], com=com), dtype=bool) if len(grasps) else np.zeros(0, bool)
    return pts[snap][exact]


def _cone_axes(
    inward: np.ndarray, friction: float, rng: np.random.Generator, along: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closing axes (M, 3): the inward normal where ``along``, else uniform (in solid angle)
    inside the friction cone around it; and a random lateral unit axis (M, 3) across each."""
    m = len(inward)
    helper = np.where(np.abs(inward[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(inward, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(inward, u)
    cos_max = np.cos(np.arctan(friction))
    cos_t = np.where(along, 1.0, 1.0 - rng.random(m) * (1.0 - cos_max))
    phi = 2.0 * np.pi * rng.random(m)
    sin_t = np.sqrt(np.maximum(1.0 - cos_t**2, 0.0))
    axis = cos_t[:, None] * inward + sin_t[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
    psi = 2.0 * np.pi * rng.random(m)
    lateral = np.cos(psi)[:, None] * u + np.sin(psi)[:, None] * v
    lateral -= np.sum(lateral * axis, axis=1, keepdims=True) * axis
    lateral /= np.linalg.norm(lateral, axis=1, keepdims=True)
    return axis, lateral


#: The most draws of ``samples`` :func:`best_achievable` makes to reach ``min_candidates``.
CEILING_MAX_DRAWS = 8


def best_achievable(
    surface: ReferenceSurface,
    *,
    sigma: float,
    rng: np.random.Generator,
    max_width: float,
    closure: ClosureTest = ClosureTest(),
    pinch_spacing: float = 0.0,
    samples: int = 1000,
    min_candidates: int = 200,
    max_draws: int = CEILING_MAX_DRAWS,
    screen_trials: int = 25,
    keep: int = 10,
    refine: int = 10,
    refine_radius: float = 0.008,
    trials: int = 100,
    com: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> Ceiling:
    """Estimate the best robust force closure any grasp within the opening reaches (an
    upper bound for a planner: collisions and reachability are ignored).

    Antipodal candidates as in Dex-Net: a uniform surface sample p, a closing axis along
    its inward normal (half the samples) or uniform inside its friction cone (the other
    half), the far contact where closing jaws meet the surface on that line
    (:meth:`ReferenceSurface.jaw_contacts`, ``max_width`` travel); kept when both contacts
    are the first surface each jaw meets, the width fits and the contacts pass ``closure``
    exactly. A pinch (``pinch_spacing > 0``) puts fingers B and C ``pinch_spacing`` apart
    at the far contact along a random lateral axis, and its contacts are the surface points
    they snap to. ``samples`` are drawn at a time until ``min_candidates`` pass or ``max_draws``
    draws were made (of 1000, 22 pinches passed on the medium clamp and 32 to 56 on the
    scissors: too few to find the grasps a planner finds there). Every candidate is scored by
    :func:`robust_force_closure` (snap rule) on ``screen_trials`` common trials; around each
    of the best ``keep``, ``refine`` more are drawn from the samples within
    ``refine_radius`` (a local search) and screened alike; the best ``keep`` of all are
    re-scored on ``trials`` fresh trials and the best of those is reported on another
    ``trials`` independent ones.

    Args:
        surface: the ground truth; sigma: perturbation per axis [m]; rng: the only randomness.
        max_width: largest contact separation [m] (the planner's: opening minus clearance).
        closure: the test deciding each trial (the same as for the planners scored against it).
        samples, min_candidates, max_draws: surface samples per draw, the candidates that end
            the drawing, and the most draws.

    Returns:
        :class:`Ceiling` (fraction 0 and no contacts when no candidate exists).
    """
    for name, value in (("samples", samples), ("min_candidates", min_candidates), ("max_draws", max_draws)):
        if not isinstance(value, int | np.integer) or value < 1:
            raise ConfigError(f"best_achievable's {name} must be a positive integer, got {value!r}")
    pts, out_n = surface.points, surface.normals
    found: list[np.ndarray] = []
    for _ in range(max_draws):
        pick = rng.integers(0, len(pts), size=samples)
        axis, lateral = _cone_axes(-out_n[pick], closure.friction, rng, np.arange(samples) % 2 == 0)
        found.append(_antipodal(surface, pick, axis, lateral, max_width, closure, pinch_spacing, com))
        if sum(map(len, found)) >= min_candidates:
            break
    grasps = np.concatenate(found)
    if len(grasps) == 0:
        return Ceiling(0.0, np.zeros((0, 3)), 0, 0.0)
    streams = rng.spawn(3)
    state = streams[0].bit_generator.state

    def screen(batch: np.ndarray) -> np.ndarray:
        out = []
        for g in batch:  # common random numbers: every candidate sees the same noise
            streams[0].bit_generator.state = state
            out.append(
                robust_force_closure(
                    g, surface, sigma=sigma, rng=streams[0], trials=screen_trials, closure=closure, com=com
                ).fraction
            )
        return np.asarray(out)

    scores = screen(grasps)
    if refine > 0:
        top = np.lexsort((np.arange(len(grasps)), -scores))[:keep]
        around = surface._tree.query_ball_point(grasps[top, 0], refine_radius)
        local = np.concatenate([rng.choice(np.asarray(a, dtype=np.int64), size=refine) for a in around])
        l_axis, l_lat = _cone_axes(-out_n[local], closure.friction, rng, np.arange(len(local)) % 2 == 0)
        extra = _antipodal(surface, local, l_axis, l_lat, max_width, closure, pinch_spacing, com)
        if len(extra):
            grasps = np.concatenate([grasps, extra])
            scores = np.concatenate([scores, screen(extra)])
    order = np.lexsort((np.arange(len(grasps)), -scores))[:keep]
    state2 = streams[1].bit_generator.state
    second = []
    for o in order:
        streams[1].bit_generator.state = state2
        second.append(
            robust_force_closure(
                grasps[o], surface, sigma=sigma, rng=streams[1], trials=trials, closure=closure, com=com
            ).fraction
        )
    best = int(order[int(np.argmax(second))])
    final = robust_force_closure(
        grasps[best], surface, sigma=sigma, rng=streams[2], trials=trials, closure=closure, com=com
    ).fraction
    return Ceiling(fraction=final, contacts=grasps[best], candidates=len(grasps), screened_best=float(scores[best]))
