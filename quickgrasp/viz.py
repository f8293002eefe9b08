"""Pictures of a plan: the cloud coloured by patch, the contacts, normals and gripper outline."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from quickgrasp.errors import InputError
from quickgrasp.gripper import GripperSpec, get_gripper
from quickgrasp.pose import gripper_boxes
from quickgrasp.result import GraspPlan

__all__ = ["PALETTE", "UNPATCHED", "segment_colors", "plot_plan"]

log = logging.getLogger(__name__)

#: Patch colours, RGB uint8: Kelly's colours of maximum contrast without the greys,
#: ordered so neighbouring labels differ strongly. Label i gets ``PALETTE[i % len]``.
PALETTE = np.array([
    (0xFF, 0xB3, 0x00), (0x80, 0x3E, 0x75), (0xFF, 0x68, 0x00), (0xA6, 0xBD, 0xD7),
    (0xC1, 0x00, 0x20), (0xCE, 0xA2, 0x62), (0x00, 0x7D, 0x34), (0xF6, 0x76, 0x8E),
    (0x00, 0x53, 0x8A), (0xFF, 0x7A, 0x5C), (0x53, 0x37, 0x7A), (0xFF, 0x8E, 0x00),
    (0xB3, 0x28, 0x51), (0xF4, 0xC8, 0x00), (0x7F, 0x18, 0x0D), (0x93, 0xAA, 0x00),
    (0x59, 0x33, 0x15), (0xF1, 0x3A, 0x13), (0x23, 0x2C, 0x16),
], dtype=np.uint8)
#: Colour of points in no patch (label -1).
UNPATCHED = np.array((185, 185, 185), dtype=np.uint8)

_FINGER_COLORS = ("#d62728", "#1f77b4", "#2ca02c")  # finger 1 / A, finger 2 / B, C


def segment_colors(labels: npt.ArrayLike) -> np.ndarray:
    """Fixed colours per patch label.

    Args:
        labels: (N,) integer patch index per point, -1 for no patch.

    Returns:
        (N, 3) uint8 RGB: ``PALETTE[label % len(PALETTE)]``, grey ``UNPATCHED`` for -1.
    """
    lab = np.asarray(labels)
    if lab.ndim != 1 or not np.issubdtype(lab.dtype, np.integer):
        raise InputError(f"patch labels must be a 1-D integer array, got {lab.dtype} {lab.shape}")
    if lab.size and lab.min() < -1:
        raise InputError("patch labels must be >= -1 (-1 = no patch)")
    out = PALETTE[np.mod(np.maximum(lab, 0), len(PALETTE))].copy()
    out[lab < 0] = UNPATCHED
    return out


def _box_edges(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(12, 2, 3) edges of an axis-aligned box."""
    corners = np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]]
                        for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    pairs = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return np.array([[corners[a], corners[b]] for a, b in pairs])


def _points_of(cloud: Any) -> np.ndarray:
    pts = np.asarray(getattr(cloud, "points", cloud), dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise InputError(f"plot_plan needs an (N, 3) cloud, got shape {pts.shape}")
    return pts


def _frame(plan: GraspPlan, pts: np.ndarray) -> np.ndarray:
    """T (4, 4) the panels are drawn in: the top grasp's TCP, or the centroid with z down."""
    if len(plan.grasps):
        return np.asarray(plan.grasps.poses[0], dtype=np.float64)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down from above: approach = -z
    T[:3, 3] = pts.mean(axis=0)
    return T


def _title(plan: GraspPlan, gripper: GripperSpec, n_points: int, n_patches: int | None) -> str:
    timing = plan.timing_ms or {}
    total = timing.get("total")
    stages = [(k, v) for k, v in timing.items() if k != "total"]
    line1 = f"QuickGrasp  ·  status: {plan.status.value}  ·  gripper {gripper.name} " \
            f"(opening {gripper.max_opening * 1e3:.0f} mm)  ·  {n_points} points"
    if n_patches is not None:
        line1 += f", {n_patches} patches"
    if plan.ok:
        best = plan.grasp(0)
        flags = "  ".join(f"{k} {'yes' if v else 'no'}" for k, v in best["force_closure"].items())
        line2 = (f"best of {len(plan.grasps)}: width {best['width'] * 1e3:.1f} mm  ·  cost {best['cost']:.4g}  ·  "
                 f"force closure: {flags}")
    else:
        line2 = f"no grasp: {plan.reason}"
    line3 = ""
    if total is not None:
        line3 = f"plan time {total:.1f} ms"
        if stages:
            line3 += " (" + ", ".join(f"{k} {v:.1f}" for k, v in stages) + ")"
    return "\n".join(x for x in (line1, line2, line3) if x)


def plot_plan(plan: GraspPlan, cloud: Any, patches: Any, path: str | Path, *,
              gripper: str | GripperSpec = "2f85", dpi: int = 100) -> Path:
    """Draw ``plan`` on its cloud and write a PNG (matplotlib, Agg backend).

    Three panels: a perspective view, the view along the top grasp's approach axis
    (from behind the palm) and the view along its closing axis (palm at the top).
    Points are coloured by patch (:func:`segment_colors`); the top grasp's contacts
    are large dots with arrows along the inward normals (the finger force
    directions); the gripper's finger and palm boxes are drawn as a wireframe at
    the top grasp's pose, opened as in the collision check
    (:func:`quickgrasp.pose.gripper_boxes`); lower-ranked grasps are thin
    dashed contact lines in the perspective view. For a plan with no grasp the
    panels show the cloud from above and the side, and the title gives the reason.

    Args:
        plan: the planner's result.
        cloud: the cloud the plan was made on: anything with ``points`` (N, 3) [m]
            (a prepared ``Cloud``) or an (N, 3) array.
        patches: its segmentation (anything with ``labels`` (N,)), or None (all grey).
        path: the PNG to write (parent folders are created).
        gripper: the gripper preset name or spec the plan used.
        dpi: resolution; the figure is 16 x 6 inches.

    Returns:
        The path written.
    """
    # Figure + the Agg canvas directly: no pyplot state, no display needed.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    spec = get_gripper(gripper)
    pts = _points_of(cloud)
    labels = None if patches is None else np.asarray(patches.labels)
    if labels is not None and labels.shape != (len(pts),):
        raise InputError(f"patch labels {labels.shape} do not match the cloud's {len(pts)} points")
    colors = (segment_colors(labels) if labels is not None
              else np.tile(UNPATCHED, (len(pts), 1))).astype(np.float64) / 255.0
    n_patches = None if patches is None else int(len(np.unique(labels[labels >= 0])))

    T = _frame(plan, pts)
    R, t = T[:3, :3], T[:3, 3]
    local = (pts - t) @ R  # cloud points in the drawing frame [m]
    ok = plan.ok
    if ok:
        best = plan.grasp(0)
        contacts = (np.asarray(best["contacts"]) - t) @ R
        normals = np.asarray(best["normals"]) @ R
        boxes = [(b[0], b[1]) for b in gripper_boxes(spec, best["width"])]
    else:
        contacts = normals = None
        boxes = []
    size = float(np.ptp(pts, axis=0).max())
    arrow = 0.35 * size

    fig = Figure(figsize=(16, 6), dpi=dpi)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.02, right=0.99, bottom=0.11, top=0.84, wspace=0.18)
    fig.suptitle(_title(plan, spec, len(pts), n_patches), fontsize=10, x=0.01, ha="left", y=0.985)
    spacing = _spacing(pts)
    mm = 1e3

    # -- panel 1: perspective (cloud frame, z up)
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    ax.computed_zorder = False
    ax.set_proj_type("persp")
    view = _view_direction(T if ok else None)
    elev = np.degrees(np.arcsin(np.clip(view[2], -1, 1)))
    azim = np.degrees(np.arctan2(view[1], view[0]))
    ax.view_init(elev=elev, azim=azim)
    depth = pts @ view
    order = np.argsort(depth, kind="stable")  # far first: nearer points paint over
    P = pts * mm
    span = [P.min(axis=0), P.max(axis=0)]
    if ok:
        for lo, hi in boxes:
            w = (np.array([lo, hi]) @ R.T + t) * mm
            span = [np.minimum(span[0], w.min(axis=0)), np.maximum(span[1], w.max(axis=0))]
    centre = 0.5 * (span[0] + span[1])
    half = 0.5 * float(np.max(span[1] - span[0]))
    # The 3-D cube of side 2*half fills roughly 60 % of the panel's width.
    px_per_mm = 0.6 * fig.get_figwidth() * dpi / 3 / (2 * half)
    ax.scatter(P[order, 0], P[order, 1], P[order, 2], c=_fade(colors, -depth)[order],
               s=_marker_area(spacing * mm * px_per_mm, dpi), depthshade=False, linewidths=0)
    if ok:
        for lo, hi in boxes:
            for edge in _box_edges(lo, hi):
                w = (edge @ R.T + t) * mm
                ax.plot(w[:, 0], w[:, 1], w[:, 2], color="black", lw=1.0)
        world_c = np.asarray(best["contacts"]) * mm
        world_n = np.asarray(best["normals"])
        for i in range(1, min(len(plan.grasps), 6)):
            c = plan.grasps.contacts[i] * mm
            ax.plot(c[:2, 0], c[:2, 1], c[:2, 2], color="0.25", lw=0.8, ls="--")
        for i, (c, n) in enumerate(zip(world_c, world_n)):
            s = c - n * arrow * mm
            ax.quiver(s[0], s[1], s[2], *(n * arrow * mm), color=_FINGER_COLORS[i % 3], lw=2.0,
                      arrow_length_ratio=0.25)
            ax.scatter([c[0]], [c[1]], [c[2]], color=_FINGER_COLORS[i % 3], s=60, edgecolors="black",
                       depthshade=False, zorder=5)
        line = np.array([world_c[0], world_c[1:].mean(axis=0)])  # finger 1 (A) to the opposing pad(s)
        ax.plot(line[:, 0], line[:, 1], line[:, 2], color="black", lw=1.5)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [mm]", fontsize=8)
    ax.set_ylabel("y [mm]", fontsize=8)
    ax.set_zlabel("z [mm]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title("perspective (cloud frame)", fontsize=9)

    # -- panels 2 and 3: true (unmirrored) orthographic views in the drawing frame.
    # View k looks along +axis d from the viewer's side; screen right = axis a,
    # screen up = -axis b (so right x up = -forward).
    if ok:
        views = (((0, 1), 2, -1.0, "view along the approach axis, from behind the palm",
                  "TCP x, closing axis [mm]", "TCP -y [mm]"),
                 ((1, 2), 0, -1.0, "view along the closing axis, from finger 1 (palm on top)",
                  "TCP y [mm]", "TCP -z, toward the palm [mm]"))
    else:
        views = (((0, 1), 2, -1.0, "view from above", "x [mm]", "y [mm]"),
                 ((1, 2), 0, -1.0, "view from -x (side)", "-y [mm]", "z [mm]"))
    for k, ((a, b), d, sign_v, title, xlabel, ylabel) in enumerate(views):
        ax2 = fig.add_subplot(1, 3, 2 + k)
        u, v = local[:, a] * mm, sign_v * local[:, b] * mm
        lo_uv = np.array([u.min(), v.min()])
        hi_uv = np.array([u.max(), v.max()])
        if ok:  # the view must hold the gripper boxes and the arrow tails too
            for lo, hi in boxes:
                for q in (lo, hi):
                    quv = np.array([q[a], sign_v * q[b]]) * mm
                    lo_uv, hi_uv = np.minimum(lo_uv, quv), np.maximum(hi_uv, quv)
            for c, n in zip(contacts, normals):
                quv = np.array([c[a] - n[a] * arrow, sign_v * (c[b] - n[b] * arrow)]) * mm
                lo_uv, hi_uv = np.minimum(lo_uv, quv), np.maximum(hi_uv, quv)
        mid, extent = 0.5 * (lo_uv + hi_uv), 0.55 * (hi_uv - lo_uv) + 2.0
        box = ax2.get_position()
        w_px, h_px = box.width * fig.get_figwidth() * dpi, box.height * fig.get_figheight() * dpi
        half_u = max(extent[0], extent[1] * w_px / h_px)  # equal scale on both axes
        half_v = half_u * h_px / w_px
        ax2.set_xlim(mid[0] - half_u, mid[0] + half_u)
        ax2.set_ylim(mid[1] - half_v, mid[1] + half_v)
        order = np.argsort(-local[:, d], kind="stable")  # viewer at -d: far (large d) first
        ax2.scatter(u[order], v[order], c=_fade(colors, local[:, d])[order], linewidths=0,
                    s=_marker_area(spacing * mm * w_px / (2 * half_u), dpi))
        if ok:
            for j, (lo, hi) in enumerate(boxes):
                ax2.add_patch(Rectangle((lo[a] * mm, min(sign_v * lo[b], sign_v * hi[b]) * mm),
                                        (hi[a] - lo[a]) * mm, abs(hi[b] - lo[b]) * mm, fill=False,
                                        ec="black", lw=1.2, ls="-" if j < 2 else "--"))
            for i in np.argsort(-contacts[:, d], kind="stable"):  # nearest contact on top
                c, n = contacts[i], normals[i]
                cu, cv = c[a] * mm, sign_v * c[b] * mm
                nu, nv = n[a] * arrow * mm, sign_v * n[b] * arrow * mm
                ax2.annotate("", xy=(cu, cv), xytext=(cu - nu, cv - nv),
                             arrowprops=dict(arrowstyle="-|>", color=_FINGER_COLORS[i % 3], lw=2.0))
                ax2.scatter([cu], [cv], color=_FINGER_COLORS[i % 3], s=60, edgecolors="black", zorder=5)
        ax2.set_title(title, fontsize=9)
        ax2.set_xlabel(xlabel, fontsize=8)
        ax2.set_ylabel(ylabel, fontsize=8)
        ax2.tick_params(labelsize=7)
        ax2.grid(True, lw=0.3, color="0.85")
    if not ok:
        fig.text(0.5, 0.01, f"NO GRASP: {plan.reason}", ha="center", va="bottom", fontsize=11,
                 color="#b00000", wrap=True)
    else:
        who = "red finger 1, blue finger 2" if len(contacts) == 2 else "red finger A, blue B, green C"
        fig.text(0.5, 0.02, f"dots: contacts ({who}); arrows: inward normals; "
                 "black boxes: fingers (solid) and palm (dashed) at the top grasp; dashed lines: next grasps",
                 ha="center", va="bottom", fontsize=8, color="0.3")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", metadata={"Software": None})
    log.debug("wrote %s", path)
    return path


def _spacing(pts: np.ndarray) -> float:
    """Median distance of a point to its nearest neighbour [m] (sets the dot size)."""
    from scipy.spatial import cKDTree

    sample = pts[:: max(1, len(pts) // 2000)]
    d, _ = cKDTree(pts).query(sample, k=2)
    gap = float(np.median(d[:, 1]))
    return gap if gap > 0 else 1e-3


def _fade(colors: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Depth cue: blend (N, 3) RGB in [0, 1] toward white, up to 65 % for the farthest points."""
    span = float(np.ptp(depth))
    w = 0.65 * (depth - depth.min()) / span if span > 0 else np.zeros(len(depth))
    return colors * (1.0 - w[:, None]) + w[:, None]


def _marker_area(diameter_px: float, dpi: int) -> float:
    """Scatter ``s`` (points^2) for a dot about ``diameter_px`` pixels wide (2 to 10 px)."""
    px = float(np.clip(diameter_px, 2.0, 10.0))
    return (px * 72.0 / dpi) ** 2


def _view_direction(T: np.ndarray | None) -> np.ndarray:
    """Unit vector from the scene toward the 3-D camera (z up).

    With a grasp: mostly along the TCP's y (both fingers and the palm in profile),
    tilted toward the palm side and a little upward, so the contacts stay visible.
    """
    if T is None:
        v = np.array([-0.6, -0.9, 0.55])
    else:
        x, y, z = T[:3, 0], T[:3, 1], T[:3, 2]
        v = y - 0.5 * z + 0.25 * x
        if v[2] < 0.2:  # keep the camera above the object
            v = v + np.array([0.0, 0.0, 0.2 - v[2]])
        if np.linalg.norm(v[:2]) < 1e-6:
            v = v + np.array([0.3, 0.0, 0.0])
    return v / np.linalg.norm(v)
