"""GPD-style geometric grasp sampler: the comparison planner of the paper's experiments.

What it is, honestly: the candidate generation of Grasp Pose Detection (ten Pas et al.,
IJRR 2017) followed by an antipodal score instead of GPD's CNN classifier. Random
surface samples; a local frame from the averaged normal and the principal curvature
direction; hand orientations rotated about the normal; lateral and depth placements
of a box model of the gripper; a hand is kept when no point lies inside its fingers or
palm (and it stays above the support plane) and its closing region holds surface
points in front of every finger. The contacts are the first surface points each
closing finger meets. It is NOT GPD (no CNN, no multi-view image descriptors), and it
is random: a different seed gives a different grasp.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from quickgrasp.cloud import prepare_cloud
from quickgrasp.config import PlannerConfig
from quickgrasp.errors import ConfigError, InputTypeError
from quickgrasp.gripper import GripperSpec, get_gripper

__all__ = ["GPDSamplerConfig", "SampledGrasps", "BaselinePlan", "sample_grasps", "finger_layout"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GPDSamplerConfig:
    """Parameters of the sampler (lengths in metres).

    Attributes:
        num_samples: surface points sampled as hand seeds (GPD's ``num_samples``).
        rotations: hand orientations per seed, rotated about the normal over [0, pi).
        depths: TCP depths per hand, from fingertips 10 mm past the seed (GPD's
            ``init_bite``) to the palm at the seed; the deepest collision-free one wins.
        offsets: lateral hand placements along the closing axis, in
            [-0.75, 0.75] x half the opening; the middle collision-free one wins.
        frame_neighbors: neighbours for the local frame (normal and curvature axis).
        bin_size: resolution of the collision and closing-region tests along the
            closing axis [m] (boxes are shrunk by ``collision_margin`` on top).
        collision_margin: boxes shrink by this much before testing points [m]
            (points on the surface next to a pad are not collisions).
        friction: Coulomb coefficient for the antipodal test.
        viable_points: fewest in-cone surface points near each finger for a hand to count as
            antipodal (GPD's ``viable`` points); antipodal hands rank first.
        contact_band: how far behind a finger's first contact (along the closing axis) points
            count as touching that finger [m].
        min_width: smallest distance between opposing contacts [m].
        max_grasps: most grasps returned, best antipodal score first.
        preprocess: cloud preprocessing (voxel, outliers, normals) and the support
            plane (``support_plane``, ``up``, ``support_margin``), shared with the planner
            so both see the same cleaned cloud.
    """

    num_samples: int = 100
    rotations: int = 8
    depths: int = 5
    offsets: int = 7
    frame_neighbors: int = 20
    bin_size: float = 0.001
    collision_margin: float = 0.0015
    friction: float = 0.5
    viable_points: int = 3
    contact_band: float = 0.005
    min_width: float = 0.002
    max_grasps: int = 10
    preprocess: PlannerConfig = field(default_factory=PlannerConfig)

    def __post_init__(self) -> None:
        ints = {
            "num_samples": 1,
            "rotations": 1,
            "depths": 1,
            "offsets": 1,
            "frame_neighbors": 3,
            "max_grasps": 1,
            "viable_points": 1,
        }
        for name, low in ints.items():
            value = getattr(self, name)
            if not isinstance(value, int) or value < low:
                raise ConfigError(f"GPDSamplerConfig.{name} must be an integer >= {low}, got {value!r}")
        for name in ("bin_size", "friction"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"GPDSamplerConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if self.bin_size > 0.01:
            raise ConfigError(f"GPDSamplerConfig.bin_size {self.bin_size} m is too coarse; use ~0.001")
        if self.collision_margin < 0 or self.min_width < 0 or self.contact_band < 0:
            raise ConfigError("GPDSamplerConfig.collision_margin, min_width and contact_band must be >= 0")


@dataclass(frozen=True)
class SampledGrasps:
    """M grasps of the sampler, best antipodal score first, in the cloud frame.

    Attributes:
        contacts: (M, k, 3) float64 first surface points met by the closing fingers [m];
            k = 2 (finger 1 at -x, finger 2 at +x) or 3 for the pinch (A at -x, B, C at +x).
        normals: (M, k, 3) float64 unit normals INTO the object at the contacts.
        widths: (M,) float64 distance along the closing axis between the opposing contacts [m].
        poses: (M, 4, 4) float64 ``T_cloud_tcp``: x closing (finger 1 -> 2), z approach,
            origin midway between the contacts along x at the pads' centre depth.
        scores: (M,) float64 antipodal score: the smallest cosine between a contact's
            inward normal and the direction to the opposing contact(s) (1 = perfect).
        antipodal: (M,) bool: score above cos(atan(friction)) and at least
            ``viable_points`` surface points with in-cone normals near every finger (GPD's test).
        viable_points: (M,) int64 the fewest such points over the fingers.
        points_in_region: (M,) int64 cloud points inside the closing region.
    """

    contacts: np.ndarray
    normals: np.ndarray
    widths: np.ndarray
    poses: np.ndarray
    scores: np.ndarray
    antipodal: np.ndarray
    viable_points: np.ndarray
    points_in_region: np.ndarray

    def __len__(self) -> int:
        return int(self.scores.shape[0])


@dataclass(frozen=True)
class BaselinePlan:
    """What :func:`sample_grasps` returns: the grasps, the wall time and counts."""

    grasps: SampledGrasps
    timing_ms: dict[str, float]
    stats: dict[str, Any]

    @property
    def ok(self) -> bool:
        return len(self.grasps) > 0


def finger_layout(gripper: GripperSpec) -> tuple[np.ndarray, np.ndarray]:
    """Finger sides (-1: finger 1 / A, +1: finger 2 / B, C) and y centres [m] in the hand frame."""
    if gripper.contact_model == "pinch3":
        half = 0.5 * gripper.pinch_spacing
        return np.array([-1.0, 1.0, 1.0]), np.array([0.0, half, -half])
    return np.array([-1.0, 1.0]), np.array([0.0, 0.0])


def _local_frames(
    points: np.ndarray, normals: np.ndarray, tree: Any, seeds: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """GPD's local reference frame at each seed: averaged normal (largest eigenvector of
    sum n n^T over the neighbours), curvature axis (smallest: the direction along which
    the normals vary least), binormal = normal x curvature axis. Returns three (S, 3)."""
    _, idx = tree.query(points[seeds], k=min(k, len(points)))
    nb = normals[idx]  # (S, k, 3)
    m = np.einsum("ski,skj->sij", nb, nb)
    _, vecs = np.linalg.eigh(m)
    normal = vecs[:, :, 2]
    normal *= np.where(np.sum(normal * normals[seeds], axis=1) < 0, -1.0, 1.0)[:, None]
    axis = vecs[:, :, 0]
    binormal = np.cross(normal, axis)
    return normal, axis, binormal


def _hands(
    seed_points: np.ndarray, normal: np.ndarray, axis: np.ndarray, binormal: np.ndarray, rotations: int
) -> tuple[np.ndarray, np.ndarray]:
    """Hand frames: approach z = -normal, closing x rotated about the normal from the binormal.

    Returns rot (S * rotations, 3, 3), columns x, y, z, and origin (S * rotations, 3) [m], seed-major.
    """
    theta = np.pi * np.arange(rotations) / rotations
    xs = (
        np.cos(theta)[None, :, None] * binormal[:, None, :] + np.sin(theta)[None, :, None] * axis[:, None, :]
    ).reshape(-1, 3)
    az = np.repeat(-normal, rotations, axis=0)
    ys = np.cross(az, xs)
    rot = np.stack([xs, ys, az], axis=-1)
    return rot, np.repeat(seed_points, rotations, axis=0)


@dataclass(frozen=True)
class _Bins:
    """Bins along a hand's closing axis x: [-reach, reach] [m] in steps of ``size`` [m], ``n`` of them."""

    reach: float
    size: float
    n: int

    def of(self, x: np.ndarray) -> np.ndarray:
        return np.floor((x + self.reach) / self.size).astype(np.int64)


class _Occupancy:
    """Point counts per x bin for h hands x D depths, as cumulative sums so a box's count is two lookups.

    Every (hand, depth, point) gets a flat bin index once; a mask selects the points of one box
    (masked-out points and points outside the bins go to a spare bin) and one bincount counts them.
    """

    def __init__(self, bins: _Bins, qx: np.ndarray, depths: int) -> None:
        h = qx.shape[0]
        b = bins.of(qx)
        in_range = (b >= 0) & (b < bins.n)
        b = np.clip(b, 0, bins.n - 1)
        self.bins, self.shape = bins, (h, depths, bins.n)
        self.spare = h * depths * bins.n
        flat = (
            np.arange(h, dtype=np.int32)[:, None, None] * depths + np.arange(depths, dtype=np.int32)[None, :, None]
        ) * bins.n + b.astype(np.int32)[:, None, :]
        self.flat = np.where(in_range[:, None, :], flat, np.int32(self.spare))

    def cumulative(self, mask: np.ndarray) -> np.ndarray:
        """(h, D, N) bool -> (h, D, nb + 1) cumulative counts along the x bins."""
        flat = np.where(mask, self.flat, np.int32(self.spare)).ravel()
        occ = np.bincount(flat, minlength=self.spare + 1)[: self.spare].reshape(self.shape)
        h, d, nb = self.shape
        out = np.zeros((h, d, nb + 1), dtype=np.int64)
        np.cumsum(occ, axis=2, out=out[:, :, 1:])
        return out

    def count(self, cum: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Points with x in [lo, hi] per offset: cum (h, D, nb+1), lo/hi (O,) [m] -> (h, D, O)."""
        b0 = np.clip(self.bins.of(lo), 0, self.bins.n)
        b1 = np.clip(self.bins.of(hi) + 1, 0, self.bins.n)
        return cum[:, :, b1] - cum[:, :, b0]


@dataclass(frozen=True)
class _Placement:
    """The gripper's boxes at every (depth, offset) placement of a hand, tested against the cloud."""

    spec: GripperSpec
    config: GPDSamplerConfig
    depth: np.ndarray  # (D,) TCP depth along the approach from the seed [m]
    offset: np.ndarray  # (O,) hand offset along the closing axis [m]
    sides: np.ndarray
    ycentres: np.ndarray
    bins: _Bins
    up: np.ndarray
    plane: float | None  # support plane level along ``up`` [m], None: no plane
    support_margin: float

    def test(self, pts: np.ndarray, rot: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(free, has_contact), each (h, D, O) bool, for hands rot (h, 3, 3) at origin (h, 3) [m].

        free: no point inside a finger or the palm (and above the support plane); has_contact:
        points between every pad pair's inner faces.
        """
        spec, config, offset = self.spec, self.config, self.offset
        half_open = 0.5 * spec.max_opening
        t_f, pad_h, pad_w = spec.finger_thickness, spec.pad_height, spec.pad_width
        length, m = spec.finger_length, config.collision_margin
        q = (pts[None, :, :] - origin[:, None, :]) @ rot  # (h, N, 3)
        h = q.shape[0]
        qx, qy, qz = q[..., 0], q[..., 1], q[..., 2]
        occ = _Occupancy(self.bins, qx, config.depths)
        zrel = qz[:, None, :] - self.depth[None, :, None]  # (h, D, N)
        finger_z = (zrel > -length + m) & (zrel < 0.5 * pad_h - m)
        pad_z = np.abs(zrel) <= 0.5 * pad_h
        palm_z = (zrel > -length - spec.palm_height + m) & (zrel < -length - m)
        palm_y = np.abs(qy) < 0.5 * spec.palm_depth - m

        free = np.ones((h, config.depths, len(offset)), dtype=bool)
        has_contact = np.ones_like(free)
        inner = offset - half_open
        outer = offset + half_open
        for side, yc in zip(self.sides, self.ycentres):
            fy = np.abs(qy - yc) < 0.5 * pad_w - m
            body = occ.cumulative(finger_z & fy[:, None, :])
            if side < 0:
                free &= occ.count(body, inner - t_f + m, inner - m) == 0
            else:
                free &= occ.count(body, outer + m, outer + t_f - m) == 0
            pad = occ.cumulative(pad_z & (np.abs(qy - yc) <= 0.5 * pad_w)[:, None, :])
            has_contact &= occ.count(pad, inner + config.bin_size, outer - config.bin_size) > 0
        palm = occ.cumulative(palm_z & palm_y[:, None, :])
        free &= occ.count(palm, offset - 0.5 * spec.palm_width + m, offset + 0.5 * spec.palm_width - m) == 0
        if self.plane is not None:
            free &= _above_plane(
                spec,
                rot,
                origin,
                self.depth,
                offset,
                self.sides,
                self.ycentres,
                self.up,
                self.plane + self.support_margin,
            )
        return free, has_contact


def _deepest_middle(ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per hand, the deepest depth with a valid placement and the middle valid offset there.

    ok: (h, D, O) bool. Returns (depth index, offset index), each (h,) int64; depth -1 where none.
    """
    h, depths, _ = ok.shape
    any_d = np.any(ok, axis=2)
    deepest = np.where(any_d.any(axis=1), depths - 1 - np.argmax(any_d[:, ::-1], axis=1), -1)
    best_o = np.zeros(h, dtype=np.int64)
    for i in np.flatnonzero(deepest >= 0):
        valid = np.flatnonzero(ok[i, deepest[i]])
        best_o[i] = valid[(len(valid) - 1) // 2]  # the middle collision-free placement
    return deepest.astype(np.int64), best_o


def sample_grasps(
    points: npt.ArrayLike,
    *,
    rng: np.random.Generator,
    gripper: str | GripperSpec = "2f85",
    config: GPDSamplerConfig = GPDSamplerConfig(),
    normals: npt.ArrayLike | None = None,
) -> BaselinePlan:
    """Sample and rank grasps GPD-style (see the module docstring for what it is and is not).

    Args:
        points: (N, 3) object cloud, cloud frame [m] (complete, as in Table I).
        rng: the only source of randomness (which surface points seed the hands).
        gripper: preset name or spec; "3f-pinch" places finger A against B and C.
        config: sampler parameters.
        normals: optional (N, 3) outward normals (estimated when None).

    Returns:
        :class:`BaselinePlan`; its grasps are empty when no hand survives.
    """
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(
            f"sample_grasps needs an explicit numpy.random.Generator (e.g. np.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    t0 = time.perf_counter()
    spec = get_gripper(gripper)
    pre = config.preprocess
    cloud = prepare_cloud(points, normals=normals, config=pre)
    t_pre = time.perf_counter()
    pts, nrm = cloud.points, cloud.normals
    n_pts = len(pts)
    n_seed = min(config.num_samples, n_pts)
    seeds = np.sort(rng.choice(n_pts, size=n_seed, replace=False))
    normal, axis, binormal = _local_frames(pts, nrm, cloud.tree, seeds, config.frame_neighbors)

    rot, origin = _hands(pts[seeds], normal, axis, binormal, config.rotations)
    n_hands = rot.shape[0]

    sides, ycentres = finger_layout(spec)
    half_open = 0.5 * spec.max_opening
    t_f, pad_h = spec.finger_thickness, spec.pad_height
    # TCP depth along the approach, measured from the seed (positive: into the object).
    depth = np.linspace(0.010 - 0.5 * pad_h, spec.finger_length, config.depths)
    offset = half_open * np.linspace(-0.75, 0.75, config.offsets) if config.offsets > 1 else np.zeros(1)
    reach = max(half_open * 0.75 + half_open + t_f, half_open * 0.75 + 0.5 * spec.palm_width) + 0.01
    bins = _Bins(reach=reach, size=config.bin_size, n=int(np.ceil(2 * reach / config.bin_size)) + 1)

    up = np.asarray(pre.up, dtype=float)
    plane = None if pre.support_plane == "none" else float(np.min(pts @ up))
    placement = _Placement(spec, config, depth, offset, sides, ycentres, bins, up, plane, pre.support_margin)

    best_d = np.full(n_hands, -1, dtype=np.int64)
    best_o = np.zeros(n_hands, dtype=np.int64)
    chunk = max(1, 200_000 // max(n_pts, 1))
    n_free = 0
    for start in range(0, n_hands, chunk):
        sl = slice(start, min(start + chunk, n_hands))
        free, has_contact = placement.test(pts, rot[sl], origin[sl])
        n_free += int(free.sum())
        best_d[sl], best_o[sl] = _deepest_middle(free & has_contact)
    t_hands = time.perf_counter()

    grasps = _contacts(pts, nrm, rot, origin, best_d, best_o, depth, offset, sides, ycentres, spec, config)
    t_end = time.perf_counter()
    stats = {
        "points": n_pts,
        "voxel": cloud.voxel,
        "samples": n_seed,
        "hands": n_hands,
        "placements_collision_free": n_free,
        "hands_kept": int((best_d >= 0).sum()),
        "grasps": len(grasps),
        "gripper": spec.name,
    }
    timing = {
        "preprocess": 1e3 * (t_pre - t0),
        "hands": 1e3 * (t_hands - t_pre),
        "contacts": 1e3 * (t_end - t_hands),
        "total": 1e3 * (t_end - t0),
    }
    log.debug("gpd sampler: %s", stats)
    return BaselinePlan(grasps=grasps, timing_ms=timing, stats=stats)


def _above_plane(
    spec: GripperSpec,
    rot: np.ndarray,
    origin: np.ndarray,
    depth: np.ndarray,
    offset: np.ndarray,
    sides: np.ndarray,
    ycentres: np.ndarray,
    up: np.ndarray,
    level: float,
) -> np.ndarray:
    """(h, D, O) bool: every gripper box of each placement stays above ``level`` along ``up``."""
    half_open = 0.5 * spec.max_opening
    length, t_f = spec.finger_length, spec.finger_thickness
    # Boxes in the hand frame relative to (offset, depth): centre and half extents.
    centre_rows: list[list[float]] = []
    half_rows: list[list[float]] = []
    fz = 0.5 * (-length + 0.5 * spec.pad_height)
    fh = 0.5 * (length + 0.5 * spec.pad_height)
    for side, yc in zip(sides, ycentres):
        centre_rows.append([side * (half_open + 0.5 * t_f), yc, fz])
        half_rows.append([0.5 * t_f, 0.5 * spec.pad_width, fh])
    centre_rows.append([0.0, 0.0, -length - 0.5 * spec.palm_height])
    half_rows.append([0.5 * spec.palm_width, 0.5 * spec.palm_depth, 0.5 * spec.palm_height])
    centres, halves = np.array(centre_rows), np.array(half_rows)  # (B, 3)
    axis_up = np.einsum("hij,i->hj", rot, up)  # (h, 3): x.up, y.up, z.up
    spread = np.abs(axis_up) @ halves.T  # (h, B)
    base = origin @ up  # (h,)
    c = (centres @ axis_up.T).T  # (h, B)
    low = (
        base[:, None, None, None]
        + c[:, None, None, :]
        + offset[None, None, :, None] * axis_up[:, None, None, 0:1]
        + depth[None, :, None, None] * axis_up[:, None, None, 2:3]
        - spread[:, None, None, :]
    )  # (h, D, O, B)
    return np.all(low >= level, axis=-1)


def _contacts(
    pts: np.ndarray,
    nrm: np.ndarray,
    rot: np.ndarray,
    origin: np.ndarray,
    best_d: np.ndarray,
    best_o: np.ndarray,
    depth: np.ndarray,
    offset: np.ndarray,
    sides: np.ndarray,
    ycentres: np.ndarray,
    spec: GripperSpec,
    config: GPDSamplerConfig,
) -> SampledGrasps:
    """Exact first-touch contacts, antipodal scores and poses of the kept hands, ranked."""
    kept = np.flatnonzero(best_d >= 0)
    k = len(sides)
    half_open = 0.5 * spec.max_opening
    reach_y = np.abs(ycentres).max() + 0.5 * spec.pad_width
    chunk = max(1, 200_000 // max(len(pts), 1))
    cos_cone = np.cos(np.arctan(config.friction))
    idx_all, xlo_all, xhi_all, region_all, ok_all, viable_all = [], [], [], [], [], []
    for start in range(0, len(kept), chunk):
        hands = kept[start : start + chunk]
        q = (pts[None, :, :] - origin[hands, None, :]) @ rot[hands]  # (h, N, 3)
        o = offset[best_o[hands]][:, None]
        d = depth[best_d[hands]][:, None]
        qx = q[..., 0]
        # Points within the collision margin of an open finger were not collisions: they touch the pad.
        reach_x = half_open + config.collision_margin
        in_gap = (qx > o - reach_x) & (qx < o + reach_x) & (np.abs(q[..., 2] - d) <= 0.5 * spec.pad_height)
        idx = np.empty((len(hands), k), dtype=np.int64)
        found = np.ones(len(hands), dtype=bool)
        viable = np.full(len(hands), np.iinfo(np.int64).max)
        # outward normals' component along each hand's closing axis x
        nx = np.einsum("nj,hj->hn", nrm, rot[hands, :, 0])
        for f, (side, yc) in enumerate(zip(sides, ycentres)):
            cand = in_gap & (np.abs(q[..., 1] - yc) <= 0.5 * spec.pad_width)
            found &= cand.any(axis=1)
            # first point met by a finger closing from -x (smallest x) or from +x (largest x)
            key = np.where(cand, qx if side < 0 else -qx, np.inf)
            idx[:, f] = np.argmin(key, axis=1)
            # GPD's antipodal test: surface points near the finger whose inward normal lies in
            # the friction cone around the closing direction (toward the other finger(s)).
            first = np.take_along_axis(key, idx[:, f : f + 1], axis=1)
            near = cand & (key - first <= config.contact_band)
            aligned = (-side * -nx) >= cos_cone
            viable = np.minimum(viable, np.count_nonzero(near & aligned, axis=1))
        xs = np.take_along_axis(qx, idx, axis=1)
        x_lo = np.where(sides[None] < 0, xs, np.inf).min(axis=1)
        x_hi = np.where(sides[None] > 0, xs, -np.inf).max(axis=1)
        width = x_hi - x_lo
        found &= (width >= max(config.min_width, spec.min_opening)) & (width <= spec.max_opening)
        region = np.count_nonzero(in_gap & (np.abs(q[..., 1]) <= reach_y), axis=1)
        idx_all.append(idx)
        xlo_all.append(x_lo)
        xhi_all.append(x_hi)
        region_all.append(region)
        ok_all.append(found)
        viable_all.append(viable)
    if not kept.size or not np.concatenate(ok_all).any():
        empty = np.zeros((0, k, 3))
        return SampledGrasps(
            empty,
            empty.copy(),
            np.zeros(0),
            np.zeros((0, 4, 4)),
            np.zeros(0),
            np.zeros(0, bool),
            np.zeros(0, np.int64),
            np.zeros(0, np.int64),
        )
    ok = np.concatenate(ok_all)
    hands = kept[ok]
    idx = np.concatenate(idx_all)[ok]
    x_lo, x_hi = np.concatenate(xlo_all)[ok], np.concatenate(xhi_all)[ok]
    region = np.concatenate(region_all)[ok].astype(np.int64)
    viable = np.concatenate(viable_all)[ok].astype(np.int64)
    contacts = pts[idx]
    inward = -nrm[idx]
    scores = _antipodal_score(contacts, inward, sides)
    antipodal = (scores > cos_cone) & (viable >= config.viable_points)
    order = np.lexsort((np.arange(len(hands)), -region, -viable, -np.round(scores, 12), ~antipodal))
    order = order[: config.max_grasps]
    hands = hands[order]
    local_tcp = np.stack([0.5 * (x_lo + x_hi)[order], np.zeros(len(order)), depth[best_d[hands]]], axis=1)
    poses = np.tile(np.eye(4), (len(order), 1, 1))
    poses[:, :3, :3] = rot[hands]
    poses[:, :3, 3] = origin[hands] + np.einsum("hij,hj->hi", rot[hands], local_tcp)
    return SampledGrasps(
        contacts=contacts[order],
        normals=inward[order],
        widths=(x_hi - x_lo)[order],
        poses=poses,
        scores=scores[order],
        antipodal=antipodal[order],
        viable_points=viable[order],
        points_in_region=region[order],
    )


def _antipodal_score(contacts: np.ndarray, inward: np.ndarray, sides: np.ndarray) -> np.ndarray:
    """(M,) smallest cosine between each contact's inward normal and the direction toward
    the centroid of the opposing contacts (Nguyen's condition holds when it exceeds cos atan mu)."""
    neg = contacts[:, sides < 0].mean(axis=1)
    pos = contacts[:, sides > 0].mean(axis=1)
    line = pos - neg
    line /= np.maximum(np.linalg.norm(line, axis=1, keepdims=True), 1e-12)
    direction = np.where(sides[None, :, None] < 0, line[:, None, :], -line[:, None, :])
    return np.min(np.sum(inward * direction, axis=2), axis=1)
