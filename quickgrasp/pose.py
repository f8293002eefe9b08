"""Gripper pose from a contact pair: approach directions, box collision model, support plane."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from quickgrasp.cloud import Cloud
from quickgrasp.columns import cross, row_dot
from quickgrasp.config import PlannerConfig
from quickgrasp.gripper import GripperSpec, _opening
from quickgrasp.native import NATIVE

__all__ = ["gripper_boxes", "approach_frames", "plane_shifts", "find_pose", "support_height"]


def _finger_span(gripper: GripperSpec, width: Any, doubt: Any = 0.0) -> tuple[Any, Any]:
    """Inner and outer faces of the fingers along x, ``|x|`` [m], pre-closed for contacts ``width``
    apart: half of ``GripperSpec.approach_opening(width, doubt)`` (floats for a Python float, arrays
    for arrays: the same bits, ``quickgrasp.gripper._opening``)."""
    inner = 0.5 * _opening(gripper, width, doubt)
    return inner, inner + gripper.finger_thickness


def gripper_boxes(gripper: GripperSpec, width: float, sweep_gap: float = 0.004, doubt: float = 0.0) -> np.ndarray:
    """Axis-aligned boxes of the open gripper in the TCP frame, as (B, 2, 3) [box, lo/hi, xyz] [m]:
    finger 1, finger 2, palm, then the two pad sweeps (when the gripper opens wider than
    ``width + 2 sweep_gap``).

    The gripper approaches pre-closed to ``GripperSpec.approach_opening(width, doubt)`` (``width +
    preshape_clearance``, wider by ``preshape_per_doubt * doubt`` where the contacts lie on surface
    the camera did not see; fully open, ``max_opening``, when ``preshape_clearance`` is None; at
    least ``width + clearance``) around the closing
    axis x (finger 1, or the pinch's finger A, at -x); the pads are centred at z = 0 and the
    fingers run back toward the palm (-z), which sits behind them.
    """
    # In Python floats: the pose search builds these boxes for every candidate it tries.
    w = float(width)
    inner, outer = _finger_span(gripper, w, float(doubt))
    hy = 0.5 * gripper.pad_width
    tip = 0.5 * gripper.pad_height
    back = -gripper.finger_length
    palm_back = back - gripper.palm_height
    # In a pinch, fingers B and C sit side by side along y on the +x side.
    hy2 = 0.5 * (gripper.pad_width + gripper.pinch_spacing)
    boxes = [
        [[-outer, -hy, back], [-inner, hy, tip]],  # finger 1 (A)
        [[inner, -hy2, back], [outer, hy2, tip]],  # finger 2 (B and C)
        [
            [-0.5 * gripper.palm_width, -0.5 * gripper.palm_depth, palm_back],
            [0.5 * gripper.palm_width, 0.5 * gripper.palm_depth, back],
        ],
    ]
    # The pads sweep from the open position to the contacts while closing: anything in
    # that volume would be touched first. The sweep stops ``sweep_gap`` short of the
    # contact surface (curvature and noise around the contact are not obstacles).
    near = 0.5 * w + sweep_gap
    if inner > near:
        boxes.append([[-inner, -hy, -0.5 * gripper.pad_height], [-near, hy, tip]])
        boxes.append([[near, -hy2, -0.5 * gripper.pad_height], [inner, hy2, tip]])
    return np.array(boxes, dtype=np.float64)


#: A contact stays at least this far from the fingertip [m], on the pad: for a low contact (a flat
#: object on a table) the TCP backs off along the approach by at most ``pad_height / 2 -
#: TIP_MARGIN``, so a level contact needs ``support_margin + TIP_MARGIN`` above the plane.
TIP_MARGIN = 0.002

#: Weight of the direction toward the object's centre (per unit of the object's radius) in the
#: reference the approach directions are spaced from (see :func:`approach_frames`).
PHASE_TOWARD = 0.5


def approach_frames(
    closing: npt.ArrayLike,
    *,
    up: npt.ArrayLike,
    steps: int,
    sensor_dir: npt.ArrayLike | None = None,
    toward: npt.ArrayLike | None = None,
) -> np.ndarray:
    """Candidate TCP rotations for one closing axis (or a batch), most preferred first.

    Approach directions z are ``steps`` evenly spaced directions orthogonal to the closing
    axis x. They are ordered by ``-z . up + 0.5 z . sensor_dir`` (from above first, then
    from the sensor's side), ties by angle, so the order is fixed for a given input.

    Args:
        closing: (3,) unit closing axis (finger 1 -> finger 2), or (C, 3) of them.
        up: (3,) unit world up in the cloud frame.
        steps: number of directions.
        sensor_dir: (3,) preferred direction of travel, optional: from the sensor toward the object,
            plus ``PlannerConfig.approach_from`` when set.
        toward: optional (3,) or (C, 3) vector from the grasp toward the object's centre, in
            units of the object's radius. The directions are spaced from a reference, "down"
            (``-up`` across the closing axis, of length ``sin`` of the axis's tilt from up) plus
            ``PHASE_TOWARD`` times ``toward`` across the axis: a closing axis near up leaves
            "down" short and ill-defined, and the reference would turn with the sampling noise
            (so would which approaches are tried); the direction toward the centre keeps it
            continuous (travel toward the centre: the palm stays outside the object).

    Returns:
        (steps, 3, 3) rotations ``R_cloud_tcp`` (columns x, y, z), or (C, steps, 3, 3).
    """
    x = np.asarray(closing, dtype=float)
    single = x.ndim == 1
    x = x.reshape(-1, 3)
    up = np.asarray(up, dtype=float)
    down = -up[None] - (x @ -up)[:, None] * x
    if toward is not None:
        t = np.asarray(toward, dtype=float).reshape(-1, 3)
        s2 = np.sum(down * down, axis=1, keepdims=True)  # sin^2 of the axis's angle to up
        down = np.sqrt(s2) * down + PHASE_TOWARD * (1.0 - s2) * (t - np.sum(t * x, axis=1, keepdims=True) * x)
    flat = np.linalg.norm(down, axis=1) < 1e-6
    if flat.any():  # closing along up: start from a fixed horizontal axis
        helper = np.where(np.abs(x[flat, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        down[flat] = helper - np.sum(helper * x[flat], axis=1, keepdims=True) * x[flat]
    down /= np.linalg.norm(down, axis=1, keepdims=True)
    side = cross(x, down)
    phi = 2.0 * np.pi * np.arange(steps) / steps
    z = np.cos(phi)[None, :, None] * down[:, None] + np.sin(phi)[None, :, None] * side[:, None]  # (C, S, 3)
    score = -(z @ up)
    if sensor_dir is not None:
        score = score + 0.5 * (z @ np.asarray(sensor_dir, dtype=float))
    order = np.lexsort((np.broadcast_to(np.arange(steps), score.shape), -np.round(score, 12)), axis=-1)
    z = np.take_along_axis(z, order[..., None], axis=1)
    xb = np.broadcast_to(x[:, None], z.shape)
    y = cross(z, xb)
    frames = np.stack([xb, y, z], axis=-1)
    return frames[0] if single else frames


def support_height(cloud: Cloud, config: PlannerConfig) -> float | None:
    """Height of the support plane along ``up`` (the object's lowest point), or None."""
    if config.support_plane == "none":
        return None
    return float(np.min(cloud.points @ np.asarray(config.up)))


@functools.cache
def _reach(gripper: GripperSpec) -> float:
    """Farthest box corner from the TCP [m] of the widest gripper: every box at any width lies
    within it, so :func:`find_pose` asks one radius per gripper (its neighbour grid is built once
    per cloud) and computes it once."""
    return float(np.max(np.linalg.norm(gripper_boxes(gripper, gripper.max_opening).reshape(-1, 3), axis=1)))


#: The fingers' sides across the closing axis (TCP y) keep this far from the cloud in
#: :func:`find_pose` [m] (their other faces may come within half a voxel: the pads' faces meet the
#: surface there). Measured in the testbed on the YCB batch's scissors (10 oracle poses, 3.3 mm
#: voxels): with the sides shrunk by half a voxel like the other faces, a 22 mm pad went down into
#: a handle ring hardly wider than itself, rubbed its rim before closing and pushed the scissors
#: 21-23 mm (2 missed, 1 dropped; 7 held); with 1.5 / 2 / 2.5 / 3 mm of clearance 8 / 9 / 10 / 10
#: held. 3 mm keeps the drill's body grasp, whose pad passes 4.5 mm from the body (one voxel, 6.1 mm,
#: would not: its handle grasp, which slips, takes over).
PAD_SIDE_CLEARANCE = 0.003
#: Slack of the distance-from-axis filter of :func:`find_pose` [m]: rounding in the distances
#: must not drop a point the per-approach box test would count.
RADIAL_SLACK = 1e-9
#: The 8 corners of a box as lo (0) / hi (1) per axis.
_CORNERS = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])


def _frame_corners(gripper: GripperSpec, widths: np.ndarray, doubts: Any = 0.0) -> np.ndarray:
    """(C, 24, 3) corners of the fingers and the palm in the TCP frame for (C,) contact widths (and
    doubts), as the first three boxes of :func:`gripper_boxes` (the same bits): only the fingers' x
    faces depend on the width."""
    inner, outer = _finger_span(gripper, widths, doubts)
    template = gripper_boxes(gripper, 0.0)[:3]  # fingers, palm
    lo = np.repeat(template[None, :, 0], len(inner), axis=0)  # (C, 3 boxes, xyz)
    hi = np.repeat(template[None, :, 1], len(inner), axis=0)
    lo[:, 0, 0], hi[:, 0, 0] = -outer, -inner
    lo[:, 1, 0], hi[:, 1, 0] = inner, outer
    return np.where(_CORNERS[None, None] == 0, lo[:, :, None], hi[:, :, None]).reshape(len(inner), -1, 3)


def plane_shifts(
    gripper: GripperSpec,
    contacts: np.ndarray,
    frames: np.ndarray,
    config: PlannerConfig,
    plane_height: float,
    doubts: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Back-off along the approach [m] each approach needs to keep the fingers and the palm
    ``support_margin`` above the support plane (0 when they clear it, inf when backing off cannot
    help), for a batch of contact pairs.

    Args:
        contacts: (C, 2, 3) contact points [m].
        frames: (C, S, 3, 3) rotations from :func:`approach_frames`.
        plane_height: support plane height along ``up`` [m].
        doubts: (C,) confidence missing at each pair's contacts, summed over the two (the fingers
            approach wider, :meth:`GripperSpec.approach_opening`), or one value for all.

    Returns:
        (C, S) shifts [m]; :func:`find_pose` uses those up to ``pad_height / 2 - TIP_MARGIN``.
    """
    up = np.asarray(config.up, dtype=float)
    line = contacts[:, 1] - contacts[:, 0]
    widths = np.sqrt(row_dot(line, line))
    origin = 0.5 * (contacts[:, 0] + contacts[:, 1])
    corners = _frame_corners(gripper, widths, np.broadcast_to(np.asarray(doubts, dtype=float), widths.shape))
    heights = np.einsum("ckx,csjx,j->csk", corners, frames, up) + row_dot(origin, up)[:, None, None]  # (C, S, 24)
    need = plane_height + config.support_margin - heights.min(axis=2)
    climb = -row_dot(frames[..., 2], up)  # height gained per metre of back-off
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(need > 0, np.where(climb > 1e-6, need / climb, np.inf), 0.0)


def _first_free(
    points: np.ndarray,
    starts: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    frames: np.ndarray,
    shifts: np.ndarray,
    feasible: np.ndarray,
) -> int:
    """The first approach of ``feasible`` with no point strictly inside a box, or -1: box b's points
    are ``points[starts[b]:starts[b + 1]]`` (TCP origin at 0), turned by ``frames[s]`` and raised by
    ``shifts[s]`` along z (compiled as ``first_free`` when the package was built with a compiler:
    the same bits)."""
    if NATIVE is not None:
        return int(NATIVE.first_free(points, starts, lo, hi, frames, shifts, feasible))
    for s in feasible.tolist():
        rot, shift = frames[s], float(shifts[s])
        for b in range(len(lo)):
            p = points[starts[b] : starts[b + 1]]
            if not len(p):
                continue
            y = row_dot(p, rot[:, 1])
            z = row_dot(p, rot[:, 2]) + shift
            if np.any((y > lo[b, 1]) & (y < hi[b, 1]) & (z > lo[b, 2]) & (z < hi[b, 2])):
                break
        else:
            return s
    return -1


#: The TCP backs off along the approach by at most this fraction of the pad height to clear the
#: palm (:func:`find_pose`): the contacts then sit up to a quarter of the pad's height from its centre,
#: toward the fingertip. Measured on the six resampled YCB clouds of the stability test: the chips
#: can, the mustard bottle and the potted meat can (2F-85, whose 32 mm finger depth is less than
#: their half-widths) then get the same grasp on every sample (top grasps within 7 mm; 12-119 mm
#: without); at 0.15 the mustard and the meat can spread again, at the full ``pad_height / 2 -
#: TIP_MARGIN`` the cracker box's grasps from above spread over the deeper reach (58 mm).
PALM_BACKOFF = 0.25


def _palm_backoff(
    points: np.ndarray,
    starts: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    frames: np.ndarray,
    shifts: np.ndarray,
    feasible: np.ndarray,
    limit: float,
) -> tuple[np.ndarray, int]:
    """The first approach of ``feasible`` that is free once the TCP backs off just far enough for
    the palm (box 2) to clear the points in its slab, by at most ``limit`` [m]: (the shifts with
    that approach's back-off, its number), or (``shifts``, -1). The slabs are :func:`find_pose`'s."""
    palm = points[starts[2] : starts[3]]
    if not len(palm):
        return shifts, -1
    rot = frames[feasible]  # (F, 3, 3)
    y = row_dot(palm[None], rot[:, None, :, 1])  # (F, P), the bits of the collision test
    z = row_dot(palm[None], rot[:, None, :, 2])
    base = shifts[feasible][:, None]
    hit = (y > lo[2, 1]) & (y < hi[2, 1]) & (z + base > lo[2, 2]) & (z + base < hi[2, 2])
    need = np.max(np.where(hit, hi[2, 2] - z, -np.inf), axis=1) + 1e-9  # just past the palm's face
    ok = hit.any(axis=1) & (need <= limit)
    if not ok.any():
        return shifts, -1
    trial = shifts.copy()
    trial[feasible[ok]] = np.maximum(need[ok], shifts[feasible[ok]])
    s = _first_free(points, starts, lo, hi, frames, trial, feasible[ok])
    return (trial, s) if s >= 0 else (shifts, -1)


def max_backoff(gripper: GripperSpec) -> float:
    """How far the TCP may back off along the approach for the support plane [m]: the contact may
    sit between the pad centre and TIP_MARGIN from the fingertip, so a low contact (a flat object
    on a table) lets the TCP back off. An approach whose :func:`plane_shifts` exceeds it is blocked."""
    return max(0.0, 0.5 * gripper.pad_height - TIP_MARGIN)


def _slab_members(
    points: np.ndarray,
    index: np.ndarray | None,
    origin: np.ndarray,
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    back: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The points each of :func:`find_pose`'s boxes may hold at some approach, box after box:
    ``(members (M, 3), starts (B + 1,))``, box b's being ``members[starts[b]:starts[b + 1]]``,
    relative to ``origin``, in the order of ``points[index]`` (all points when ``index`` is None).

    x (the closing axis) is the same for every approach: a point can only be inside a box if it
    lies in the box's x slab, and the approaches turn about x, so its distance from the x axis
    must lie between the nearest and farthest points of the box's (y, z) rectangle, that rectangle
    reaching ``back`` further toward -z (a back-off moves the points toward +z). Only their (y, z)
    is then tested per approach (:func:`_first_free`). Compiled as ``slab_members`` when the
    package was built with a compiler: the same bits. (Both sum the projection on x left to right;
    the matrix product it replaced went through BLAS, which may fuse multiply and add, so a point
    within a rounding error of a slab face may fall the other way: no plan of the YCB objects
    changed.) The compiled twin takes at most 8 boxes; :func:`find_pose` passes up to 7 (fingers,
    palm, the two sweeps and the two of :func:`_opening_boxes`).
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    lo, hi = np.ascontiguousarray(lo, dtype=np.float64), np.ascontiguousarray(hi, dtype=np.float64)
    if NATIVE is not None:
        n = len(points) if index is None else len(index)
        out = np.empty((len(lo) * n, 3))
        starts = np.empty(len(lo) + 1, dtype=np.int64)
        used = NATIVE.slab_members(
            np.ascontiguousarray(points, dtype=np.float64),
            _NO_INDEX if index is None else np.ascontiguousarray(index, dtype=np.int64),
            index is not None,
            np.ascontiguousarray(origin, dtype=np.float64),
            x,
            lo,
            hi,
            float(back),
            RADIAL_SLACK,
            out,
            starts,
        )
        return out[:used], starts
    local = (points if index is None else points[index]) - origin
    qx = row_dot(local, x)
    off_axis = local - qx[:, None] * x
    radial = np.sqrt(row_dot(off_axis, off_axis))
    reach_lo = lo[:, 1:].copy()
    reach_lo[:, 1] -= back
    gap = np.maximum(0.0, np.maximum(reach_lo, -hi[:, 1:]))  # (B, 2): |y|, |z| nearest the axis
    far = np.maximum(np.abs(reach_lo), np.abs(hi[:, 1:]))
    r_min = np.sqrt(row_dot(gap, gap)) - RADIAL_SLACK
    r_max = np.sqrt(row_dot(far, far)) + RADIAL_SLACK
    inside = (
        (qx > lo[:, None, 0]) & (qx < hi[:, None, 0]) & (radial >= r_min[:, None]) & (radial <= r_max[:, None])
    )  # (B, P)
    box_of, members = np.nonzero(inside)
    starts = np.searchsorted(box_of, np.arange(len(lo) + 1)).astype(np.int64)
    return np.ascontiguousarray(local[members]), starts


_NO_INDEX = np.zeros(0, dtype=np.int64)


def _opening_boxes(
    gripper: GripperSpec, boxes: np.ndarray, lo: np.ndarray, hi: np.ndarray, shrink: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`find_pose`'s shrunk boxes (``lo``, ``hi``) with, when the fingers open beyond the widest
    grasp the gripper takes (``max_opening - clearance``, centred on the TCP), one more box under each
    pad: from that limit (plus ``shrink``) out to where the finger's shrunk box begins. What lies under
    a pad, wherever on its face the pad meets it, must fit that width, as the contacts must. The pad's
    sweep (:func:`gripper_boxes`) does not hold that space: it stops ``sweep_gap`` short of the contacts
    and, shrunk at both ends, is empty for the 2F-85's 12 mm pre-closing on observed contacts, so the whole
    space between the contacts and the open finger went unchecked. On ycb_camera_batch (seed 2027, pose 1) the scissors
    squeezed across both handle rings, the contacts 80 mm apart but the rings 85.3 mm across under the
    pads in the cloud (87.1 on the mesh), closed with one pad on the rings."""
    limit = 0.5 * (gripper.max_opening - gripper.clearance)
    inner = -float(boxes[0, 1, 0])
    if inner <= limit:
        return lo, hi
    tip = 0.5 * gripper.pad_height - shrink
    extra_lo = [[-inner - shrink, lo[0, 1], -tip], [limit + shrink, lo[1, 1], -tip]]
    extra_hi = [[-limit - shrink, hi[0, 1], tip], [inner + shrink, hi[1, 1], tip]]
    return np.vstack([lo, extra_lo]), np.vstack([hi, extra_hi])


def find_pose(
    cloud: Cloud,
    contacts: np.ndarray,
    gripper: GripperSpec,
    config: PlannerConfig,
    *,
    sensor_dir: np.ndarray | None = None,
    plane_height: float | None = None,
    allow: Callable[[np.ndarray], np.ndarray] | None = None,
    frames: np.ndarray | None = None,
    shifts: np.ndarray | None = None,
    doubt: float = 0.0,
) -> tuple[np.ndarray | None, str]:
    """First collision-free TCP pose for a contact pair.

    The TCP is the pad centre midway between the fingers; it sits at the contacts'
    midpoint unless the support plane makes it back off along the approach (by at most
    ``pad_height / 2 - 2 mm``, so the contacts stay on the pads). The approaches are tried in
    order at those back-offs; when the cloud blocks every one, they are tried again backed off
    just far enough for the palm to clear the object, by at most ``PALM_BACKOFF * pad_height``
    (the pads close lower on their faces). Near the widest grasp, what lies under the pads must
    fit the opening too (:func:`_opening_boxes`).

    Args:
        contacts: (2, 3) contact points [m] (finger 1, finger 2).
        plane_height: support plane height along ``up`` [m], or None.
        allow: optional test of the candidate rotations, (S, 3, 3) -> (S,) bool (e.g. where
            a pinch's fingers B and C land); refused approaches are skipped before any
            collision work (reason ``"refused"`` when it refused all the others).
        frames: optional (S, 3, 3) rotations from :func:`approach_frames` for this closing
            axis (precomputed for a batch of candidates).
        shifts: optional (S,) back-offs from :func:`plane_shifts` for these frames (precomputed
            for a batch); computed here when a plane is given without them.
        doubt: confidence missing at the two contacts, summed (0: observed surface): the fingers
            approach ``GripperSpec.preshape_per_doubt * doubt`` wider (the same ``doubt`` as the
            ``shifts``).

    Returns:
        (4, 4) ``T_cloud_tcp`` or None, and why not: ``"collision"`` when the cloud
        blocked at least one approach, else ``"support_plane"`` (``""`` on success).
    """
    c1, c2 = contacts
    line = c2 - c1
    width = float(np.linalg.norm(line))
    x = line / width
    origin = 0.5 * (c1 + c2)
    if frames is None:
        frames = approach_frames(x, up=config.up, steps=config.approach_steps, sensor_dir=sensor_dir)
    max_shift = max_backoff(gripper)
    # Support plane first, for all approaches at once (cheap; it settles most vertical
    # closings): the back-off each approach needs, or inf.
    if shifts is None:
        shifts = np.zeros(len(frames))
        if plane_height is not None:
            shifts = plane_shifts(gripper, np.asarray(contacts)[None], frames[None], config, plane_height, doubt)[0]
    above = shifts <= max_shift
    if not above.any():
        return None, "support_plane"
    if allow is not None:
        above &= allow(frames)
        if not above.any():
            return None, "refused"
    feasible = np.flatnonzero(above)

    boxes = gripper_boxes(gripper, width, sweep_gap=max(0.004, 1.5 * cloud.voxel), doubt=doubt)
    reach = _reach(gripper)
    index = None
    if float(np.linalg.norm(origin - cloud.com)) + cloud.radius > reach:  # else the whole cloud is within reach
        index = np.asarray(cloud.tree.query_ball_point(origin, reach), dtype=np.int64)
    # Shrink the boxes by half a voxel: points on the surface next to a pad are not collisions.
    shrink = 0.5 * cloud.voxel
    lo = boxes[:, 0] + shrink
    hi = boxes[:, 1] - shrink
    # But not the fingers' and sweeps' sides across the closing axis: those grow by
    # PAD_SIDE_CLEARANCE, so a finger that goes down into a hole (a scissors' handle ring) clears
    # its rim.
    side = [b for b in range(len(boxes)) if b != 2]
    lo[side, 1] = boxes[side, 0, 1] - PAD_SIDE_CLEARANCE
    hi[side, 1] = boxes[side, 1, 1] + PAD_SIDE_CLEARANCE
    # The fingers hang from the palm: no gap between their shrunk boxes where a surface (a lid
    # under the palm) could pass between the two.
    lo[:2, 2] = hi[2, 2]
    lo, hi = _opening_boxes(gripper, boxes, lo, hi, shrink)
    points, starts = _slab_members(
        cloud.points, index, origin, x, lo, hi, max(max_shift, PALM_BACKOFF * gripper.pad_height)
    )
    frames = np.ascontiguousarray(frames)
    s = _first_free(points, starts, lo, hi, frames, shifts, feasible)
    if s < 0:
        # Every approach is blocked: where only the palm touches (a can wider than twice the
        # finger depth, closed across its middle), back off so the contacts sit lower on the pads.
        shifts, s = _palm_backoff(points, starts, lo, hi, frames, shifts, feasible, PALM_BACKOFF * gripper.pad_height)
    if s >= 0:
        rot, shift = frames[s], float(shifts[s])
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = origin - shift * rot[:, 2]
        return pose, ""
    # "collision" when the cloud blocked some approach, else the plane blocked them all.
    return None, "collision"
