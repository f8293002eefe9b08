"""Candidate contacts from anti-parallel, overlapping patch pairs (paper §II-B)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quickgrasp.cloud import Cloud
from quickgrasp.columns import row_dot
from quickgrasp.config import PlannerConfig
from quickgrasp.contact import contact_frames
from quickgrasp.gripper import GripperSpec
from quickgrasp.pose import TIP_MARGIN
from quickgrasp.segment import Patches
from quickgrasp.spatial import PointIndex

__all__ = ["Candidates", "find_candidates", "fragment_candidates", "MAX_PATCH_PAIRS"]

#: Most patch pairs whose overlap is examined (each costs a neighbour index): beyond it, the pairs
#: of the largest patches are kept. Real objects have tens of patches and never reach it;
#: a noisy cloud with tiny patches (``min_patch_points = 3``) would otherwise run for minutes.
MAX_PATCH_PAIRS = 1000

#: Normal shooting looks at this many cloud points around where the line meets the partner.
SHOOT_NEIGHBOURS = 12
#: Level pairs (objects on a support plane) start where a patch's normal is within this
#: many degrees of horizontal.
LEVEL_TILT = 30.0
#: A level pair's far contact off every patch is kept where the normals of its 8 nearest
#: points agree this well (mean resultant length).
LEVEL_FAR_AGREEMENT = 0.8
#: A patch pair's first contacts (the overlap point nearest the COM's projection on the common
#: plane, and its partner) slide in that plane onto the projection when it lies within this many
#: sampling steps of them, less and less up to twice as far, not at all beyond: a downsampled
#: cloud's points lie on voxel layers (6 mm apart on a 30 000-point chips can), so the contact
#: nearest the COM jumped between the layers on either side of it from one sample to the next.
#: Within a step of a sample the contact stays on its patch; the taper keeps the contacts
#: continuous in the sample, and a COM whose projection misses the overlap moves nothing.
SLIDE_STEPS = 1.0
#: A grasp that lifts against gravity (an object on a support plane) is also offered
#: level closing lines through the COM: this many directions over 180 degrees from the principal
#: axis of the object's footprint, each through the COM and one voxel to either side of it at the
#: COM's height, the contacts where a line crosses the surface. Patch pairs, level rays and fragment
#: pairs start from points of the sample, which move from one sample to the next: on a hammer's
#: round handle the pairs near the COM come and go, and with them the top grasp (18.6 mm apart on
#: Table I's six resampled clouds, on a table). These lines are fixed to the object, so every sample
#: offers nearly the same level squeezes across the COM, the ones the lift term prefers: the hammer's
#: top grasps 9.0 mm apart, the mustard bottle's 0.4 mm (was 4.7); 12 of the 15 objects the 2F-85
#: spans within 10 mm on a table (was 11), 11 with depth noise (was 10). For the pinch before it had
#: the lift term they displaced grasps that tolerate contact errors better (Table I on a table:
#: 31 -> 26 cells at 0.9 x best; the pear at 10 mm 0.97 -> 0.53); with it, the lines through the COM
#: and one voxel beside it brought its resampled pinches with depth noise within 10 mm for 13 of 16
#: objects (was 10).
COM_LINES = 12
#: Each direction's lines also run parallel to it every voxel out to this far [m] to either side of
#: the COM, where they cross the surface only twice between the pads (one solid part; lines through
#: the COM and one voxel beside it need not). A level squeeze the lift term prefers can lie beside the
#: COM rather than through it: the drill's across its body 20-25 mm from it, which the per-patch level
#: seeds offered on some samples only (Table I's six resampled clouds on a table: 15.5 -> 3.3 mm; the
#: YCB batch squeezes it at 44 mm on all 10 poses and holds it on 10, was 9); 15 mm still misses it,
#: 20-40 mm measure alike. Without the two crossings the scissors were squeezed across both handle
#: rings (79 mm) on 3 of the batch's 10 poses, and dropped on one: the blades swung down about the
#: squeeze line, held only by the rings' thin rims. Not for the pinch, whose fingers B and C,
#: ``pinch_spacing`` apart across its closing line, straddle these lines already: offered them too, its
#: resampled pinches of the clamp on a table spread 12.3 -> 55.4 mm.
COM_LINE_SPAN = 0.020
#: The lines through the COM (not those beside it) also lean this far [deg] up and down from each
#: level direction. On a table the best squeezes of a lying banana lean 20-30 deg, across its tilted
#: cross-section, and the patch pairs offer them at a lean that varies with the sample; whether the
#: table then lets the pads reach them does too (a back-off of 16.1 mm is within the 16.75 mm the
#: 2F-85's pads allow, 20.7 mm is not), and where it blocked them a level squeeze 11 mm along the
#: banana won. Lines fixed to the object give every sample a leaning squeeze across the COM that the
#: table allows. Measured on a table, how far apart the 2F-85's top grasps are over six resamples:
#:   banana, Table I's samples: 11.6 -> 8.3 mm (with 1 mm of depth noise 17.8 -> 14.0);
#:   banana, the stability test's samples (tests/quickgrasp/test_stability_ycb.py): 8.1 -> 0.0 (9.0 -> 9.2);
#:   hammer, Table I's: 6.4 -> 0.5 (2.8 -> 2.5); the stability test's: 11.4 -> 1.6 (5.8 -> 1.2).
#: The pinch's tops move by at most 0.2 mm on clean samples (its tennis ball 0.4 -> 0.5 mm). Other
#: leans, measured the same way: 10 and 20 deg moved the stability test's noisy drill 5.7 -> 20.2 mm
#: and left its banana 12.0 mm apart; 10, 15 and 20 deg moved the drill too (20.2); 12 or 18 deg alone
#: left the banana 12.0 or 10.3 mm apart. Leaning lines beside the COM too (a voxel, 5.7 mm on the
#: hammer): the winner moved between the three from sample to sample (the hammer on Table I's
#: samples 6.4 -> 11.4 mm, at 10 and 20 deg).
COM_LINE_TILTS = (15.0,)
#: :func:`_march` asks first for the middle point of every MARCH_GROUP points along a line (odd).
MARCH_GROUP = 5
#: The fragment pairs (in the first search of a grasp that lifts; without the lift term, the second
#: search, when the first finds no force-closure grasp) are level pairs from up to this many points
#: on no patch: the rims, rounded ends and thin walls of an object on a
#: table (a scissors' handle rings, a clamp's arm tips) fall below ``min_patch_points`` and give
#: the per-patch seeds none. Measured on the six resampled YCB clouds of the stability test: from
#: 8 seeds on, the scissors (2F-85) and the medium clamp (pinch) get a grasp on 6 of 6 (was 1 of 6
#: each); more seeds put more near-equal rim grasps into the score band (the scissors' top grasps
#: 13 mm apart at 16, 30-34 mm at 64-128).
LEVEL_FRAGMENT_SEEDS = 16
#: A point takes part in those pairs where the normals of its 8 nearest points have at least this
#: mean resultant length: 2 / pi, that of normals turning evenly through a half circle, so a
#: rounded end or rim seen at the voxel scale passes (a clamp's arm tip: about 0.7), while two
#: opposite faces mixed at a thin blade's edge average toward 0. With LEVEL_FAR_AGREEMENT (0.8)
#: instead, the clamp keeps a grasp on 5 of the 6 samples.
FRAGMENT_AGREEMENT = 2.0 / math.pi


@dataclass(frozen=True)
class Candidates:
    """C contact pairs sampled inside the overlap regions of anti-parallel patch pairs.

    Attributes:
        points: (C, 2, 3) contact points [m]: the cloud points ``point_index``, except a patch
            pair's first contacts, slid along the common plane onto the COM's projection
            (``SLIDE_STEPS``); each such pair is offered once more, unslid, after all the others.
        normals: (C, 2, 3) INWARD unit normals at the contacts.
        point_index: (C, 2) int64 indices of the contact points in the cloud.
        pairs: (C, 2) int64 patch indices (i, j) each candidate came from.
        overlap_area: (C,) float64 projected overlap of the pair [m^2].
        confidence: (C,) float64 mean belief of the two contact neighbourhoods.
        n_pairs: patch pairs that passed every test.
        rejections: counts per filter.
    """

    points: np.ndarray
    normals: np.ndarray
    point_index: np.ndarray
    pairs: np.ndarray
    overlap_area: np.ndarray
    confidence: np.ndarray
    n_pairs: int
    rejections: dict[str, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @classmethod
    def empty(cls, rejections: dict[str, int] | None = None) -> Candidates:
        """No candidates (with the filters' counts)."""
        none = np.zeros((0, 2), np.int64)
        return cls(
            np.zeros((0, 2, 3)),
            np.zeros((0, 2, 3)),
            none,
            none.copy(),
            np.zeros(0),
            np.zeros(0),
            0,
            {} if rejections is None else rejections,
        )

    def extended(self, more: Candidates) -> Candidates:
        """These candidates followed by ``more`` (with this set's pair count and rejections)."""
        return Candidates(
            points=np.concatenate([self.points, more.points]),
            normals=np.concatenate([self.normals, more.normals]),
            point_index=np.concatenate([self.point_index, more.point_index]),
            pairs=np.concatenate([self.pairs, more.pairs]),
            overlap_area=np.concatenate([self.overlap_area, more.overlap_area]),
            confidence=np.concatenate([self.confidence, more.confidence]),
            n_pairs=self.n_pairs,
            rejections=self.rejections,
        )


def _first_of_each(pairs: np.ndarray, n: int) -> np.ndarray:
    """Ascending positions of the first of each distinct row of (L, 2) cloud point indices (< ``n``):
    ``np.unique(pairs, axis=0, return_index=True)``'s, sorted, from one integer key per row."""
    key = pairs[:, 0].astype(np.int64) * (n + 1) + pairs[:, 1]
    return np.sort(np.unique(key, return_index=True)[1])


def _spread(order: np.ndarray, xy: np.ndarray, count: int) -> list[int]:
    """Deterministic farthest-point subset of ``order`` (starting with its first element)."""
    chosen = [int(order[0])]
    if count == 1 or len(order) == 1:
        return chosen
    pts = xy[order]
    rel = pts - pts[0]
    d = np.sqrt(row_dot(rel, rel))  # np.linalg.norm's bits
    for _ in range(min(count, len(order)) - 1):
        nxt = int(np.argmax(d))  # first maximum: lowest position in ``order`` on ties
        if d[nxt] <= 0:
            break
        chosen.append(int(order[nxt]))
        rel = pts - pts[nxt]
        d = np.minimum(d, np.sqrt(row_dot(rel, rel)))
    return chosen


def find_candidates(
    cloud: Cloud, patches: Patches, gripper: GripperSpec, config: PlannerConfig = PlannerConfig()
) -> Candidates:
    """Anti-parallel patch pairs that the gripper can span, and contacts inside their overlap.

    For patches i, j with outward normals ``n_i . n_j < -cos(antiparallel_angle)`` the
    common normal is ``n = (n_i - n_j) / |n_i - n_j|``. Both patches are projected on
    the common plane (``P = I - n n^T``); their overlap is the set of points of each patch
    whose projection lies within 1.5 voxels of a projection of the other. Contacts are
    sampled in the overlap of patch i: the point nearest to the centre of mass's
    projection, then a farthest-point spread; each pairs with the overlap point of
    patch j nearest along the common normal.
    """
    rejections = {
        "not_antiparallel": 0,
        "not_facing": 0,
        "too_wide": 0,
        "too_narrow": 0,
        "no_overlap": 0,
        "small_overlap": 0,
        "pair_budget": 0,
    }
    p = len(patches)
    if p < 2:
        return Candidates.empty(rejections)
    nrm = patches.normals
    cos_limit = -math.cos(math.radians(config.antiparallel_angle))
    ii, jj = np.triu_indices(p, k=1)
    anti = np.sum(nrm[ii] * nrm[jj], axis=1) < cos_limit
    rejections["not_antiparallel"] = int((~anti).sum())
    ii, jj = ii[anti], jj[anti]
    common = nrm[ii] - nrm[jj]
    common /= np.linalg.norm(common, axis=1, keepdims=True)
    sep = np.sum((patches.centroids[ii] - patches.centroids[jj]) * common, axis=1)
    facing = sep > 0  # patch i's outward normal points away from patch j: grasp from outside
    rejections["not_facing"] = int((~facing).sum())
    max_width = gripper.max_opening - gripper.clearance
    # Patch centroids are a first cut; exact widths are checked per contact below.
    slack = 2 * config.plane_tolerance + 2 * cloud.voxel
    too_wide = facing & (sep > max_width + slack)
    rejections["too_wide"] = int(too_wide.sum())
    keep = facing & ~too_wide
    ii, jj, common = ii[keep], jj[keep], common[keep]
    if len(ii) > MAX_PATCH_PAIRS:
        sizes = np.asarray(patches.sizes)
        smaller = np.minimum(sizes[ii], sizes[jj])
        kept = np.sort(np.lexsort((np.arange(len(ii)), -smaller))[:MAX_PATCH_PAIRS])
        rejections["pair_budget"] = len(ii) - MAX_PATCH_PAIRS
        ii, jj, common = ii[kept], jj[kept], common[kept]

    pts = cloud.points
    # A cloud sparser than the voxel (a 2 000-point sample) has gaps of its own spacing.
    step = max(cloud.voxel, cloud.spacing)
    radius = 1.5 * step
    cell = step * step
    out_idx: list[tuple[int, int]] = []
    out_pairs: list[tuple[int, int]] = []
    out_area: list[float] = []
    out_shift: list[np.ndarray] = []
    n_pairs = 0
    no_shift = np.zeros((2, 3))
    frames = contact_frames(common)  # (P, 3, 3) columns t1, t2, n: row by row, each pair's own bits
    for i, j, n, frame in zip(ii.tolist(), jj.tolist(), common, frames):
        basis = frame[:, :2]
        mi, mj = patches.members[i], patches.members[j]
        xi, xj = pts[mi] @ basis, pts[mj] @ basis  # (., 2) projections on the common plane
        lo = np.maximum(xi.min(axis=0), xj.min(axis=0)) - radius
        hi = np.minimum(xi.max(axis=0), xj.max(axis=0)) + radius
        if np.any(lo >= hi):
            rejections["no_overlap"] += 1
            continue
        tree_j = PointIndex(xj)
        dist_i, near_j = tree_j.query(xi, k=1, distance_upper_bound=radius)
        in_i = np.flatnonzero(np.isfinite(dist_i))
        if len(in_i) == 0:
            rejections["no_overlap"] += 1
            continue
        overlap = len(in_i) * cell
        if overlap < config.min_overlap_area:
            rejections["small_overlap"] += 1
            continue
        target = cloud.com @ basis
        d_target = np.linalg.norm(xi[in_i] - target, axis=1)
        order = in_i[np.lexsort((in_i, d_target))]
        chosen = _spread(order, xi, config.contacts_per_pair)
        widths = np.abs((pts[mi[chosen]] - pts[mj[near_j[chosen]]]) @ n)
        ok = widths <= max_width
        if not ok.any():
            rejections["too_wide"] += 1
            continue
        if (widths[ok] < gripper.min_opening).all():
            rejections["too_narrow"] += 1
            continue
        n_pairs += 1
        # The first contacts (nearest the COM's projection) slide onto it: SLIDE_STEPS.
        toward = target - np.stack([xi[chosen[0]], xj[near_j[chosen[0]]]])
        reach = np.sqrt(row_dot(toward, toward)) / (SLIDE_STEPS * step)
        slide = (toward * np.clip(2.0 - reach, 0.0, 1.0)[:, None]) @ basis.T  # (2, 3)
        for k, (c, good) in enumerate(zip(chosen, ok)):
            if good:
                out_idx.append((int(mi[c]), int(mj[near_j[c]])))
                out_pairs.append((i, j))
                out_area.append(overlap)
                out_shift.append(slide if k == 0 else no_shift)
    level = (
        _ray_pairs(cloud, patches, config, max_width, gripper.min_opening, level=True)
        if config.support_plane == "auto"
        else np.zeros((0, 2), np.int64)
    )
    rays = _ray_pairs(cloud, patches, config, max_width, gripper.min_opening, level=False)
    if not out_idx and not len(level) and not len(rays):
        return Candidates.empty(rejections)
    index = np.asarray(out_idx, dtype=np.int64).reshape(-1, 2)
    pairs = np.asarray(out_pairs, dtype=np.int64).reshape(-1, 2)
    area = np.asarray(out_area, dtype=float)
    shift = np.asarray(out_shift, dtype=float).reshape(-1, 2, 3)
    if len(rays):
        # Normal-ray pairs join the patch pairs (and their refinement); "area": the smaller patch's.
        lab = patches.labels[rays]
        index = np.concatenate([index, rays])
        pairs = np.concatenate([pairs, lab])
        area = np.concatenate([area, np.minimum(patches.sizes[lab[:, 0]], patches.sizes[lab[:, 1]]) * cell])
        shift = np.concatenate([shift, np.zeros((len(rays), 2, 3))])
    local_conf, smooth = _neighbourhood(cloud, patches, index)
    if config.normal_shooting and len(index):
        extra = _shoot(cloud, patches, index, pairs, smooth, max_width, gripper.min_opening)
        if len(extra):
            # Keep the first of duplicates: the originals, then the refined in order.
            both = np.concatenate([index, extra[:, 1:]])
            first = _first_of_each(both, len(cloud.points))
            src = np.concatenate([np.arange(len(index)), extra[:, 0]])[first]
            moved = np.concatenate([shift, np.zeros((len(extra), 2, 3))])[first]
            index, pairs, area, shift = both[first], pairs[src], area[src], moved
            local_conf, smooth = _neighbourhood(cloud, patches, index)
    if len(level):
        index, pairs, area, kept = _append_level(cloud, patches, config, index, pairs, area, level)
        shift = np.concatenate([shift, np.zeros((len(level), 2, 3))])[kept]
        local_conf, smooth = _neighbourhood(cloud, patches, index)
    # The slid pairs stay on offer where they were sampled too (after every other candidate): where
    # the slide costs a pinch its fingers' friction margin, the original keeps it.
    slid = np.flatnonzero(np.any(shift != 0.0, axis=(1, 2)))
    if len(slid):
        index, pairs, area = (np.concatenate([a, a[slid]]) for a in (index, pairs, area))
        local_conf, smooth = (np.concatenate([a, a[slid]]) for a in (local_conf, smooth))
        shift = np.concatenate([shift, np.zeros((len(slid), 2, 3))])
    return Candidates(
        points=pts[index] + shift,
        normals=-smooth,
        point_index=index,
        pairs=pairs,
        overlap_area=area,
        confidence=local_conf.mean(axis=1),
        n_pairs=n_pairs,
        rejections=rejections,
    )


def fragment_candidates(
    cands: Candidates, cloud: Cloud, patches: Patches, gripper: GripperSpec, config: PlannerConfig
) -> Candidates | None:
    """The level pairs of :func:`_fragment_pairs` (from points on no patch) that are not among
    ``cands``: for the first search of a grasp that lifts against gravity
    (:func:`quickgrasp.planner.lifts`), or without the lift term for the planner's second search on
    a support plane when the first (``cands``) finds no force-closure grasp. None when there is no
    plane or none is new."""
    if config.support_plane != "auto":
        return None
    fragment = _fragment_pairs(cloud, patches, config, gripper.max_opening - gripper.clearance, gripper.min_opening)
    return _new_level(cands, cloud, patches, config, fragment, np.zeros((len(fragment), 2, 3)))


def com_line_candidates(
    cands: Candidates, cloud: Cloud, patches: Patches, gripper: GripperSpec, config: PlannerConfig
) -> Candidates | None:
    """The pairs on the ``COM_LINES`` closing lines through the COM, level and leaning
    (:func:`_com_lines`), whose nearest points are not a pair of ``cands``, for a grasp that lifts
    against gravity (:func:`quickgrasp.planner.lifts`). None when there is no plane or none is new."""
    if config.support_plane != "auto":
        return None
    # A pinch's fingers B and C, pinch_spacing apart across its closing line, straddle the lines beside
    # the COM already: it takes the lines through the COM and beside it only (planned as a pinch: the
    # contact model the planner resolves, as for the lift term's spacing), beside it by the contact
    # error the planner weighs (robustness_sigma) where that is less than a voxel. Three squeezes
    # within that error of each other are one grasp, and which of them wins is the sample's noise: one
    # voxel beside the COM (5.7 mm on the hammer) put the resampled pinches on the outer two, 11.4 mm
    # apart (Table I's six resamples on a table, with PINCH_MARGIN 0.75: 10.9 -> 8.6 mm).
    pinch = gripper.planned_model(config.contact_model) == "pinch3"
    span = 0.0 if pinch else COM_LINE_SPAN
    beside = config.robustness_sigma if pinch else None
    lines, onto = _com_lines(cloud, config, gripper.max_opening - gripper.clearance, gripper.min_opening, span, beside)
    return _new_level(cands, cloud, patches, config, lines, onto)


def _new_level(
    cands: Candidates, cloud: Cloud, patches: Patches, config: PlannerConfig, level: np.ndarray, onto: np.ndarray
) -> Candidates | None:
    """Candidates from the (L, 2) pairs of cloud points (level, or on the leaning lines through the
    COM) whose pair is not among ``cands`` (the
    first of duplicates), each contact moved by its (L, 2, 3) ``onto``; None when none is new."""
    both = np.concatenate([cands.point_index, level])
    first = _first_of_each(both, len(cloud.points))
    new = first[first >= len(cands)] - len(cands)
    if not len(new):
        return None
    none = np.zeros((0, 2), np.int64)
    index, pairs, area, kept = _append_level(cloud, patches, config, none, none, np.zeros(0), level[new])
    local_conf, smooth = _neighbourhood(cloud, patches, index)
    return Candidates(
        points=cloud.points[index] + onto[new][kept],
        normals=-smooth,
        point_index=index,
        pairs=pairs,
        overlap_area=area,
        confidence=local_conf.mean(axis=1),
        n_pairs=cands.n_pairs,
        rejections=cands.rejections,
    )


def _append_level(
    cloud: Cloud,
    patches: Patches,
    config: PlannerConfig,
    index: np.ndarray,
    pairs: np.ndarray,
    area: np.ndarray,
    level: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Contact pairs ``index`` (C, 2) with their patch ``pairs`` and ``area``, then the ``level``
    (L, 2) pairs that are not among them (the first of duplicates kept), with their labels.

    Returns:
        index, pairs, area of the union, and the positions in ``[index; level]`` it kept.
    """
    # Level grasps go after the others; their "area" is the smaller patch's, a proxy for the
    # overlap they were not measured with.
    both = np.concatenate([index, level])
    first = _first_of_each(both, len(cloud.points))
    lab = patches.labels[level]
    # A far side on no patch (label -1) is a fragment below ``min_patch_points``.
    sizes = np.append(np.asarray(patches.sizes), config.min_patch_points - 1)  # [-1]: a fragment
    step = max(cloud.voxel, cloud.spacing)
    lvl_area = np.minimum(sizes[lab[:, 0]], sizes[lab[:, 1]]) * (step * step)
    return both[first], np.concatenate([pairs, lab])[first], np.concatenate([area, lvl_area])[first], first


def _ray_pairs(
    cloud: Cloud, patches: Patches, config: PlannerConfig, max_width: float, min_width: float, level: bool
) -> np.ndarray:
    """Contact pairs shot along surface normals: from one member of each patch, follow the
    inward normal through the cloud; the far contact is the last surface point on the line
    within the opening (where the other pad, closing from outside, meets it).

    ``level=False``: from the member nearest the patch's centroid, along its own normal (a
    pair the patch pairing can miss on curved objects, where few patches are anti-parallel).
    ``level=True`` (an object on a support plane): from the member whose normal is most
    nearly horizontal (within ``LEVEL_TILT``), along that normal made horizontal; a tilted
    closing line puts the lower finger below the plane.

    Returns:
        (L, 2) int64 cloud indices (near contact, far contact).
    """
    up = np.asarray(config.up)
    pts, nrm = cloud.points, cloud.normals
    if not len(patches):
        return np.zeros((0, 2), np.int64)
    # Every patch's members at once, patch after patch: each patch's least key (ties: the lowest
    # point number) is the first of its run in (patch, key, point) order.
    members = np.concatenate(patches.members)
    owner = np.repeat(np.arange(len(patches)), patches.sizes)
    if level:
        key = np.abs(row_dot(nrm[members], up))  # row by row, however many rows
    else:
        key = np.linalg.norm(pts[members] - patches.centroids[owner], axis=1)
    order = np.lexsort((members, np.round(key, 12), owner))
    first = (np.cumsum(patches.sizes) - patches.sizes)[patches.sizes > 0]
    best = order[first]  # each patch's seed, as a position in members
    if level:
        best = best[key[best] < np.sin(np.radians(LEVEL_TILT))]
    if not len(best):
        return np.zeros((0, 2), np.int64)
    seeds = members[best].astype(np.int64)
    inward = -nrm[seeds]
    if level:
        inward = inward - (inward @ up)[:, None] * up
    inward /= np.linalg.norm(inward, axis=1, keepdims=True)
    step = 0.5 * max(cloud.voxel, cloud.spacing)
    t = np.arange(2 * step, max_width + 4 * step, step)  # (M,)
    _, hit, near = _march(cloud, pts[seeds], inward, t, step)
    m = len(t)
    last = np.where(hit.any(axis=1), m - 1 - np.argmax(hit[:, ::-1], axis=1), -1)
    ok = (last >= 0) & (last < m - 1)
    far = near[np.arange(len(seeds)), np.clip(last, 0, m - 1)]
    ok &= np.sum(nrm[far] * inward, axis=1) > 0  # faces the far pad
    width = np.linalg.norm(pts[far] - pts[seeds], axis=1)
    ok &= (width <= max_width) & (width >= max(min_width, 2 * step)) & (far != seeds)
    on_patch = patches.labels[far] >= 0
    if level:
        # A far side broken into fragments below ``min_patch_points`` (a curved handle seen
        # level) still carries a pad where its nearest points form one surface facing the
        # pad: their normals agree (mean resultant length; a thin blade's edge mixes its two
        # faces) and their mean lies in the friction cone around the closing line.
        mean, length = _mean_normal(cloud, far)
        facing = np.sum(mean * inward, axis=1) > length * math.cos(math.atan(config.friction))
        on_patch |= (length >= LEVEL_FAR_AGREEMENT) & facing
    ok &= on_patch
    return np.column_stack([seeds[ok], far[ok]]).astype(np.int64)


def _march(
    cloud: Cloud, origin: np.ndarray, direction: np.ndarray, t: np.ndarray, step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walk the lines ``origin + t direction`` ((L, 3) each, (M,) ``t``) and look for the surface.

    Returns:
        (L, M, 3) the points on the lines, (L, M) bool where a cloud point lies within 3 ``step``
        of one, and (L, M) the index of that nearest point (0 where none).
    """
    line = origin[:, None] + t[None, :, None] * direction[:, None]  # (L, M, 3)
    n_lines, m = line.shape[:2]
    flat = line.reshape(-1, 3)
    radius = 3 * step
    # Coarse to fine, the same answer: the middle point of every MARCH_GROUP consecutive ones asks
    # for a point within radius + the group's half length, and only the groups where one lies that
    # near ask point by point (a point within radius of a point of the group lies within that of its
    # middle). Most of a line is off the surface.
    groups = m // MARCH_GROUP
    half = MARCH_GROUP // 2
    need = np.ones((n_lines, m), dtype=bool)
    if groups and n_lines:
        gap = float(np.max(np.abs(np.diff(t)), initial=0.0)) * float(np.max(np.linalg.norm(direction, axis=1)))
        reach = radius + half * gap * (1.0 + 1e-9) + 1e-12
        middle = line[:, half : groups * MARCH_GROUP : MARCH_GROUP].reshape(-1, 3)
        near_any = np.isfinite(cloud.tree.query(middle, distance_upper_bound=reach)[0]).reshape(n_lines, groups)
        need[:, : groups * MARCH_GROUP] = np.repeat(near_any, MARCH_GROUP, axis=1)
    ask = np.flatnonzero(need.ravel())
    dist, index = cloud.tree.query(flat[ask], distance_upper_bound=radius)
    found = np.isfinite(dist)
    hit = np.zeros(n_lines * m, dtype=bool)
    near = np.zeros(n_lines * m, dtype=np.int64)
    hit[ask[found]] = True
    near[ask[found]] = index[found]
    return line, hit.reshape(n_lines, m), near.reshape(n_lines, m)


def _com_lines(
    cloud: Cloud,
    config: PlannerConfig,
    max_width: float,
    min_width: float,
    span: float = COM_LINE_SPAN,
    beside: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Contact pairs on the ``COM_LINES`` level directions through the COM and one voxel to either
    side of it (``beside`` [m] instead where that is positive and less than a voxel), parallel to
    them every voxel out to ``span`` where they cross the surface twice, and through the COM leaning
    ``COM_LINE_TILTS`` up and down: the first and the last surface the line meets within the opening
    (where the pads, closing from outside, touch), each where the line crosses its nearest point's
    tangent plane.

    Returns:
        (L, 2) int64 cloud indices of the nearest points (near contact, far contact) and (L, 2, 3)
        shifts from them onto the line [m].
    """
    up = np.asarray(config.up, dtype=float)
    pts, nrm = cloud.points, cloud.normals
    # The footprint's principal axis (the points projected on the plane across up), sign fixed.
    helper = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = helper - (helper @ up) * up
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    flat = (pts - pts.mean(axis=0)) @ np.stack([e1, e2], axis=1)  # (N, 2)
    _, vec = np.linalg.eigh(flat.T @ flat)
    axis = vec[0, 1] * e1 + vec[1, 1] * e2
    if axis[int(np.argmax(np.abs(axis)))] < 0:
        axis = -axis
    side = np.cross(up, axis)
    angle = np.pi * np.arange(COM_LINES) / COM_LINES
    d = np.cos(angle)[:, None] * axis + np.sin(angle)[:, None] * side  # (K, 3) level directions
    step = 0.5 * max(cloud.voxel, cloud.spacing)
    across = np.cross(up, d)  # (K, 3)
    # Through the COM, one voxel (2 steps) or ``beside`` to either side, then further voxels alternately.
    aside = 2.0 * step if beside is None or not beside > 0 else min(2.0 * step, float(beside))
    farther = 2.0 * step * np.arange(2, int(span // (2.0 * step)) + 1)
    offsets = np.concatenate([[0.0, -aside, aside], np.column_stack([-farther, farther]).ravel()])
    origin = (cloud.com[None, None] + offsets[None, :, None] * across[:, None]).reshape(-1, 3)  # (L, 3)
    d = np.repeat(d, len(offsets), axis=0)
    close = np.tile(np.abs(offsets) <= 2.0 * step, COM_LINES)  # need not cross the surface only twice
    # And through the COM only, each direction leaning COM_LINE_TILTS up and down.
    tilt = np.radians(COM_LINE_TILTS)
    tilt = np.concatenate([tilt, -tilt])
    lean = (np.cos(tilt)[:, None, None] * d[:: len(offsets)][None] + np.sin(tilt)[:, None, None] * up).reshape(-1, 3)
    origin = np.vstack([origin, np.repeat(cloud.com[None], len(lean), axis=0)])
    d = np.vstack([d, lean])
    close = np.concatenate([close, np.ones(len(lean), dtype=bool)])
    reach = cloud.radius + float(np.linalg.norm(cloud.com - pts.mean(axis=0))) + 4 * step
    t = np.arange(-reach, reach + step, step)  # (M,)
    line, hit, near = _march(cloud, origin, d, t, step)
    m = len(t)
    ok = hit.sum(axis=1) >= 2
    first = np.argmax(hit, axis=1)
    last = m - 1 - np.argmax(hit[:, ::-1], axis=1)
    rows = np.arange(len(origin))
    i1, i2 = near[rows, first], near[rows, last]
    n1, n2 = nrm[i1], nrm[i2]
    c1n, c2n = row_dot(n1, -d), row_dot(n2, d)  # the near side faces back along the line, the far side on
    ok &= (i1 != i2) & (c1n > 0.3) & (c2n > 0.3)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = t[first] + row_dot(pts[i1] - line[rows, first], n1) / -c1n
        t2 = t[last] + row_dot(pts[i2] - line[rows, last], n2) / c2n
    width = t2 - t1
    ok &= (width >= max(min_width, 2 * step)) & (width <= max_width)
    # The farther lines: one run of surface hits where the near pad meets it and one where the far pad
    # does, none between (the line leaves the object only once).
    span = (np.arange(m)[None, :] >= first[:, None]) & (np.arange(m)[None, :] <= last[:, None])
    met = hit & span
    crossings = met[:, 0] + np.sum(met[:, 1:] & ~met[:, :-1], axis=1)
    ok &= close | (crossings <= 2)
    keep = np.flatnonzero(ok)
    c1 = origin[keep] + t1[keep, None] * d[keep]
    c2 = origin[keep] + t2[keep, None] * d[keep]
    index = np.column_stack([i1[keep], i2[keep]]).astype(np.int64)
    onto = np.stack([c1 - pts[i1[keep]], c2 - pts[i2[keep]]], axis=1)
    return index, onto


def _fragment_pairs(
    cloud: Cloud, patches: Patches, config: PlannerConfig, max_width: float, min_width: float
) -> np.ndarray:
    """Level contact pairs from points on no patch (an object on a support plane).

    A point is usable where the mean of its 8 nearest normals is within ``LEVEL_TILT`` of
    horizontal, has a mean resultant length of at least ``FRAGMENT_AGREEMENT`` (one surface,
    possibly rounded) and lies high enough above the plane for a pad (``support_margin +
    TIP_MARGIN``). Seeds: a farthest-point spread, by horizontal distance and from the point
    nearest the centre of mass, of up to ``LEVEL_FRAGMENT_SEEDS`` usable fragment points. Each
    seed pairs with usable points (on a patch or not) at its height (within 1.5 sample
    spacings, where a level ray meets its far surface) whose line lies in both friction
    cones of the mean normals: the farthest (the outermost surface, where a pad closing from
    outside meets the object first) and the most nearly antipodal (a double normal, e.g.
    between two rounded ends).

    Returns:
        (L, 2) int64 cloud indices (seed, partner).
    """
    up = np.asarray(config.up)
    pts = cloud.points
    mean, length = _mean_normal(cloud, np.arange(len(pts)))
    height = pts @ up - np.min(pts @ up)
    usable = np.flatnonzero(
        (np.abs(mean @ up) < length * math.sin(math.radians(LEVEL_TILT)))
        & (length >= FRAGMENT_AGREEMENT)
        & (height >= config.support_margin + TIP_MARGIN)
    )
    fragment = usable[patches.labels[usable] < 0]
    if len(fragment) == 0:
        return np.zeros((0, 2), np.int64)
    flat = pts - (pts @ up)[:, None] * up
    d_com = np.linalg.norm(flat[fragment] - (cloud.com - (cloud.com @ up) * up), axis=1)
    seeds = np.asarray(_spread(fragment[np.lexsort((fragment, np.round(d_com, 12)))], flat, LEVEL_FRAGMENT_SEEDS))
    unit = mean / np.maximum(length, 1e-12)[:, None]  # outward
    step = max(cloud.voxel, cloud.spacing)
    # Partners at the seed's height only: a cheap superset first (heights differ by rounding from
    # the offsets' own component along up), then every test on those pairs.
    level = pts @ up
    si, ui = np.nonzero(np.abs(level[usable][None] - level[seeds][:, None]) <= 1.5 * step + 1e-9)
    rel = pts[usable[ui]] - pts[seeds[si]]  # (P, 3) seed -> partner
    width = np.linalg.norm(rel, axis=1)
    line = rel / np.maximum(width, 1e-12)[:, None]
    cos_seed = -np.sum(line * unit[seeds[si]], axis=1)  # the seed's inward normal along the line
    cos_partner = np.sum(line * unit[usable[ui]], axis=1)  # the partner's outward normal along it
    cos_cone = math.cos(math.atan(config.friction))
    ok = (cos_seed > cos_cone) & (cos_partner > cos_cone)
    ok &= (width <= max_width) & (width >= max(min_width, step)) & (np.abs(rel @ up) <= 1.5 * step)
    out = []
    k = np.flatnonzero(ok)
    for merit in (width, np.minimum(cos_seed, cos_partner)):  # farthest, most nearly antipodal
        # Per seed, the best passing pair; the lowest partner index among equal values.
        order = k[np.lexsort((usable[ui[k]], -np.round(merit[k], 12), si[k]))]
        first = order[np.r_[True, si[order][1:] != si[order][:-1]]] if len(order) else order
        out.append(np.column_stack([seeds[si[first]], usable[ui[first]]]))
    return np.concatenate(out).astype(np.int64)


def _mean_normal(cloud: Cloud, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3) mean of the outward normals of each point's 8 nearest points and (M,) its length,
    the normals' mean resultant length: 1 on one flat surface, less where they turn (a rounded
    rim) or mix two faces (a thin blade's edge)."""
    k = min(8, cloud.neighbors.shape[1])
    nb = cloud.neighbors[index, :k]
    # Summed one neighbour at a time, in order: the bits of ``cloud.normals[nb].mean(axis=1)``, whose
    # reduction over the middle axis of an (M, 8, 3) gather takes several times longer.
    total = cloud.normals[nb[:, 0]]
    for j in range(1, k):
        total = total + cloud.normals[nb[:, j]]
    mean = total / k
    return mean, np.linalg.norm(mean, axis=1)


def _neighbourhood(cloud: Cloud, patches: Patches, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(C, 2) contact confidence and (C, 2, 3) unit OUTWARD contact normals.

    Confidence: the belief of the contact's neighbourhood on its own patch (a pad touches
    more than one point; points of an adjacent face must not lend it theirs). Normal: the
    mean of the same-patch neighbours' normals (a pad presses on a neighbourhood, and one
    point's PCA normal is noisy near edges and thin parts).
    """
    flat = index.ravel()
    nb = cloud.neighbors[flat, : min(8, cloud.neighbors.shape[1])]
    same = patches.labels[nb] == patches.labels[flat][:, None]
    local_conf = ((cloud.confidence[nb] * same).sum(axis=1) / same.sum(axis=1)).reshape(-1, 2)
    smooth = np.einsum("ck,ckj->cj", same.astype(float), cloud.normals[nb])
    smooth /= np.linalg.norm(smooth, axis=1, keepdims=True)
    return local_conf, smooth.reshape(-1, 2, 3)


def _shoot(
    cloud: Cloud,
    patches: Patches,
    index: np.ndarray,
    pairs: np.ndarray,
    outward: np.ndarray,
    max_width: float,
    min_width: float,
    rounds: int = 2,
) -> np.ndarray:
    """Normal shooting: from each contact, follow its inward normal to where the line meets
    the partner's patch (the point of that patch nearest the line, near the current
    partner), then back along the new contact's normal, ``rounds`` times. Converges to a
    double normal (both normals along the contact line: on a sphere, a diameter), the grasp
    that tolerates contact errors best on curved surfaces, where a patch pair's common
    normal is only an average.

    Returns:
        (E, 3) int64 rows (source candidate, index 1, index 2) of refined pairs that differ
        from their source and fit ``min_width`` .. ``max_width``.
    """
    pts = cloud.points
    labels = patches.labels
    reach = 3.0 * max(cloud.voxel, cloud.spacing)
    cur = index.copy()
    nrm = outward.copy()
    for _ in range(rounds):
        for side in (0, 1):
            src, dst = cur[:, side], cur[:, 1 - side]
            inward = -nrm[:, side]
            t = np.sum((pts[dst] - pts[src]) * inward, axis=1)
            guess = pts[src] + np.maximum(t, 0.0)[:, None] * inward
            dist, near = cloud.tree.query(guess, k=min(SHOOT_NEIGHBOURS, len(pts)), distance_upper_bound=reach)
            found = np.isfinite(dist)
            near = np.where(found, near, 0)
            found &= labels[near] == labels[dst][:, None]
            rel = pts[near] - pts[src][:, None]  # (C, K, 3)
            along = np.einsum("ckj,cj->ck", rel, inward)
            perp = np.linalg.norm(rel - along[..., None] * inward[:, None], axis=2)
            # Nearest the line; ties by index, so the tree's order does not matter.
            key = np.where(found, np.round(perp, 12), np.inf)
            best = np.lexsort((near, key), axis=1)[:, 0] if key.size else np.zeros(0, np.int64)
            rows = np.arange(len(cur))
            hit = found[rows, best]
            cur[hit, 1 - side] = near[rows, best][hit]
            _, nrm = _neighbourhood(cloud, patches, cur)
    width = np.linalg.norm(pts[cur[:, 1]] - pts[cur[:, 0]], axis=1)
    changed = np.any(cur != index, axis=1) & (width <= max_width) & (width >= min_width)
    src = np.flatnonzero(changed)
    return np.column_stack([src, cur[src]]).astype(np.int64)
