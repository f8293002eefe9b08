"""Superquadric completion: fit a superquadric resting on the support plane to a partial cloud, sample its hidden side.

A superquadric (Barr 1981; fitted to range data by Solina & Bajcsy, PAMI 1990, and used to complete
single-view clouds for grasping by Vezzani et al., ICRA 2017, and Makhal et al., IRC 2018) has the
inside-outside function, in its own frame (z up),

    F(x, y, z) = ((|x/a1|^(2/e2) + |y/a2|^(2/e2))^(e2/e1) + |z/a3|^(2/e1)),

F = 1 on the surface, < 1 inside. Semi-axes a1, a2, a3 [m], exponents e1 (along z: 0.1 is a flat top,
1 round) and e2 (around z: 0.1 a square section, 1 a round one) span boxes, cylinders and ellipsoids.

The support plane is a constraint, not a fitted quantity: an object at rest on a table rests on a face
(or its lowest point), so the superquadric's z axis is vertical and its bottom touches the table,
``centre z = table + a3``. That leaves 8 parameters (a1, a2, a3, e1, e2, centre x, y, yaw), fitted by
robust least squares on the radial distance (Jaklic, Leonardis & Solina 2000) of the observed points,
from a few deterministic starts.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

__all__ = [
    "Superquadric",
    "FreeSpace",
    "fit_superquadric",
    "inside_superquadric",
    "principal_horizontal",
    "radial_distance",
    "sample_superquadric",
    "surface_normals",
    "EXPONENT_RANGE",
]

log = logging.getLogger(__name__)

EXPONENT_RANGE: tuple[float, float] = (0.1, 1.0)  # convex shapes only: boxes (0.1) ... ellipsoids (1)
#: The taper's bound: the section at one end of the x axis at least (1 - TAPER_LIMIT) of the middle's.
TAPER_LIMIT = 0.8
#: Each taper coefficient k adds the residual TAPER_COST * k [m] to the fit: a taper of 0.5 costs as much
#: as one point 1 mm off, so the points, not the free space alone, must ask for it.
TAPER_COST = 0.002
#: The tapered fit replaces the untapered one only for a rounded shape (both exponents of the untapered
#: fit at least TAPER_MIN_EXPONENT), which that fit already follows closely (rms radial distance at most
#: TAPER_MAX_RMS [m]), and where the taper cuts that rms to TAPER_GAIN of it or less. Measured on
#: ycb_camera_batch's QuickGrasp trials (root seeds 2025-2027, 450 trials of the 15 objects the 2F-85
#: spans), held: 421 untapered; 415 tapered everywhere (boxes and cans changed: the cracker box had no
#: grasp on 3 poses, the chips can was out of reach on 3); 423 with the exponent and gain tests (the
#: strawberry 26 -> 30 of 30, the pear 2 lost: its fits, 4.8 and 8.6 mm rms untapered, tapered a hidden side
#: too narrow); 425 with the rms test too, and no trial lost. A strawberry seen end-on came out 31.5 mm
#: deep untapered (true 43.3): a superquadric's far half mirrors its near half, and the free space behind
#: the visible blunt end shortened it further (35.4 mm without the free space).
TAPER_MIN_EXPONENT = 0.6
TAPER_MAX_RMS = 0.003
TAPER_GAIN = 0.7


@dataclass(frozen=True)
class Superquadric:
    """A superquadric standing on the plane z = ``table_z`` (world frame, z up).

    Attributes:
        axes: (3,) semi-axes a1, a2, a3 [m] along its x, y, z.
        exponents: (e1, e2): e1 shapes the vertical profile, e2 the horizontal section.
        centre: (3,) world [m]; centre[2] = table_z + a3.
        yaw: rotation of its x axis about world z [rad].
        rms: root-mean-square radial distance of the fitted points [m].
        taper: (ky, kz): its width (y) and its height above the table (z) scale by ``1 + k x / a1``
            along its x axis (Barr's linear tapering, along a horizontal axis so that the bottom stays on
            the table): a pear or a strawberry lying on its side narrows toward one end. 0: none.
    """

    axes: np.ndarray
    exponents: tuple[float, float]
    centre: np.ndarray
    yaw: float
    rms: float = 0.0
    taper: tuple[float, float] = (0.0, 0.0)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) R_world_sq."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) world points in the superquadric frame."""
        return (np.asarray(points, dtype=np.float64) - self.centre) @ self.rotation

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """(N, 3) superquadric-frame points in the world."""
        return np.asarray(local, dtype=np.float64) @ self.rotation.T + self.centre

    def untapered(self, local: np.ndarray) -> np.ndarray:
        """(N, 3) superquadric-frame points mapped back through the taper (where F applies)."""
        return _untaper(local, self.axes[0], self.axes[2], *self.taper)


def _taper_factors(x: np.ndarray, a1: float, ky: float, kz: float) -> tuple[np.ndarray, np.ndarray]:
    s = np.clip(x / a1, -1.0, 1.0)
    return 1.0 + ky * s, 1.0 + kz * s


def _untaper(local: np.ndarray, a1: float, a3: float, ky: float, kz: float) -> np.ndarray:
    """Tapered local points -> the untapered superquadric's frame (y scaled back, z about the bottom)."""
    if ky == 0.0 and kz == 0.0:
        return local
    fy, fz = _taper_factors(local[:, 0], a1, ky, kz)
    u = np.array(local, dtype=np.float64, copy=True)
    u[:, 1] = local[:, 1] / fy
    u[:, 2] = (local[:, 2] + a3) / fz - a3
    return u


def _apply_taper(u: np.ndarray, a1: float, a3: float, ky: float, kz: float) -> np.ndarray:
    """The inverse of :func:`_untaper`."""
    if ky == 0.0 and kz == 0.0:
        return u
    fy, fz = _taper_factors(u[:, 0], a1, ky, kz)
    p = np.array(u, dtype=np.float64, copy=True)
    p[:, 1] = u[:, 1] * fy
    p[:, 2] = (u[:, 2] + a3) * fz - a3
    return p


def _inside_outside(local: np.ndarray, axes: np.ndarray, e1: float, e2: float) -> np.ndarray:
    """F of (N, 3) local points (computed in logs so that e = 0.1 does not overflow)."""
    with np.errstate(divide="ignore"):
        lx = np.log(np.maximum(np.abs(local[:, 0] / axes[0]), 1e-300))
        ly = np.log(np.maximum(np.abs(local[:, 1] / axes[1]), 1e-300))
        lz = np.log(np.maximum(np.abs(local[:, 2] / axes[2]), 1e-300))
    lxy = np.logaddexp(lx * (2.0 / e2), ly * (2.0 / e2)) * (e2 / e1)
    return np.exp(np.minimum(np.logaddexp(lxy, lz * (2.0 / e1)), 700.0))


def principal_horizontal(points: npt.ArrayLike) -> np.ndarray:
    """(2,) unit direction in the table plane along which the (N, 3) world ``points`` spread most (the
    principal axis of their x, y about their centroid)."""
    xy = np.asarray(points, dtype=np.float64).reshape(-1, 3)[:, :2]
    evals, evecs = np.linalg.eigh(np.cov((xy - xy.mean(axis=0)).T))
    return evecs[:, int(np.argmax(evals))]


def inside_superquadric(sq: Superquadric, points: npt.ArrayLike) -> np.ndarray:
    """(N,) bool: whether each world point lies strictly inside the superquadric (F < 1)."""
    local = sq.untapered(sq.to_local(np.asarray(points, dtype=np.float64).reshape(-1, 3)))
    e1, e2 = sq.exponents
    return _inside_outside(local, np.asarray(sq.axes), e1, e2) < 1.0


def surface_normals(sq: Superquadric, points: npt.ArrayLike) -> np.ndarray:
    """(N, 3) outward unit normals, world, of the superquadric at (N, 3) world ``points`` on (or near) its
    surface: the direction of the gradient of F, computed in logs (the exponents 2 / e reach 20)."""
    local = sq.untapered(sq.to_local(np.asarray(points, dtype=np.float64).reshape(-1, 3)))
    e1, e2 = sq.exponents
    a = np.asarray(sq.axes, dtype=np.float64)
    with np.errstate(divide="ignore"):
        lu = np.log(np.abs(local) / a)
    lg = np.logaddexp(lu[:, 0] * (2.0 / e2), lu[:, 1] * (2.0 / e2))
    logs = np.column_stack(
        [
            (e2 / e1 - 1.0) * lg + (2.0 / e2 - 1.0) * lu[:, 0] - math.log(a[0]),
            (e2 / e1 - 1.0) * lg + (2.0 / e2 - 1.0) * lu[:, 1] - math.log(a[1]),
            (2.0 / e1 - 1.0) * lu[:, 2] - math.log(a[2]),
        ]
    )
    top = logs.max(axis=1, keepdims=True)
    n = np.sign(local) * np.exp(logs - np.where(np.isfinite(top), top, 0.0))
    ky, kz = sq.taper
    if ky != 0.0 or kz != 0.0:
        # Through the taper: the normal transforms by the inverse transpose of its Jacobian.
        fy, fz = _taper_factors(local[:, 0], a[0], ky, kz)
        ny, nz = n[:, 1] / fy, n[:, 2] / fz
        nx = n[:, 0] - ky * local[:, 1] / a[0] * ny - kz * (local[:, 2] + a[2]) / a[0] * nz
        n = np.column_stack([nx, ny, nz])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return n @ sq.rotation.T


def radial_distance(sq: Superquadric, points: npt.ArrayLike) -> np.ndarray:
    """(N,) distance [m] from each world point to the surface along the ray from the centre (an upper
    bound of the Euclidean distance, equal to it on spheres)."""
    local = sq.untapered(sq.to_local(np.asarray(points, dtype=np.float64).reshape(-1, 3)))
    e1, e2 = sq.exponents
    F = _inside_outside(local, np.asarray(sq.axes), e1, e2)
    return np.linalg.norm(local, axis=1) * np.abs(1.0 - F ** (-e1 / 2.0))


def _local(x: np.ndarray, pts: np.ndarray, table_z: float) -> np.ndarray:
    a3, cx, cy, yaw = x[2], x[5], x[6], x[7]
    c, s = math.cos(yaw), math.sin(yaw)
    d = pts - np.array([cx, cy, table_z + a3])
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])


def _cube_directions(n: int) -> np.ndarray:
    """(6 n², 3) points of an n x n grid on each face of the cube [-1, 1]³, edges included."""
    t = np.linspace(-1.0, 1.0, n)
    A, B = (g.ravel() for g in np.meshgrid(t, t, indexing="ij"))
    one = np.ones_like(A)
    faces = [
        np.column_stack(c) for c in ((one, A, B), (-one, A, B), (A, one, B), (A, -one, B), (A, B, one), (A, B, -one))
    ]
    return np.vstack(faces)


def _surface_grid(x: np.ndarray, table_z: float, cube: np.ndarray) -> np.ndarray:
    """World points on the superquadric ``x``: the cube grid scaled by the semi-axes and moved radially onto
    the surface. Unlike the (eta, omega) parametrisation, it reaches the edges of box-like shapes, whose
    extent is what the free-space term constrains."""
    a1, a2, a3, e1, e2, cx, cy, yaw = x[:8]
    axes = np.array([a1, a2, a3])
    local = cube * axes
    local = local * (_inside_outside(local, axes, e1, e2) ** (-e1 / 2.0))[:, None]
    if len(x) > 8:
        local = _apply_taper(local, a1, a3, float(x[8]), float(x[9]))
    c, s = math.cos(yaw), math.sin(yaw)
    return np.column_stack(
        [cx + c * local[:, 0] - s * local[:, 1], cy + s * local[:, 0] + c * local[:, 1], table_z + a3 + local[:, 2]]
    )


@dataclass(frozen=True)
class FreeSpace:
    """What one depth frame and the object's mask say is empty.

    A point at depth z lies in seen-through space when it is more than ``tol`` in front of the surface
    observed at its pixel (free-space carving), or when its pixel is outside the object's silhouette and
    nothing nearer hides it there (the visual hull: every point of the object projects into its mask).
    The second catches what depth alone cannot, e.g. the stereo shadow behind a box, where the depth is
    invalid but the segmentation still says "table".

    Attributes:
        depth: (H, W) float depth along the optical axis [m], 0 = no return.
        K: (3, 3) intrinsics; T_world_cam: (4, 4) optical frame in the world.
        outside_px: (H, W) float distance [px] from each pixel to the object's mask (0 inside), or None
            (no silhouette test).
        tol: tolerance [m] of the depth test (the D455's noise is about 1 mm at 0.6 m).
        edge_px: tolerance [px] of the silhouette test (the mask is exact to a pixel), counted in metres
            at the point's depth.
    """

    depth: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    outside_px: np.ndarray | None = None
    tol: float = 0.004
    edge_px: float = 1.0

    @staticmethod
    def from_mask(
        depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, mask: np.ndarray | None, tol: float = 0.004
    ) -> FreeSpace:
        """``FreeSpace`` with the silhouette distance computed from the (H, W) bool object ``mask``."""
        outside = None
        if mask is not None and mask.any():
            from scipy.ndimage import distance_transform_edt

            outside = distance_transform_edt(~np.asarray(mask, dtype=bool))
        return FreeSpace(np.asarray(depth), np.asarray(K, dtype=np.float64), np.asarray(T_world_cam), outside, tol)

    def violation(self, points: np.ndarray) -> np.ndarray:
        """(N,) how far [m] each world point lies inside space the camera saw as empty (0 where it does not)."""
        T = self.T_world_cam
        pc = (points - T[:3, 3]) @ T[:3, :3]
        z = pc[:, 2]
        h, w = self.depth.shape
        out = np.zeros(len(points))
        ok = z > 1e-6
        u = np.full(len(points), -1, dtype=np.int64)
        v = np.full(len(points), -1, dtype=np.int64)
        u[ok] = np.round(self.K[0, 0] * pc[ok, 0] / z[ok] + self.K[0, 2]).astype(np.int64)
        v[ok] = np.round(self.K[1, 1] * pc[ok, 1] / z[ok] + self.K[1, 2]).astype(np.int64)
        ok &= (u >= 0) & (u < w) & (v >= 0) & (v < h)
        seen = np.zeros(len(points))
        seen[ok] = self.depth[v[ok], u[ok]]
        out[ok] = np.maximum(seen[ok] - self.tol - z[ok], 0.0) * (seen[ok] > 0)
        if self.outside_px is not None:
            from scipy.ndimage import map_coordinates

            hidden = (seen > 0) & (seen < z - self.tol)  # something nearer covers the pixel
            test = ok & ~hidden
            uf = self.K[0, 0] * pc[test, 0] / z[test] + self.K[0, 2]
            vf = self.K[1, 1] * pc[test, 1] / z[test] + self.K[1, 2]
            # Bilinear, so that the fit's finite differences see a slope, not pixel steps.
            px = map_coordinates(self.outside_px, [vf, uf], order=1, mode="nearest")
            off = np.zeros(len(points))
            off[test] = np.maximum(px - self.edge_px, 0.0) * z[test] / self.K[0, 0]
            out = np.maximum(out, off)
        return out


def _residuals(
    x: np.ndarray, pts: np.ndarray, table_z: float, free: FreeSpace | None, cube: np.ndarray, free_weight: float
) -> np.ndarray:
    a1, a2, a3, e1, e2 = x[:5]
    local = _local(x, pts, table_z)
    if len(x) > 8:
        local = _untaper(local, a1, a3, float(x[8]), float(x[9]))
    F = _inside_outside(local, np.array([a1, a2, a3]), e1, e2)
    r = np.linalg.norm(local, axis=1) * (1.0 - F ** (-e1 / 2.0))
    if len(x) > 8:
        r = np.concatenate([r, TAPER_COST * x[8:10]])
    if free is None:
        return r
    return np.concatenate([r, free_weight * free.violation(_surface_grid(x, table_z, cube))])


def fit_superquadric(
    points: npt.ArrayLike,
    table_z: float,
    *,
    view_dir: npt.ArrayLike | None = None,
    free_space: FreeSpace | None = None,
    f_scale: float = 0.002,
    grid: int = 9,
    free_weight: float = 5.0,
    taper: bool = True,
) -> Superquadric:
    """The superquadric on the plane z = ``table_z`` that best fits the observed ``points``.

    The cost is the robust (soft-L1) sum of the points' radial distances plus, with ``free_space``, how
    far each of ``grid`` surface samples of the superquadric lies where the camera saw empty space: the
    points alone say nothing about the extent of a box top or a can's far side (any larger shape also
    passes through them), the table seen behind the object and the silhouette do. Deterministic: nine starts (the
    principal horizontal direction of the points and 45 deg off it, each with a round, a cylindrical and a box-like
    shape, pushed back along the view; and the points' own footprint box, box-like, rounded and as a cylinder
    lying on its side) are improved briefly, and the best is refined to convergence.

    Args:
        points: (N, 3) observed object points, world [m] (N >= 10).
        table_z: world z of the support plane [m].
        view_dir: (3,) direction from the camera to the object; the initial centre is pushed behind the
            observed surface along its horizontal part (the camera sees the near half).
        free_space: the frame's free space, or None (points only).
        f_scale: soft-L1 loss scale [m]: residuals beyond it count linearly (outliers, mesh seams, necks).
        grid: the free-space test samples the surface at a ``grid`` x ``grid`` grid per face of the
            superquadric's bounding box, moved radially onto it.
        free_weight: weight of those samples' violations against the points' distances. The free space
            is what the camera saw through, and a few hundred samples must hold against thousands of
            points: with weight 1 a YCB cracker box (its faces bulge 5 mm), seen with a large face
            face-on, came out 90-100 mm deep (true 72), its back 34-77 mm into the seen-through space,
            and had no grasp on 3 of ycb_camera_batch's 10 poses; with 5, 76-81 mm and a grasp on all 10.
        taper: also fit a linear taper along the shape's x axis (``Superquadric.taper``), kept where the
            TAPER_MIN_EXPONENT, TAPER_MAX_RMS and TAPER_GAIN tests pass; False: untapered (the pieces of a
            shape cut in parts).

    Returns:
        The fitted ``Superquadric`` (``rms`` over all points).
    """
    from scipy.optimize import least_squares

    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) < 10:
        raise ValueError(f"a superquadric fit needs at least 10 points, got {len(pts)}")
    xy = pts[:, :2]
    mean = xy.mean(axis=0)
    major = principal_horizontal(pts)
    yaw0 = math.atan2(major[1], major[0])
    height = max(float(pts[:, 2].max() - table_z), 0.004)
    shift = np.zeros(2)
    if view_dir is not None:
        h = np.asarray(view_dir, dtype=np.float64)[:2]
        if np.linalg.norm(h) > 1e-9:
            h = h / np.linalg.norm(h)
            across = xy @ np.array([-h[1], h[0]])
            shift = 0.25 * float(across.max() - across.min()) * h
    lo = np.array([0.002, 0.002, 0.002, EXPONENT_RANGE[0], EXPONENT_RANGE[0], -np.inf, -np.inf, -np.inf])
    hi = np.array([0.5, 0.5, 0.5, EXPONENT_RANGE[1], EXPONENT_RANGE[1], np.inf, np.inf, np.inf])
    args = (pts, float(table_z), free_space, _cube_directions(grid), float(free_weight))
    starts, footprint = [], []
    for dyaw in (0.0, math.pi / 4):
        yaw = yaw0 + dyaw
        R = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
        local = (xy - mean) @ R.T
        low, high = local.min(axis=0), local.max(axis=0)
        half = 0.5 * (high - low)
        widened = np.maximum(half, 0.5 * half.max())
        for e1, e2 in ((1.0, 1.0), (0.3, 1.0), (0.3, 0.3)):
            x0 = np.array([widened[0], widened[1], height / 2, e1, e2, *(mean + shift), yaw])
            starts.append(np.clip(x0, lo + 1e-9, hi - 1e-9))
        if dyaw == 0.0:
            # And the footprint the points show, as it is: its centre, not pushed back, its half extents,
            # not widened (a box whose top the camera sees shows its whole footprint), box-like and
            # rounded; tried after the others. Without them a standing YCB cracker box (72 x 164 mm) came
            # out 88 x 168 mm, its exponents stuck at the rounded start's 0.3 (rms 3.7 mm): too deep for
            # the 2F-85's 85 mm. With them, 73 x 165 mm (1.5 mm).
            # And a cylinder lying on its side, its ends rounded (e1 1, e2 0.3: round in its vertical sections
            # over a squarish footprint): the body of a YCB power drill on its side (ycb_camera_batch.toml on root
            # seed 2027, pose 7), whose fit from the other starts kept a box-like top whose far edge stood in
            # the seen-through space, and the free space squeezed it to 32 mm wide (rms 25.2 mm); from this
            # one, 52 mm wide and high (4.9 mm).
            centre = mean + (0.5 * (low + high)) @ R
            for e1, e2 in ((0.1, 0.1), (0.3, 0.3), (1.0, 0.3)):
                x0 = np.array([*np.maximum(half, 0.002), height / 2, e1, e2, *centre, yaw])
                footprint.append(np.clip(x0, lo + 1e-9, hi - 1e-9))
    starts += footprint
    kw = dict(bounds=(lo, hi), loss="soft_l1", f_scale=f_scale, args=args, x_scale="jac", tr_solver="lsmr")
    trials = [least_squares(_residuals, x0, max_nfev=12, **kw) for x0 in starts]
    costs = [t.cost for t in trials]
    first = trials[int(np.argmin(costs))]
    best = least_squares(_residuals, first.x, max_nfev=100, **kw)
    k = (0.0, 0.0)
    x = best.x
    rounded = taper and min(best.x[3], best.x[4]) >= TAPER_MIN_EXPONENT
    rms0 = _rms(_shape(best.x, table_z), pts) if rounded else math.inf
    if rms0 <= TAPER_MAX_RMS:
        # Tapered along its x axis, from the untapered fit and from it turned 90 deg (the x axis then the
        # other horizontal one), each untapered and narrowing either way.
        tlo = np.append(lo, [-TAPER_LIMIT, -TAPER_LIMIT])
        thi = np.append(hi, [TAPER_LIMIT, TAPER_LIMIT])
        tkw = dict(kw, bounds=(tlo, thi))
        turned = best.x.copy()
        turned[0], turned[1], turned[7] = best.x[1], best.x[0], best.x[7] + math.pi / 2
        runs = [
            least_squares(_residuals, np.clip(np.append(x0, k0), tlo + 1e-9, thi - 1e-9), max_nfev=100, **tkw)
            for x0 in (best.x, turned)
            for k0 in ((0.0, 0.0), (-0.3, -0.3), (0.3, 0.3))
        ]
        tapered = runs[int(np.argmin([r.cost for r in runs]))]
        if _rms(_shape(tapered.x, table_z), pts) <= TAPER_GAIN * rms0:
            x, k = tapered.x[:8], (float(tapered.x[8]), float(tapered.x[9]))
    a1, a2, a3, e1, e2, cx, cy, yaw = x
    wrapped = math.remainder(yaw, math.pi)
    if round((yaw - wrapped) / math.pi) % 2:  # turned by an odd multiple of pi: x reversed, so is the taper
        k = (-k[0], -k[1])
    sq = Superquadric(
        np.array([a1, a2, a3]),
        (float(e1), float(e2)),
        np.array([cx, cy, table_z + a3]),
        float(wrapped),
        taper=k,
    )
    rms = _rms(sq, pts)
    log.debug(
        "superquadric: axes %s mm, exponents %.2f %.2f, yaw %.1f deg, rms %.2f mm",
        np.round(1000 * sq.axes, 1),
        e1,
        e2,
        math.degrees(sq.yaw),
        1000 * rms,
    )
    return replace(sq, rms=rms)


def _rms(sq: Superquadric, points: np.ndarray) -> float:
    """Root-mean-square radial distance [m] of (N, 3) world ``points`` to ``sq``."""
    return float(np.sqrt(np.mean(radial_distance(sq, points) ** 2)))


def _shape(x: np.ndarray, table_z: float) -> Superquadric:
    """The superquadric of fit parameters ``x`` (8, or 10 with the taper), yaw as fitted."""
    k = (float(x[8]), float(x[9])) if len(x) > 8 else (0.0, 0.0)
    centre = np.array([x[5], x[6], table_z + x[2]])
    return Superquadric(np.array(x[:3]), (float(x[3]), float(x[4])), centre, float(x[7]), taper=k)


def _spow(x: np.ndarray, e: float) -> np.ndarray:
    return np.sign(x) * np.abs(x) ** e


def sample_superquadric(
    sq: Superquadric, spacing: float, rng: np.random.Generator, *, grid: tuple[int, int] = (96, 192)
) -> np.ndarray:
    """World points spread area-uniformly over the superquadric's surface, about one per ``spacing``² [m²].

    The surface is tessellated on the (eta, omega) parameter grid, triangles are drawn by area and points
    by uniform barycentric coordinates (both from ``rng``), then each is moved radially onto the exact
    surface (the tessellation cuts corners of box-like shapes).

    Returns:
        (M, 3) float64 world [m].
    """
    e1, e2 = sq.exponents
    a = np.asarray(sq.axes, dtype=np.float64)
    eta = np.linspace(-math.pi / 2, math.pi / 2, grid[0])
    omega = np.linspace(-math.pi, math.pi, grid[1])
    E, W = np.meshgrid(eta, omega, indexing="ij")
    ce, se = _spow(np.cos(E), e1), _spow(np.sin(E), e1)
    verts = np.stack([a[0] * ce * _spow(np.cos(W), e2), a[1] * ce * _spow(np.sin(W), e2), a[2] * se], axis=-1)
    i, j = np.meshgrid(np.arange(grid[0] - 1), np.arange(grid[1] - 1), indexing="ij")
    idx = lambda r, c: (r * grid[1] + c).ravel()  # noqa: E731
    tris = np.concatenate(
        [
            np.stack([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)], axis=1),
            np.stack([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)], axis=1),
        ]
    )
    v = _apply_taper(verts.reshape(-1, 3), a[0], a[2], *sq.taper)
    A, B, C = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(B - A, C - A), axis=1)
    total = float(area.sum())
    n = max(1, int(round(total / spacing**2)))
    pick = rng.choice(len(tris), size=n, p=area / total)
    r1, r2 = rng.random(n), rng.random(n)
    s1 = np.sqrt(r1)
    local = (1 - s1)[:, None] * A[pick] + (s1 * (1 - r2))[:, None] * B[pick] + (s1 * r2)[:, None] * C[pick]
    local = sq.untapered(local)
    F = _inside_outside(local, a, e1, e2)
    local = local * (F ** (-e1 / 2.0))[:, None]
    return sq.to_world(_apply_taper(local, a[0], a[2], *sq.taper))
