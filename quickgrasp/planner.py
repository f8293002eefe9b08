"""The planner: cloud -> patches -> candidate contacts -> stability cost -> ranked gripper poses."""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from quickgrasp import closure
from quickgrasp.candidates import Candidates, com_line_candidates, find_candidates, fragment_candidates
from quickgrasp.cloud import Cloud, input_near, input_normals, outer_face, prepare_cloud
from quickgrasp.columns import row_dot
from quickgrasp.config import PlannerConfig
from quickgrasp.contact import pinch3_contacts
from quickgrasp.errors import ConfigTypeError
from quickgrasp.gripper import GripperSpec, contact_doubt, get_gripper
from quickgrasp.native import NATIVE
from quickgrasp.pose import approach_frames, find_pose, max_backoff, plane_shifts, support_height
from quickgrasp.quality import grip_load, residuals, stability_cost
from quickgrasp.result import Cause, GraspPlan, Grasps, Status
from quickgrasp.segment import Patches, soft_region_growing

__all__ = ["plan", "plan_with_details", "PlanDetails"]

log = logging.getLogger(__name__)

#: A pinch is accepted first when it is force closure with this share of the friction
#: coefficient: margin against contact errors, since its lines A-B and A-C lean off the normals
#: (on a curved object B and C land off contact 2's tangent plane). 0.75: with 0.6 the level pinches
#: across the hammer's handle at the COM, whose three contacts need about 60-75 % of mu, fell to the
#: second tier on half of Table I's six resamples on a table, and a pinch about 50 mm along the handle
#: won (the top grasps 49.6 mm apart, 8.6 mm now, with the pinch's COM lines beside the COM by
#: robustness_sigma: quickgrasp.candidates.com_line_candidates; the medium clamp's 12.3 -> 8.2 mm).
#: 0.7 keeps the hammer apart; 0.8 moves the scissors' pinches on a table apart (4.7 -> 12.9 mm), and
#: once let through a pear pinch whose B and C sat near their cones' edges (Table I 0.71 / 0.53 at
#: 5 / 10 mm against 1.00 / 0.95 with 0.6). Table I's floating cells are the same with 0.75 as with 0.6.
PINCH_MARGIN = 0.75
#: Shares of the friction coefficient that grade a pinch: the least at which its three contacts are
#: force closure. A returned pinch takes the free approach about its closing line graded best.
PINCH_LEVELS = (0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0)
#: Pose search stops after this many candidates per returned grasp once one grasp is found.
SEARCH_FACTOR = 4
#: The pose search computes the candidates' approach rotations this many at a time, in score order.
FRAME_BLOCK = 32
#: The geometric key among grasps of equal score: the midpoint's distance to the COM less this
#: times the square root of the patch pair's overlap area [m]. Where several grasps pass through
#: the COM (a box's face pairs), the larger face wins by a margin above the sampling noise.
AREA_WEIGHT = 0.5
#: Two-finger grippers: the ranking key adds WIDE_WEIGHT [m] per unit of :func:`predicted_loss` at
#: WIDE_SCALE x ``robustness_sigma`` (8 mm by default): a 0.1 higher predicted loss weighs as much
#: as 10 mm farther from the COM. Measured (Table I, floating, 2F-85): 0.1 m and 2x raise the cells at
#: 0.9 x best achievable from 33 to 37 of 42 (the mustard bottle's base, the tomato can at 10 mm);
#: 0.05 m reached 34, 0.2 m or 2.5x no more. Not for the pinch, whose fingers B and C sit 22 mm
#: beside contact 2, where a wider neighbourhood of contact 2 says nothing about them.
WIDE_WEIGHT = 0.1
WIDE_SCALE = 2.0
#: Surface noise [m] above which the band of equal scores widens (``rank_band``): above the
#: 0.02-0.15 mm that 30 000-point samples of the YCB meshes measure, below the 0.6-1.1 mm of
#: the same samples with 1 mm of depth-camera-like noise along the normals.
BAND_NOISE = 0.0003
#: The grasps returned are ranked again with :func:`fine_loss` at FINE_SCALE x ``robustness_sigma``
#: (2 mm by default) added, times ``robustness_weight``, to their scores (and, as the predicted loss
#: at WIDE_SCALE, WIDE_WEIGHT times it to a two-finger grasp's key): the loss from relief finer
#: than a voxel (the scissors' grip texture, 0.3-0.5 mm high), which the voxel normals average
#: away and the input points still show. Only the returned grasps (a few ms; on every candidate,
#: 10-50 ms, Table I the same) and only on clouds whose noise is at most BAND_NOISE: on a noisier
#: cloud the input points' normals show the noise, not the surface. Measured (Table I, floating):
#: the cells at 0.9 x best achievable from 39 to 40 of 46 (pinch: the tomato can at 10 mm) and
#: from 37 to 38 of 42 (2F-85: the scissors at 2 mm); with the mesh's own normals instead of the
#: input's, the same two.
FINE_SCALE = 0.5
#: ... and only where the input is at least FINE_DENSITY times denser than the voxel cloud: a
#: sparser input shows no relief the voxels miss, only its own normals' sampling noise (the YCB
#: batch's 4 096-point oracle clouds, 2-5 input points per cloud point: there the fine term moved
#: 12 of its 160 grasps, and held 149 -> 147; Table I's 30 000-point clouds give 12-28).
FINE_DENSITY = 8.0
#: Input points in each input point's normal estimate for :func:`fine_loss`.
FINE_NEIGHBORS = 10
#: :func:`fine_loss` weighs the input points of the cloud points within FINE_REACH x its error.
FINE_REACH = 2.5


@dataclass(frozen=True)
class PlanDetails:
    """Intermediate products of one plan, for pictures and debugging."""

    cloud: Cloud
    patches: Patches
    candidates: Candidates


class _Clock:
    def __init__(self) -> None:
        self.start = self.last = time.perf_counter()
        self.times: dict[str, float] = {}

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.times[name] = self.times.get(name, 0.0) + (now - self.last) * 1e3
        self.last = now

    def total(self) -> dict[str, float]:
        return {**self.times, "total": (time.perf_counter() - self.start) * 1e3}


def _residuals(
    points: np.ndarray, normals: np.ndarray, model: str, com: np.ndarray, config: PlannerConfig, torque_length: float
) -> np.ndarray:
    """quality.residuals with the contact parameters of ``config`` (one typed carrier, not a keyword dict)."""
    return residuals(
        points,
        normals,
        com=com,
        model=model,
        friction=config.friction,
        torsion=config.torsion,
        facets=config.cone_facets,
        torque_length=torque_length,
        magnitude=config.force_magnitude,
    )


def _hull(
    points: np.ndarray,
    normals: np.ndarray,
    model: str,
    com: np.ndarray,
    config: PlannerConfig,
    torque_length: float,
    friction: float,
) -> np.ndarray:
    """closure.hull with the contact parameters of ``config`` and ``friction`` (μ, or a margin below it)."""
    return closure.hull(
        points,
        normals,
        com=com,
        model=model,
        friction=friction,
        torsion=config.torsion,
        facets=config.cone_facets,
        torque_length=torque_length,
    )


def _contact_set(
    points: np.ndarray, normals: np.ndarray, model: str, gripper: GripperSpec, lateral: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, str]:
    """Expand (C, 2, 3) contacts to the contact model: pinch3 -> 3 point contacts on the
    tangent plane of contact 2 (for costs before a pose is known)."""
    if model != "pinch3":
        return points, normals, model
    assert lateral is not None
    p, n = pinch3_contacts(points, normals, lateral, gripper.pinch_spacing)
    return p, n, "point"


def _pinch_contacts(
    points: np.ndarray, normals: np.ndarray, lateral: np.ndarray, gripper: GripperSpec, cloud: Cloud
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Finger A at contact 1; B and C ``pinch_spacing`` apart along ``lateral`` around
    contact 2, snapped to the nearest cloud points (on a curved surface they touch it off
    the tangent plane), with the mean normal of each point's neighbourhood.

    Args:
        points, normals: (2, 3) the contact pair and its inward normals.
        lateral: (3,) TCP y, or (S, 3) one per approach.

    Returns:
        (3, 3) points, (3, 3) inward normals, (2,) cloud indices of B and C; with (S, 3) laterals
        (S, 3, 3), (S, 3, 3) and (S, 2).
    """
    lat = np.asarray(lateral, dtype=float)
    single = lat.ndim == 1
    lat = lat.reshape(-1, 3)
    s = len(lat)
    p, n = pinch3_contacts(
        np.broadcast_to(points, (s, 2, 3)), np.broadcast_to(normals, (s, 2, 3)), lat, gripper.pinch_spacing
    )
    _, near = cloud.tree.query(p[:, 1:].reshape(-1, 3))
    nb = cloud.neighbors[near, : min(8, cloud.neighbors.shape[1])]
    smooth = cloud.normals[nb].sum(axis=1)
    p[:, 1:] = cloud.points[near].reshape(s, 2, 3)
    n[:, 1:] = (-smooth / np.linalg.norm(smooth, axis=1, keepdims=True)).reshape(s, 2, 3)
    near = near.reshape(s, 2)
    return (p[0], n[0], near[0]) if single else (p, n, near)


def _lands_on_patch(
    contact: np.ndarray, label: int, frames: np.ndarray, gripper: GripperSpec, cloud: Cloud, patches: Patches
) -> np.ndarray:
    """(S,) bool: for each of the (S, 3, 3) TCP rotations, whether a pinch's fingers B and C
    (``pinch_spacing`` apart along TCP y around ``contact``) both land on the patch ``label``."""
    offset = 0.5 * gripper.pinch_spacing * frames[:, :, 1]  # (S, 3)
    _, near = cloud.tree.query(np.concatenate([contact + offset, contact - offset]))
    return np.all((patches.labels[near] == label).reshape(2, -1), axis=0)


def _default_lateral(points: np.ndarray, config: PlannerConfig) -> np.ndarray:
    """Lateral axis (TCP y) of the preferred approach (from above) for each contact pair."""
    x = points[:, 1] - points[:, 0]
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    up = np.asarray(config.up)
    z = -up - (x @ -up)[:, None] * x
    degenerate = np.linalg.norm(z, axis=1) < 1e-6
    z[degenerate] = np.cross(x[degenerate], [1.0, 0.0, 0.0]) if degenerate.any() else z[degenerate]
    z /= np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
    return np.cross(z, x)


def plan(
    points: npt.ArrayLike,
    *,
    config: PlannerConfig = PlannerConfig(),
    gripper: str | GripperSpec = "2f85",
    normals: npt.ArrayLike | None = None,
    confidence: npt.ArrayLike | None = None,
    com: npt.ArrayLike | None = None,
    viewpoint: npt.ArrayLike | None = None,
) -> GraspPlan:
    """Plan ranked antipodal grasps on an object cloud. Deterministic: no randomness at all.

    Args:
        points: (N, 3) object points, cloud frame [m]; a completed cloud, or a partial one
            together with ``viewpoint``.
        config: planner parameters.
        gripper: a preset name (``"2f85"``, ``"3f-pinch"``) or a :class:`GripperSpec`.
        normals: optional (N, 3) outward normals (estimated when None).
        confidence: optional (N,) belief per point in [0, 1]; contacts prefer high belief.
        com: optional (3,) centre of mass [m]; the centroid otherwise.
        viewpoint: optional (3,) sensor position [m].

    Returns:
        A :class:`GraspPlan`; ``status`` is ``no_grasp`` with a reason when nothing fits.

    Raises:
        InputError: the cloud is unusable (the message names the problem and the fix).
    """
    return plan_with_details(
        points, config=config, gripper=gripper, normals=normals, confidence=confidence, com=com, viewpoint=viewpoint
    )[0]


def plan_with_details(
    points: npt.ArrayLike,
    *,
    config: PlannerConfig = PlannerConfig(),
    gripper: str | GripperSpec = "2f85",
    normals: npt.ArrayLike | None = None,
    confidence: npt.ArrayLike | None = None,
    com: npt.ArrayLike | None = None,
    viewpoint: npt.ArrayLike | None = None,
) -> tuple[GraspPlan, PlanDetails]:
    """:func:`plan`, also returning the prepared cloud, the patches and the candidates (those of the
    search whose plan is returned)."""
    clock = _Clock()
    if not isinstance(config, PlannerConfig):
        raise ConfigTypeError(
            f"config must be a PlannerConfig (quickgrasp.PlannerConfig(...) or "
            f"load_config(path)), got {type(config).__name__}"
        )
    spec = get_gripper(gripper)
    model = spec.planned_model(config.contact_model)
    cloud = prepare_cloud(points, normals=normals, confidence=confidence, com=com, viewpoint=viewpoint, config=config)
    clock.lap("preprocess")
    patches = soft_region_growing(cloud, config)
    clock.lap("segment")
    cands = find_candidates(cloud, patches, spec, config)
    lift = lifts(config)
    if lift:
        # Lifting against gravity favours level squeezes near the COM, often across a handle's
        # rounded sides, which are no patch: the level pairs from those points join the first search.
        more = fragment_candidates(cands, cloud, patches, spec, config)
        if more is not None:
            cands = cands.extended(more)
        # So do the level lines through the COM, which are the same on every sample of the object.
        more = com_line_candidates(cands, cloud, patches, spec, config)
        if more is not None:
            cands = cands.extended(more)
    clock.lap("candidates")
    result, details, closure_found = _search(cloud, patches, cands, spec, model, config, viewpoint, clock)
    if not closure_found and config.support_plane == "auto" and not lift:
        # Without the lift term (gravity_weight 0) and no force-closure grasp: search again, among
        # the level pairs from points on no patch (an object's rims and rounded ends on a table).
        # Not in the first search: ranked with the others without the lift term, they displaced
        # grasps that tolerate contact errors better (Table I with a table, pinch: the banana
        # 1.00 / 0.86 / 0.35 -> 0.87 / 0.62 / 0.21 at 2 / 5 / 10 mm). The second plan is kept when
        # it has a force-closure grasp, or a grasp where the first had none.
        more = fragment_candidates(cands, cloud, patches, spec, config)
        clock.lap("candidates")
        if more is not None:
            retry, retry_details, retry_found = _search(cloud, patches, more, spec, model, config, viewpoint, clock)
            if retry_found or (retry.ok and not result.ok):
                result, details = retry, retry_details
    return replace(result, timing_ms=clock.total()), details


def _search(
    cloud: Cloud,
    patches: Patches,
    cands: Candidates,
    spec: GripperSpec,
    model: str,
    config: PlannerConfig,
    viewpoint: npt.ArrayLike | None,
    clock: _Clock,
) -> tuple[GraspPlan, PlanDetails, bool]:
    """Rank the candidates and search their poses: the plan, its details and whether a grasp
    that is force closure (for the pinch: with the friction margin, PINCH_MARGIN) was found."""
    details = PlanDetails(cloud, patches, cands)
    rejections = dict(cands.rejections)
    torque_length = config.torque_length or cloud.radius
    stats = {
        "points_in": cloud.n_input,
        "points": len(cloud),
        "voxel": cloud.voxel,
        "patches": len(patches),
        "pairs": cands.n_pairs,
        "candidates": len(cands),
        "com": cloud.com,
        "contact_model": model,
        "cost": config.cost,
        "torque_length": torque_length,
        "noise": patches.noise,
    }
    tolerance = rank_band(config.rank_tolerance, patches.noise)
    stats["rank_tolerance"] = tolerance
    k = 3 if model == "pinch3" else 2

    def finish(
        status: Status, reason: str, grasps: Grasps, cause: Cause | None = None, closure_found: bool = False
    ) -> tuple[GraspPlan, PlanDetails, bool]:
        clock.lap("pose")
        if cause not in (None, Cause.ONE_SIDED, Cause.TOO_WIDE) and one_sided(cloud, viewpoint):
            # Whatever filter removed the last candidate, the missing far side is the cause.
            reason = f"{ONE_SIDED_REASON} ({reason})"
            cause = Cause.ONE_SIDED
        result = GraspPlan(
            status=status,
            reason=reason,
            grasps=grasps,
            rejections=rejections,
            timing_ms=clock.total(),
            stats=stats,
            gripper=spec.name,
            cause=cause,
        )
        return result, details, closure_found

    if len(cands) == 0:
        reason, cause = _no_candidate_reason(cloud, patches, cands, spec)
        return finish(Status.NO_GRASP, reason, Grasps.empty(k), cause)

    # Force closure needs the contact line inside both friction cones (Nguyen): drop the rest.
    antipodal = closure.nguyen(cands.points, cands.normals, friction=config.friction)
    rejections["outside_friction_cone"] = int((~antipodal).sum())
    idx = np.flatnonzero(antipodal)
    if len(idx) == 0:
        return finish(
            Status.NO_GRASP,
            f"{len(cands)} candidate contact pairs, none with the contact line inside "
            f"both friction cones (mu = {config.friction})",
            Grasps.empty(k),
            Cause.FRICTION_CONE,
        )
    c_pts, c_nrm = cands.points[idx], cands.normals[idx]
    # The stability cost discriminates only with two hard point contacts: with soft
    # fingers or the pinch every force-closure grasp balances every pure force at the COM
    # and all costs are 0. So the cost uses point contacts unless asked otherwise; the
    # gripper's own model decides the force-closure flags.
    if config.cost_contacts == "point" or model == "point":
        res = _residuals(c_pts, c_nrm, "point", cloud.com, config, torque_length)
    else:
        lateral = _default_lateral(c_pts, config) if model == "pinch3" else None
        q_pts, q_nrm, q_model = _contact_set(c_pts, c_nrm, model, spec, lateral)
        res = _residuals(q_pts, q_nrm, q_model, cloud.com, config, torque_length)
    cost = stability_cost(res, config.cost)
    line = c_pts[:, 1] - c_pts[:, 0]
    line /= np.linalg.norm(line, axis=1, keepdims=True)
    cos1, cos2 = np.sum(c_nrm[:, 0] * line, axis=1), np.sum(-c_nrm[:, 1] * line, axis=1)
    angle = np.arccos(np.clip(np.minimum(cos1, cos2), -1.0, 1.0))
    conf = cands.confidence[idx]
    # Confidence missing at the two contacts, summed: where it is not 0 (a contact on surface the
    # camera did not see) the fingers approach wider (GripperSpec.approach_opening), and the pose
    # search checks them so.
    doubt = contact_doubt(conf)
    score = (
        cost
        + config.confidence_weight * (1.0 - conf)
        + config.alignment_weight * (angle / np.arctan(config.friction)) ** 2
    )
    robust = config.robustness_weight > 0 and config.robustness_sigma > 0
    wide_loss = None
    if robust and model == "pinch3":
        score = score + config.robustness_weight * predicted_loss(cloud, c_pts, line, config, spec.pinch_spacing)
    elif robust:
        loss, wide_loss = predicted_loss(cloud, c_pts, line, config, scales=(1.0, WIDE_SCALE))
        score = score + config.robustness_weight * loss
    if lifts(config):
        # A pinch's B and C, side by side at contact 2, hold torque about the closing line as a couple.
        spacing = spec.pinch_spacing if model == "pinch3" else 0.0
        load = grip_load(c_pts, cloud.com, config.up, config.friction, config.torsion, spacing)
        score = score + config.gravity_weight * (2.0 * config.friction * load - 1.0)
    if config.opening_margin > 0 and config.opening_weight > 0:
        score = score + opening_cost(np.linalg.norm(c_pts[:, -1] - c_pts[:, 0], axis=1), spec, config)
    mid = c_pts.mean(axis=1)
    # Among grasps of equal score, the squeeze line's midpoint nearer the COM wins (less torque
    # about the squeeze line, less slip), less AREA_WEIGHT * sqrt(overlap area): lengths that vary
    # smoothly with the sample, unlike a near-tie of noisy scores or an area's 1 % steps.
    key = np.linalg.norm(mid - cloud.com, axis=1) - AREA_WEIGHT * np.sqrt(cands.overlap_area[idx])
    if wide_loss is not None:
        # Plus WIDE_WEIGHT times the predicted loss at WIDE_SCALE times the contact error: of grasps
        # whose scores tie, the one that also tolerates larger errors goes first (a bottle's base
        # before its shoulder). In the key, not the score, so it orders a band but cannot move
        # grasps in or out of it.
        key = key + WIDE_WEIGHT * wide_loss
    misalign = 2.0 - cos1 - cos2
    clock.lap("quality")

    plane = support_height(cloud, config)
    sensor_dir = None
    if viewpoint is not None:
        d = cloud.com - np.asarray(viewpoint, dtype=float)
        sensor_dir = d / max(np.linalg.norm(d), 1e-12)
    if config.approach_from is not None:  # a preferred direction of travel adds to the sensor's
        prefer = np.asarray(config.approach_from, dtype=float)
        sensor_dir = prefer if sensor_dir is None else sensor_dir + prefer
    fc_model = "point" if model == "pinch3" else model
    poses: dict[int, np.ndarray] = {}
    contact_sets: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    rejections["collision"] = 0
    rejections["support_plane"] = 0
    if model == "pinch3":
        rejections["pinch_not_closure"] = 0
    # Tiers, best first: a pinch that is force closure with a friction margin (its lines A-B and
    # A-C lean off the normals by atan(spacing / 2w), near the cone's edge on small objects),
    # then the rest. Two-finger grasps all go to the first tier.
    tiers: tuple[list[int], list[int]] = ([], [])
    # Pose search budget: once a first-tier grasp exists, look at no more than
    # SEARCH_FACTOR * max_grasps candidates (the rest rank lower anyway).
    budget = SEARCH_FACTOR * config.max_grasps
    # Approach rotations, FRAME_BLOCK candidates at a time in score order (the pose search rarely
    # reaches far down the list), each block at once; and the support plane's back-off for each.
    toward = (cloud.com - mid) / max(cloud.radius, 1e-12)
    n_cand = len(c_pts)
    all_frames = np.empty((n_cand, config.approach_steps, 3, 3))
    all_shifts = None if plane is None else np.empty((n_cand, config.approach_steps))
    framed = np.zeros(n_cand, dtype=bool)
    tier_of: dict[int, int] = {}

    def margin_closure(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Whether pinch contacts ((..., 3, 3)) are force closure with PINCH_MARGIN of the friction."""
        return _hull(points, normals, fc_model, cloud.com, config, torque_length, PINCH_MARGIN * config.friction)

    def pinch_set(o: int, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Candidate ``o``'s three pinch contacts at ``pose``: points, normals, cloud indices."""
        p3, n3, near = _pinch_contacts(c_pts[o], c_nrm[o], pose[:3, 1], spec, cloud)
        return p3, n3, np.concatenate([cands.point_index[idx[o], :1], near])

    def frame(o: int) -> None:
        """Approach rotations and back-offs of the block of candidates (in score order) holding ``o``."""
        start = (int(place[o]) // FRAME_BLOCK) * FRAME_BLOCK
        block = by_score[start : start + FRAME_BLOCK]
        all_frames[block] = approach_frames(
            line[block], up=config.up, steps=config.approach_steps, sensor_dir=sensor_dir, toward=toward[block]
        )
        if all_shifts is not None and plane is not None:
            all_shifts[block] = plane_shifts(spec, c_pts[block][:, :2], all_frames[block], config, plane, doubt[block])
        framed[block] = True

    def pose_search(o: int, keep: slice | np.ndarray = slice(None)) -> Callable[..., tuple[np.ndarray | None, str]]:
        """find_pose for candidate ``o`` over its approaches (``keep``: a subset of them, in that order)."""
        return functools.partial(
            find_pose,
            cloud,
            c_pts[o],
            spec,
            config,
            sensor_dir=sensor_dir,
            plane_height=plane,
            frames=all_frames[o][keep],
            shifts=None if all_shifts is None else all_shifts[o][keep],
            doubt=float(doubt[o]),
        )

    def attempt(o: int) -> None:
        """Pose search for candidate ``o``: on success, its tier goes to ``tier_of``."""
        if not framed[o]:
            frame(o)
        # A candidate whose every approach the support plane blocks: find_pose's first answer.
        if all_shifts is not None and not np.any(all_shifts[o] <= max_backoff(spec)):
            rejections["support_plane"] += 1
            return
        search = pose_search(o)
        landed = False  # a pinch whose B and C land on contact 2's patch
        if model == "pinch3":
            # Fingers B and C on contact 2's patch where an approach allows it, else any approach;
            # the tier is the force closure of the three contacts the pose gives. Pinches whose B and
            # C could not land on the patch used to be searched only when no on-patch pinch was force
            # closure: on a can standing on a table, whose palm keeps the pinch off a level approach
            # at mid-height, an on-patch pinch 20 mm higher that just passed the margin then won on
            # some samples (Table I's resampled tomato soup can on a table: 17.8 -> 3.1 mm).
            # Once for all the searches below: find_pose's approaches are the candidate's frames, in order.
            label = int(patches.labels[cands.point_index[idx[o], 1]])
            on_patch = _lands_on_patch(c_pts[o][1], label, all_frames[o], spec, cloud, patches)
            pose, why = search(allow=lambda frames: on_patch)
            landed = pose is not None
            if pose is None and why != "support_plane":
                pose, off_why = search(allow=lambda frames: ~on_patch)
                why = why if off_why == "refused" else off_why
        else:
            pose, why = search()
        if pose is None:
            rejections[why] += 1
            return
        ok = True
        if model == "pinch3":
            sets = pinch_set(o, pose)
            ok = bool(margin_closure(*sets[:2]))
            if not ok and landed:
                # The first on-patch approach's pinch misses the margin: another on-patch approach whose
                # three contacts make it (B and C turned along the surface): Table I's resampled hammer,
                # floating, 73.7 -> 49.3 mm; the chips can's noisy resamples planned with each cloud's
                # centroid as the COM 11.2 -> 6.9 mm. Not an approach off the patch: there Table I lost
                # the pear, the drill and the hammer (39 -> 36 cells).
                def holds(frames: np.ndarray) -> np.ndarray:
                    q3, m3, _ = _pinch_contacts(c_pts[o], c_nrm[o], frames[:, :, 1], spec, cloud)
                    return on_patch & margin_closure(q3, m3)

                turned, _ = search(allow=holds)
                if turned is not None:
                    turned_sets = pinch_set(o, turned)
                    if margin_closure(*turned_sets[:2]):
                        pose, sets, ok = turned, turned_sets, True
            contact_sets[o] = sets
        poses[o] = pose
        if not ok:
            rejections["pinch_not_closure"] += 1
        tier_of[o] = 0 if ok else 1

    # The band of equal scores is anchored at the best grasp that has a pose, not at the best
    # candidate (whose pose may be blocked): otherwise which grasps count as equal would depend
    # on candidates that cannot be used. So: the candidates in score order until the first
    # first-tier grasp, then every candidate within ``tolerance`` of its score in the geometric
    # order (within the budget), then the rest in ranked order. Without a first-tier grasp,
    # every candidate has been tried.
    s_round = np.round(score, 12)
    by_score = np.lexsort((np.arange(len(score)), np.round(misalign, 12), s_round))
    place = np.empty(len(by_score), dtype=np.int64)
    place[by_score] = np.arange(len(by_score))
    order = rank(score, key, misalign, tolerance)
    seen: set[int] = set()
    anchor = None
    for o in by_score.tolist():
        seen.add(o)
        attempt(o)
        if tier_of.get(o) == 0:
            anchor = float(s_round[o])
            break
    if anchor is not None:
        band = by_score[s_round[by_score] <= anchor + tolerance]
        band = band[rank(score[band], key[band], misalign[band], np.inf)]
        examined = 0
        for o in (*band.tolist(), *order.tolist()):
            if examined >= budget or sum(t == 0 for t in tier_of.values()) >= config.max_grasps:
                break
            if o in seen:
                continue
            seen.add(o)
            examined += 1
            attempt(o)
    # Each tier in ranked order, the bands anchored at the grasps that have a pose.
    for t in range(len(tiers)):
        members = np.asarray(sorted(o for o, tt in tier_of.items() if tt == t), dtype=np.int64)
        if len(members):
            ranked = rank(score[members], key[members], misalign[members], tolerance)
            tiers[t].extend(members[ranked].tolist())
    chosen = [o for tier in tiers for o in tier][: config.max_grasps]
    if chosen and robust and sees_fine_relief(cloud, patches.noise):
        # The grasps to return, ranked again with the relief finer than a voxel (FINE_SCALE),
        # each tier on its own. A pinch's too: at finger A and contact 2 (at its fingers B and C,
        # 11 mm either side of contact 2, Table I lost 3 cells: the strawberry at every sigma).
        # All of them: ranking only the first 4, 6 or 8 again moved 11, 4 or 3 of the top grasps
        # of Table I's 448 clouds x grippers x supports.
        sel = np.asarray(chosen)
        inward = np.stack([line[sel], -line[sel]], axis=1)
        fine = fine_loss(cloud, c_pts[sel], inward, config, FINE_SCALE * config.robustness_sigma)
        score = score.copy()
        score[sel] += config.robustness_weight * fine
        if wide_loss is not None:
            key = key.copy()
            key[sel] += WIDE_WEIGHT * fine
        again = []
        for t in sorted({tier_of[o] for o in chosen}):
            members = np.asarray([o for o in chosen if tier_of[o] == t], dtype=np.int64)
            again.extend(members[rank(score[members], key[members], misalign[members], tolerance)].tolist())
        chosen = again
    if model == "pinch3" and chosen and config.approach_from is None:
        # Each returned pinch turned about its closing line to the free approach whose three contacts
        # are force closure with the least share of the friction (PINCH_LEVELS), within its tier
        # (not when ``approach_from`` asks for a direction of travel, a reach hint, which the
        # first free approach in its order respects). The
        # approach sets where fingers B and C land, and the first free one (from above first) is not
        # always where they hold best: Table I's banana, floating, B and C across the fruit instead of
        # along its top, 0.74 -> 0.89 at 5 mm (400 trials). After the ranking, so the tiers and the
        # order stay those of the first free approach: choosing so in the pose search itself moved
        # pinches into the first tier, and with the approaches off contact 2's patch in that order too
        # Table I lost the hammer at 5 mm and the scissors at 2 mm (0.88 -> 0.65, 0.77 -> 0.60).
        def least_level(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
            """Index into PINCH_LEVELS of the least share at which the pinches are force closure."""
            return closure.least_friction(
                points,
                normals,
                np.asarray(PINCH_LEVELS) * config.friction,
                com=cloud.com,
                model=fc_model,
                torsion=config.torsion,
                facets=config.cone_facets,
                torque_length=torque_length,
            )

        turns = [_pinch_contacts(c_pts[o], c_nrm[o], all_frames[o][:, :, 1], spec, cloud)[:2] for o in chosen]
        q3, m3 = np.stack([t[0] for t in turns]), np.stack([t[1] for t in turns])  # (G, S, 3, 3)
        n_frames = q3.shape[1]
        levels = least_level(
            np.concatenate([q3, np.stack([contact_sets[o][0] for o in chosen])[:, None]], axis=1),
            np.concatenate([m3, np.stack([contact_sets[o][1] for o in chosen])[:, None]], axis=1),
        )
        # Below a pinch's own level only: a first-tier pinch (force closure at PINCH_MARGIN) then
        # stays within the margin, since the level below its own is under the margin too.
        better = levels[:, :n_frames] < levels[:, n_frames:]
        for g, o in enumerate(chosen):
            if not better[g].any():
                continue
            by_level = np.argsort(levels[g, :n_frames], kind="stable")
            by_level = by_level[better[g][by_level]]
            turned, _ = pose_search(o, by_level)()
            if turned is not None:
                poses[o], contact_sets[o] = turned, pinch_set(o, turned)
    if not chosen:
        return finish(
            Status.NO_GRASP,
            f"{len(idx)} force-closure contact pairs, but the gripper collides with the "
            f"cloud ({rejections['collision']}) or the support plane "
            f"({rejections['support_plane']}) at every approach",
            Grasps.empty(k),
            _pose_cause(rejections),
        )

    sel = np.asarray(chosen)
    pose_arr = np.stack([poses[o] for o in chosen])
    g_res, g_cost = res[sel], cost[sel]
    if model == "pinch3":
        g_pts = np.stack([contact_sets[o][0] for o in chosen])
        g_nrm = np.stack([contact_sets[o][1] for o in chosen])
        g_idx = np.stack([contact_sets[o][2] for o in chosen])
    else:
        g_pts, g_nrm = c_pts[sel], c_nrm[sel]
        g_idx = cands.point_index[idx[sel]]
    # Where the closing pads first meet the surface: the outer face of a wall thinner than
    # the voxel, not its averaged middle. The TCP moves with the midpoint along the closing axis.
    x_axis = pose_arr[:, :3, 0]
    offset = outer_face(cloud, g_idx.ravel(), -g_nrm.reshape(-1, 3)).reshape(g_idx.shape)  # (M, k)
    # Each pad travels along the closing axis (finger 1 / A along +x, the others along -x):
    # it meets the outer face offset / cos(normal, axis) earlier.
    cos = np.abs(np.einsum("mkj,mj->mk", g_nrm, x_axis))
    along = offset / np.maximum(cos, 0.5) * np.where(np.arange(g_idx.shape[1]) == 0, -1.0, 1.0)
    g_pts = g_pts + along[..., None] * x_axis[:, None, :]
    pose_arr[:, :3, 3] += (0.5 * (along[:, 0] + along[:, 1:].mean(axis=1)))[:, None] * x_axis
    # Finger 1 (or A) moved along -x and the others along +x widen the grasp.
    widen = along[:, 1:].mean(axis=1) - along[:, 0]
    closure_flags = {
        "nguyen": closure.nguyen(c_pts[sel], c_nrm[sel], friction=config.friction),
        "hull": _hull(g_pts, g_nrm, fc_model, cloud.com, config, torque_length, config.friction),
        "svd": closure.svd_rule(g_pts, g_nrm, com=cloud.com, model=fc_model, threshold=config.svd_threshold),
    }
    widths = np.linalg.norm(c_pts[sel, 1] - c_pts[sel, 0], axis=1) + widen
    grasps = Grasps(
        contacts=g_pts,
        normals=g_nrm,
        widths=widths,
        poses=pose_arr,
        costs=g_cost,
        scores=score[sel],
        residuals=g_res,
        closure=closure_flags,
        confidence=conf[sel],
        patches=cands.pairs[idx[sel]],
        openings=np.array([spec.approach_opening(float(w), float(d)) for w, d in zip(widths, doubt[sel])]),
    )
    reason = (
        f"best of {len(idx)} force-closure contact pairs from {cands.n_pairs} patch pairs: "
        f"width {widths[0] * 1000:.1f} mm, cost {g_cost[0]:.3g}"
    )
    return finish(Status.OK, reason, grasps, closure_found=bool(tiers[0]))


def lifts(config: PlannerConfig) -> bool:
    """Whether the plan weighs lifting against gravity (``gravity_weight``): an object on a
    support plane, whatever the contact model (a pinch's fingers B and C hold the torque about
    its closing line as a couple, :func:`quickgrasp.quality.grip_load`'s ``spacing``)."""
    return config.gravity_weight > 0 and config.support_plane == "auto"


def opening_cost(width: np.ndarray, spec: GripperSpec, config: PlannerConfig) -> np.ndarray:
    """The score a grasp ``width`` [m] wide adds for leaving the fingers little room: 0 up to
    ``config.opening_margin`` below the widest the gripper takes (``max_opening - clearance``), rising
    as the square of the way into that margin to ``config.opening_weight`` at the widest."""
    if not config.opening_margin > 0:
        return np.zeros(np.shape(width))
    widest = spec.max_opening - spec.clearance
    into = (np.asarray(width, dtype=float) - (widest - config.opening_margin)) / config.opening_margin
    return config.opening_weight * np.clip(into, 0.0, 1.0) ** 2


def rank_band(tolerance: float, noise: float) -> float:
    """The band of scores that count as equal on a cloud with surface noise ``noise`` [m]:
    ``tolerance`` up to ``BAND_NOISE``, then growing as ``(noise / BAND_NOISE)^2``.

    The score's alignment term is quadratic in the angle between the contact line and the
    normals, and the normals' error grows in proportion to the noise, so the scores' sampling
    noise grows as its square: on 1 mm of depth noise the clean cloud's 0.02 band no longer
    covers it, and grasps that tie on a clean sample swap from one noisy sample to the next.
    """
    return tolerance * max(1.0, noise / BAND_NOISE) ** 2


def rank(score: np.ndarray, key: np.ndarray, misalign: np.ndarray, tolerance: float) -> np.ndarray:
    """Ranking with a tolerance band: repeatedly take the candidates whose score is within
    ``tolerance`` of the best remaining one and order them by a geometric key (a smooth
    function of where the grasp is and how large its faces are), then the score, the
    misalignment and the index. Scores closer than the sampling noise so no longer decide by
    index or by noise which grasp wins; the key varies smoothly with the sample.

    Args:
        score, key [m], misalign: (C,) float64.

    Returns:
        (C,) int64 candidate indices, best first.
    """
    n = len(score)
    s = np.round(score, 12)
    mis = np.round(misalign, 12)
    by_score = np.lexsort((np.arange(n), mis, s))
    if tolerance <= 0:
        return by_score
    key_q = np.round(key, 4)  # 0.1 mm: float noise cannot reorder equal keys
    out: list[np.ndarray] = []
    rest = by_score
    while len(rest):
        band = rest[s[rest] <= s[rest[0]] + tolerance]
        out.append(band[np.lexsort((band, mis[band], s[band], key_q[band]))])
        rest = rest[s[rest] > s[rest[0]] + tolerance]
    return np.concatenate(out) if out else by_score


def predicted_loss(
    cloud: Cloud,
    contacts: np.ndarray,
    line: np.ndarray,
    config: PlannerConfig,
    spacing: float = 0.0,
    scales: tuple[float, ...] | None = None,
) -> np.ndarray:
    """Predicted probability that a grasp loses force closure when each contact moves by
    ``N(0, s^2 I)``, ``s = config.robustness_sigma`` (what robust force closure measures).

    Two independent causes: the moved contact lands where the surface normal leaves the
    friction cone around the contact line (estimated per contact as the Gaussian-weighted
    share of cloud normals within 2.5 s whose inward direction is outside the cone), and
    the contact line tilts by about ``|dt| / w`` for contacts ``w`` apart, which leaves a
    cone of half-angle ``atan(mu)`` with probability ``exp(-(mu w)^2 / (4 s^2))`` (dt the
    difference of two tangential displacements).

    Args:
        contacts: (C, 2, 3) contact points [m]; line: (C, 3) unit closing directions.
        spacing: a pinch's B-C spacing [m]: its closing lines run from A to B and C, so the
            tilt term uses ``sqrt(w^2 + (spacing / 2)^2)`` for the width.
        scales: several multiples of ``robustness_sigma`` at once (one neighbourhood search,
            at the largest); None: the one error ``robustness_sigma``.

    Returns:
        (C,) float64 in [0, 1]; with ``scales``, (len(scales), C).
    """
    sigmas = config.robustness_sigma * np.asarray((1.0,) if scales is None else scales, dtype=float)
    cos_cone = np.cos(np.arctan(config.friction))
    flat = np.ascontiguousarray(contacts.reshape(-1, 3), dtype=np.float64)
    sizes, members = cloud.tree.query_ball_flat(flat, 2.5 * float(sigmas.max()))
    # Inward normals must lie within the cone around +line (finger 1) or -line (finger 2).
    directions = np.ascontiguousarray(np.stack([line, -line], axis=1).reshape(-1, 3), dtype=np.float64)
    # Each scale's neighbourhood is its own 2.5 s ball, as if searched at that radius.
    limits = np.array([(2.5 * s) ** 2 for s in sigmas.tolist()])
    sigma2 = np.array([s * s for s in sigmas.tolist()])
    bad, total = _face_weights(cloud, flat, sizes, members, directions, cos_cone, limits, sigma2)
    width = np.linalg.norm(contacts[:, 1] - contacts[:, 0], axis=1)
    # A pinch's closing lines run from A to B and to C, half the spacing beside contact 2.
    width = np.sqrt(width * width + (0.5 * spacing) ** 2)
    losses = []
    for i, s in enumerate(sigmas.tolist()):
        face = (bad[i] / np.maximum(total[i], 1e-300)).reshape(-1, 2)
        tilt = np.exp(-((config.friction * width) ** 2) / (4.0 * s * s))
        losses.append(1.0 - (1.0 - face[:, 0]) * (1.0 - face[:, 1]) * (1.0 - tilt))
    return losses[0] if scales is None else np.stack(losses)


@functools.cache
def _c_exp_is_numpys() -> bool:
    """Whether the C library's exp (Python's ``math.exp``, the compiled kernels' ``exp``) gives
    NumPy's bits on a probe of the arguments :func:`predicted_loss` takes (0 down to -3.2)."""
    probe = -np.linspace(0.0, 3.2, 4001)
    return bool(np.array_equal(np.exp(probe), np.array([math.exp(v) for v in probe.tolist()])))


def _face_weights(
    cloud: Cloud,
    queries: np.ndarray,
    sizes: np.ndarray,
    members: np.ndarray,
    directions: np.ndarray,
    cos_cone: float,
    limits: np.ndarray,
    sigma2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`predicted_loss`'s Gaussian-weighted sums per scale and query, (S, Q) each: of the
    weights ``exp(-d2 / (2 sigma2))`` of the query's neighbours (``members``, ``sizes`` of them a
    query, query after query) within ``limits`` (squared), and of those whose inward normal leaves
    the cone about the query's direction. Compiled as ``face_weights`` when the package was built
    with a compiler: the same arithmetic, and the same bits, as it runs only where C's exp is
    NumPy's (:func:`_c_exp_is_numpys`; NumPy has its own exp for AVX-512 machines)."""
    shape = (len(limits), len(queries))
    if NATIVE is not None and _c_exp_is_numpys():
        bad, total = np.empty(shape), np.empty(shape)
        NATIVE.face_weights(
            np.ascontiguousarray(cloud.points, dtype=np.float64),
            np.ascontiguousarray(cloud.normals, dtype=np.float64),
            queries,
            sizes,
            members,
            directions,
            float(cos_cone),
            limits,
            sigma2,
            bad,
            total,
        )
        return bad, total
    owner = np.repeat(np.arange(len(queries)), sizes)
    rel = cloud.points[members] - queries[owner]
    d2 = row_dot(rel, rel)
    outside = row_dot(-cloud.normals[members], np.repeat(directions, sizes, axis=0)) < cos_cone
    bad, total = np.zeros(shape), np.zeros(shape)
    for i, (limit, s2) in enumerate(zip(limits.tolist(), sigma2.tolist())):
        weight = np.where(d2 <= limit, np.exp(-0.5 * d2 / s2), 0.0)
        bad[i] = np.bincount(owner, weights=weight * outside, minlength=len(queries))
        total[i] = np.bincount(owner, weights=weight, minlength=len(queries))
    return bad, total


def sees_fine_relief(cloud: Cloud, noise: float) -> bool:
    """Whether the input points can show relief finer than a voxel: kept (``raw_points``), no
    noisier than ``BAND_NOISE`` (``noise``: the surface noise the region growing measured) and
    at least ``FINE_DENSITY`` input points per cloud point."""
    if cloud.raw_points is None or cloud.raw_owner is None or noise > BAND_NOISE:
        return False
    return len(cloud.raw_runs[0]) >= FINE_DENSITY * len(cloud)


def fine_loss(
    cloud: Cloud, contacts: np.ndarray, inward: np.ndarray, config: PlannerConfig, sigma: float
) -> np.ndarray:
    """Predicted probability that a grasp loses force closure because a contact moved by
    ``N(0, sigma^2 I)`` lands where relief finer than a voxel tilts the surface out of the
    friction cone around the direction it is pressed in: :func:`predicted_loss`'s face term over
    the input points of the cloud points within ``FINE_REACH`` sigma, with their own normals
    (:func:`quickgrasp.cloud.input_normals`) instead of the voxel cloud's.

    Args:
        contacts: (C, k, 3) contact points [m]; inward: (C, k, 3) unit directions each contact
            is pressed in (a parallel jaw: the closing line at finger 1, its reverse at finger 2).
        sigma: the contact error [m].

    Returns:
        (C,) float64 in [0, 1]: one minus the product over the contacts of keeping each;
        zeros when the cloud kept no input points.
    """
    flat = contacts.reshape(-1, 3)
    sizes, rows, d2 = input_near(cloud, flat, FINE_REACH * sigma)
    if len(rows) == 0:  # no input points kept (or no contacts)
        return np.zeros(len(contacts))
    normals = input_normals(cloud, rows, FINE_NEIGHBORS)
    owner = np.repeat(np.arange(len(flat)), sizes)
    direction = np.repeat(inward.reshape(-1, 3), sizes, axis=0)
    outside = row_dot(-normals, direction) < np.cos(np.arctan(config.friction))
    weight = np.exp(-0.5 * d2 / (sigma * sigma))
    bad = np.bincount(owner, weights=weight * outside, minlength=len(flat))
    total = np.bincount(owner, weights=weight, minlength=len(flat))
    face = np.where(total > 0, bad / np.maximum(total, 1e-300), 0.0).reshape(contacts.shape[:2])
    return 1.0 - np.prod(1.0 - face, axis=1)


#: A cloud seen from a viewpoint is one-sided when fewer than this share of its view-ray
#: bins hold two depth layers (a complete object: most bins; a single view: almost none).
ONE_SIDED_LAYERS = 0.2
ONE_SIDED_REASON = "only one side of the object was observed: complete the cloud or add a view"


def one_sided(cloud: Cloud, viewpoint: npt.ArrayLike | None) -> bool:
    """True when the cloud shows only one side of the object.

    With a viewpoint: bin the points by their direction from the sensor (cells of two
    voxels at the object's range) and sort each bin by depth. A ray through a complete
    object meets its surface twice: the bin holds two depth layers with a gap between
    them (more than ``3 voxels``); a single view gives one layer. One-sided when fewer
    than ``ONE_SIDED_LAYERS`` of the bins hold two layers. Without a viewpoint: the mean
    outward normal of a closed, evenly sampled surface is ~0, of a single view's shell
    about 0.5 or more.
    """
    if viewpoint is None:
        return bool(np.linalg.norm(cloud.normals.mean(axis=0)) > 0.4)
    vp = np.asarray(viewpoint, dtype=float).reshape(3)
    ray = cloud.points - vp
    depth = np.linalg.norm(ray, axis=1)
    axis = cloud.com - vp
    axis /= max(float(np.linalg.norm(axis)), 1e-12)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    frame = np.stack([u, np.cross(axis, u)], axis=1)  # image-plane axes
    uv = (ray / depth[:, None]) @ frame * float(np.median(depth))  # [m] at the object's range
    cells = np.floor((uv - uv.min(axis=0)) / (2.0 * cloud.voxel)).astype(np.int64)
    key = cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1]
    order = np.lexsort((depth, key))
    key, depth = key[order], depth[order]
    same = key[1:] == key[:-1]
    gap = same & (np.diff(depth) > 3.0 * cloud.voxel)
    bins = np.unique(key[1:][same])
    if len(bins) == 0:
        return True
    layered = np.unique(key[1:][gap])
    return bool(len(layered) < ONE_SIDED_LAYERS * len(bins))


def _pose_cause(rejections: dict[str, int]) -> Cause:
    """The filter that removed most candidates at the pose stage."""
    counts = {
        Cause.COLLISION: rejections.get("collision", 0),
        Cause.SUPPORT_PLANE: rejections.get("support_plane", 0),
    }
    return max(counts, key=lambda c: counts[c])  # first of equal counts: collision


def _no_candidate_reason(cloud: Cloud, patches: Patches, cands: Candidates, gripper: GripperSpec) -> tuple[str, Cause]:
    r = cands.rejections
    if len(patches) < 2:
        return (
            f"soft region growing found {len(patches)} planar patch(es) on {len(cloud)} points; "
            "a grasp needs two opposite patches (is the cloud complete?)",
            Cause.TOO_FEW_PATCHES,
        )
    extent = cloud.extent
    if r.get("too_wide", 0) and np.min(extent) > gripper.max_opening - gripper.clearance:
        return (
            f"the object is wider than the {gripper.name} opening everywhere: its smallest extent "
            f"is {np.min(extent) * 1000:.0f} mm, the gripper opens {gripper.max_opening * 1000:.0f} mm",
            Cause.TOO_WIDE,
        )
    parts = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in r.items() if v)
    return f"no anti-parallel, overlapping patch pair fits the {gripper.name} ({parts})", Cause.NO_PATCH_PAIR
