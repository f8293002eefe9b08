"""Pictures of a plan (cloud coloured by patch, contacts, normals, gripper outline) and of patches."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from quickgrasp.errors import InputError
from quickgrasp.gripper import GripperSpec, contact_doubt, get_gripper
from quickgrasp.pose import gripper_boxes
from quickgrasp.result import Grasp, GraspPlan

__all__ = [
    "PALETTE",
    "UNPATCHED",
    "FINGER_COLORS",
    "segment_colors",
    "plot_plan",
    "plot_patches",
    "new_figure",
    "save_png",
]

log = logging.getLogger(__name__)

#: Patch colours, RGB uint8: Kelly's colours of maximum contrast without the greys,
#: ordered so neighbouring labels differ strongly. Label i gets ``PALETTE[i % len]``.
PALETTE = np.array(
    [
        (0xFF, 0xB3, 0x00),
        (0x80, 0x3E, 0x75),
        (0xFF, 0x68, 0x00),
        (0xA6, 0xBD, 0xD7),
        (0xC1, 0x00, 0x20),
        (0xCE, 0xA2, 0x62),
        (0x00, 0x7D, 0x34),
        (0xF6, 0x76, 0x8E),
        (0x00, 0x53, 0x8A),
        (0xFF, 0x7A, 0x5C),
        (0x53, 0x37, 0x7A),
        (0xFF, 0x8E, 0x00),
        (0xB3, 0x28, 0x51),
        (0xF4, 0xC8, 0x00),
        (0x7F, 0x18, 0x0D),
        (0x93, 0xAA, 0x00),
        (0x59, 0x33, 0x15),
        (0xF1, 0x3A, 0x13),
        (0x23, 0x2C, 0x16),
    ],
    dtype=np.uint8,
)
#: Colour of points in no patch (label -1).
UNPATCHED = np.array((185, 185, 185), dtype=np.uint8)

FINGER_COLORS = ("#d62728", "#1f77b4", "#2ca02c")  # finger 1 / A, finger 2 / B, C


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


def _gripper_wireframe(spec: GripperSpec, width: float, doubt: float = 0.0) -> tuple[np.ndarray, tuple]:
    """Boxes to draw in the TCP frame [m] and their (colour, line style).

    From the planner's collision model (fingers open as they approach, wider by
    ``spec.preshape_per_doubt * doubt`` on doubted contacts, palm, pad sweeps): the palm, the two
    open fingers, and the same fingers moved along x to close on a part ``width`` wide (the pad
    sweeps are left out).
    """
    model = gripper_boxes(spec, width, doubt=doubt)
    open1, open2, palm = model[0], model[1], model[2]
    shift1 = -0.5 * width - open1[1, 0]  # finger 1's inner face to x = -width/2
    shift2 = 0.5 * width - open2[0, 0]  # finger 2's inner face to x = +width/2
    closed1 = open1 + np.array([shift1, 0.0, 0.0])
    closed2 = open2 + np.array([shift2, 0.0, 0.0])
    boxes = [open1, open2, palm, closed1, closed2]  # open first: the closed fingers draw over them
    styles = (("0.55", ":"), ("0.55", ":"), ("black", "--"), ("black", "-"), ("black", "-"))
    return np.array([_corners(b[0], b[1]) for b in boxes]), styles


def _corners(lo: npt.ArrayLike, hi: npt.ArrayLike) -> np.ndarray:
    """(8, 3) corners of an axis-aligned box; corner i takes hi on axis j when bit j of i is set."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return np.array([[(hi if (i >> j) & 1 else lo)[j] for j in range(3)] for i in range(8)])


#: The 12 edges of a box as corner index pairs (corners differing in one bit).
_EDGES = tuple((i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1)


def _points_of(cloud: Any) -> np.ndarray:
    pts = np.asarray(getattr(cloud, "points", cloud), dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise InputError(f"a cloud to draw must be (N, 3) points with N > 0, got shape {pts.shape}")
    return pts


def _frame(pose: np.ndarray | None) -> np.ndarray:
    """T (4, 4) the panels are drawn in: the top grasp's TCP, or the cloud frame looking down
    (axes flipped so the orthographic panels read plain x, y and z of the cloud)."""
    if pose is not None:
        return pose
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down from above: approach = -z
    return T


def _title(plan: GraspPlan, gripper: GripperSpec, n_points: int, n_patches: int | None) -> str:
    timing = plan.timing_ms or {}
    total = timing.get("total")
    stages = [(k, v) for k, v in timing.items() if k != "total"]
    line1 = (
        f"QuickGrasp  ·  status: {plan.status.value}  ·  gripper {gripper.name} "
        f"(opening {gripper.max_opening * 1e3:.0f} mm)  ·  {n_points} points"
    )
    if n_patches is not None:
        line1 += f", {n_patches} patches"
    if plan.ok:
        best = plan.grasp(0)
        flags = "  ".join(f"{k} {'yes' if v else 'no'}" for k, v in best.force_closure.items())
        line2 = (
            f"best of {len(plan.grasps)}: width {best.width * 1e3:.1f} mm  ·  cost {best.cost:.4g}  ·  "
            f"force closure: {flags}"
        )
        if best.confidence < 1.0:
            line2 += f"  ·  contact confidence {best.confidence:.2f}"
    else:
        line2 = f"no grasp: {plan.reason}"
    line3 = ""
    if total is not None:
        line3 = f"plan time {total:.1f} ms"
        if stages:
            line3 += " (" + ", ".join(f"{k} {v:.1f}" for k, v in stages) + ")"
    return "\n".join(x for x in (line1, line2, line3) if x)


def plot_plan(
    plan: GraspPlan, cloud: Any, patches: Any, path: str | Path, *, gripper: str | GripperSpec = "2f85", dpi: int = 100
) -> Path:
    """Draw ``plan`` on its cloud and write a PNG (matplotlib, Agg backend).

    Three panels: a perspective view, the view along the top grasp's approach axis
    (from behind the palm) and the view along its closing axis (palm at the top).
    Points are coloured by patch (:func:`segment_colors`); the top grasp's contacts
    are large dots with arrows along the inward normals (the finger force
    directions); the gripper's box model (:func:`quickgrasp.pose.gripper_boxes`)
    is drawn as a wireframe at the top grasp's pose: the fingers closed on the
    contacts (black), the palm (black, dashed) and the fingers open as they
    approach (grey, dashed); lower-ranked grasps are thin
    dashed contact lines in the perspective view. For a plan with no grasp the
    panels show the cloud from above and the side, and the title gives the reason.

    Args:
        plan: the planner's result.
        cloud: the cloud the plan was made on: anything with ``points`` (N, 3) [m]
            (a prepared ``Cloud``) or an (N, 3) array. If it has ``confidence`` (N,)
            in [0, 1] below 1 anywhere, dots shrink with falling confidence.
        patches: its segmentation (anything with ``labels`` (N,)), or None (all grey).
        path: the PNG to write (parent folders are created).
        gripper: the gripper preset name or spec the plan used.
        dpi: resolution; the figure is 16 x 6 inches.

    Returns:
        The path written.
    """
    spec = get_gripper(gripper)
    pts, colors, belief, n_patches = _cloud_inputs(cloud, patches)
    grasp = plan.grasp(0) if plan.ok else None
    others = np.asarray(plan.grasps.contacts[1:6]) if plan.ok else np.zeros((0, 2, 3))
    scene = _scene(pts, colors, belief, grasp, others, spec)
    if scene.ok:
        who = "red finger 1, blue finger 2" if len(scene.contacts) == 2 else "red finger A, blue B, green C"
        small = "; small dots: low-confidence (reconstructed) points" if scene.size.min() < 1 else ""
        footer = (
            f"big dots: contacts ({who}); arrows: inward normals; black: fingers closed on the "
            f"contacts, palm dashed; grey: fingers open on approach; dashed lines: next grasps{small}"
        )
        return _figure(scene, _title(plan, spec, len(pts), n_patches), footer, None, path, dpi)
    return _figure(scene, _title(plan, spec, len(pts), n_patches), f"NO GRASP: {plan.reason}", "#b00000", path, dpi)


def plot_patches(cloud: Any, patches: Any, path: str | Path, *, dpi: int = 100) -> Path:
    """Draw a segmentation (the paper's Fig. 2) and write a PNG: three views, one colour per patch.

    Args:
        cloud: anything with ``points`` (N, 3) [m] (a prepared ``Cloud``) or an (N, 3) array.
        patches: its segmentation (anything with ``labels`` (N,), -1 = no patch, grey).
        path: the PNG to write (parent folders are created).
        dpi: resolution; the figure is 16 x 6 inches.

    Returns:
        The path written.
    """
    if patches is None:
        raise InputError("plot_patches needs patches (soft_region_growing's result)")
    pts, colors, belief, n_patches = _cloud_inputs(cloud, patches)
    labels = np.asarray(patches.labels)
    sizes = np.bincount(labels[labels >= 0]) if (labels >= 0).any() else np.zeros(0, dtype=int)
    largest = ", ".join(str(int(x)) for x in np.sort(sizes[sizes > 0])[::-1][:8])
    title = (
        f"QuickGrasp soft region growing  ·  {len(pts)} points  ·  {n_patches} patches"
        f"{f' (largest: {largest} points)' if largest else ''}  ·  "
        f"{int((labels < 0).sum())} points in no patch (grey)"
    )
    footer = "one colour per planar patch (fixed palette); grey: in no patch"
    if belief is not None:
        footer += "; small dots: low-confidence (reconstructed) points"
    scene = _scene(pts, colors, belief, None, np.zeros((0, 2, 3)), None)
    return _figure(scene, title, footer, None, path, dpi)


def _cloud_inputs(cloud: Any, patches: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, int | None]:
    """Points (N, 3) [m], RGB (N, 3) in [0, 1], confidence (N,) or None, patch count or None."""
    pts = _points_of(cloud)
    labels = None if patches is None else np.asarray(patches.labels)
    if labels is not None and labels.shape != (len(pts),):
        raise InputError(f"patch labels {labels.shape} do not match the cloud's {len(pts)} points")
    colors = (segment_colors(labels) if labels is not None else np.tile(UNPATCHED, (len(pts), 1))).astype(
        np.float64
    ) / 255.0
    n_patches = None if labels is None else int(len(np.unique(labels[labels >= 0])))
    belief = getattr(cloud, "confidence", None)
    belief = None if belief is None else np.asarray(belief, dtype=np.float64)
    if belief is not None and (belief.shape != (len(pts),) or np.all(belief >= 1.0)):
        belief = None  # fully observed (or unknown): every dot full size
    return pts, colors, belief, n_patches


def _figure(scene: _Scene, title: str, footer: str, alert: str | None, path: str | Path, dpi: int) -> Path:
    """Lay out the three panels, the title and a footer line (in colour ``alert`` if given)."""
    fig = new_figure(16, 6, dpi)
    fig.subplots_adjust(left=0.02, right=0.99, bottom=0.11, top=0.84, wspace=0.18)
    fig.suptitle(title, fontsize=10, x=0.01, ha="left", y=0.985)
    _perspective_panel(fig, fig.add_subplot(1, 3, 1, projection="3d"), scene)
    # True (unmirrored) orthographic views: each looks along +axis d of the drawing
    # frame; screen right = axis a, screen up = -axis b (right x up = -forward).
    if scene.ok:
        views = (
            (0, 1, 2, "view along the approach axis, from behind the palm", "TCP x, closing axis [mm]", "TCP -y [mm]"),
            (
                1,
                2,
                0,
                "view along the closing axis, from finger 1 (palm on top)",
                "TCP y [mm]",
                "TCP -z, toward the palm [mm]",
            ),
        )
    else:
        views = (
            (0, 1, 2, "view from above", "x [mm]", "y [mm]"),
            (1, 2, 0, "view from -x (side)", "-y [mm]", "z [mm]"),
        )
    for k, view in enumerate(views):
        _ortho_panel(fig, fig.add_subplot(1, 3, 2 + k), scene, *view)
    if alert is not None:
        fig.text(0.5, 0.01, footer, ha="center", va="bottom", fontsize=11, color=alert, wrap=True)
    else:
        fig.text(0.5, 0.02, footer, ha="center", va="bottom", fontsize=8, color="0.3")
    return save_png(fig, path)


def new_figure(width: float, height: float, dpi: int) -> Any:
    """A Matplotlib figure (width x height inches) on the Agg canvas: no pyplot state, no display needed."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` as a PNG at ``path`` (atomically: a reader never sees a half-written picture),
    without the Software tag, so the same figure gives the same bytes."""
    from quickgrasp.fileio import atomic_open

    path = Path(path)
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format="png", metadata={"Software": None})
    log.debug("wrote %s", path)
    return path


@dataclass(frozen=True)
class _Scene:
    """What the panels draw, in millimetres. ``T`` maps the drawing frame to the cloud frame
    (the top grasp's TCP, or the centroid looking down); ``local`` are the points in it."""

    ok: bool
    T: np.ndarray  # (4, 4), metres
    points: np.ndarray  # (N, 3) cloud frame [mm]
    local: np.ndarray  # (N, 3) drawing frame [mm]
    colors: np.ndarray  # (N, 3) RGB in [0, 1]
    spacing: float  # typical point spacing [mm]
    size: np.ndarray  # (N,) dot scale in [0.35, 1]: low-confidence points are smaller
    contacts: np.ndarray  # (k, 3) drawing frame [mm] (empty without a grasp)
    normals: np.ndarray  # (k, 3) unit, drawing frame
    boxes: np.ndarray  # (B, 8, 3) gripper box corners, drawing frame [mm]
    styles: tuple  # B (colour, line style) pairs
    arrow: float  # normal arrow length [mm]
    others: np.ndarray  # (M-1, k, 3) contacts of the lower-ranked grasps, cloud frame [mm]


def _scene(
    pts: np.ndarray,
    colors: np.ndarray,
    belief: np.ndarray | None,
    grasp: Grasp | None,
    others: np.ndarray,
    spec: GripperSpec | None,
) -> _Scene:
    T = _frame(None if grasp is None else np.asarray(grasp.pose, dtype=np.float64))
    R, t = T[:3, :3], T[:3, 3]
    mm = 1e3
    if grasp is not None:
        assert spec is not None
        contacts = (np.asarray(grasp.contacts) - t) @ R * mm
        normals = np.asarray(grasp.normals) @ R
        boxes, styles = _gripper_wireframe(spec, grasp.width, contact_doubt(grasp.confidence))
        boxes = boxes * mm
        others = others * mm
    else:
        contacts = normals = np.zeros((0, 3))
        boxes, styles = np.zeros((0, 8, 3)), ()
    return _Scene(
        ok=grasp is not None,
        T=T,
        points=pts * mm,
        local=(pts - t) @ R * mm,
        colors=colors,
        spacing=_spacing(pts) * mm,
        size=np.ones(len(pts)) if belief is None else 0.35 + 0.65 * np.clip(belief, 0.0, 1.0),
        contacts=contacts,
        normals=normals,
        boxes=boxes,
        styles=styles,
        arrow=0.35 * float(np.ptp(pts, axis=0).max()) * mm,
        others=others,
    )


def _perspective_panel(fig, ax, scene: _Scene) -> None:
    """Panel 1: the cloud frame in perspective (z up), camera beside the grasp."""
    R, t = scene.T[:3, :3], scene.T[:3, 3] * 1e3
    ax.computed_zorder = False  # draw in call order: cloud, then gripper and contacts on top
    ax.set_proj_type("persp")
    view = _view_direction(scene.T if scene.ok else None)
    ax.view_init(
        elev=float(np.degrees(np.arcsin(np.clip(view[2], -1, 1)))), azim=float(np.degrees(np.arctan2(view[1], view[0])))
    )
    P = scene.points
    boxes = scene.boxes @ R.T + t  # (B, 8, 3) cloud frame [mm]
    span = np.vstack([P, boxes.reshape(-1, 3)])
    lo, hi = span.min(axis=0), span.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    # The cube of side 2*half fills roughly 60 % of the panel's width.
    px_per_mm = 0.6 * fig.get_figwidth() * fig.dpi / 3 / (2 * half)
    depth = P @ view
    order = np.argsort(depth, kind="stable")  # far first: nearer points paint over
    ax.scatter(
        P[order, 0],
        P[order, 1],
        P[order, 2],
        c=_fade(scene.colors, -depth)[order],
        s=_marker_area(scene.spacing * px_per_mm, fig.dpi) * scene.size[order] ** 2,
        depthshade=False,
        linewidths=0,
    )
    for box, (colour, style) in zip(boxes, scene.styles):
        for a, b in _EDGES:
            ax.plot(*np.c_[box[a], box[b]], color=colour, lw=1.0, ls=style)
    for c in scene.others:
        ax.plot(*np.c_[c[0], c[1:].mean(axis=0)], color="0.25", lw=0.8, ls="--")
    if scene.ok:
        world_c = scene.contacts @ R.T + t
        world_n = scene.normals @ R.T
        for i, (c, n) in enumerate(zip(world_c, world_n)):
            tail = c - n * scene.arrow
            ax.quiver(*tail, *(n * scene.arrow), color=FINGER_COLORS[i % 3], lw=2.0, arrow_length_ratio=0.25)
            ax.scatter(*c[:, None], color=FINGER_COLORS[i % 3], s=60, edgecolors="black", depthshade=False)
        ax.plot(*np.c_[world_c[0], world_c[1:].mean(axis=0)], color="black", lw=1.5)  # finger 1 (A) to 2 (B, C)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    for name, setter in zip("xyz", (ax.set_xlabel, ax.set_ylabel, ax.set_zlabel)):
        setter(f"{name} [mm]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title("perspective (cloud frame)", fontsize=9)


def _ortho_panel(fig, ax, scene: _Scene, a: int, b: int, d: int, title: str, xlabel: str, ylabel: str) -> None:
    """An orthographic panel: screen (u, v) = (local[a], -local[b]), viewer on the -d side."""
    from matplotlib.patches import Rectangle

    def uv(q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(q)
        return np.c_[q[:, a], -q[:, b]]

    pts = uv(scene.local)
    extent = [pts, uv(scene.boxes.reshape(-1, 3)), uv(scene.contacts - scene.normals * scene.arrow)]
    allq = np.vstack(extent)  # the view holds the cloud, the gripper and the arrow tails
    lo, hi = allq.min(axis=0), allq.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.55 * (hi - lo) + 2.0
    box = ax.get_position()
    w_px, h_px = box.width * fig.get_figwidth() * fig.dpi, box.height * fig.get_figheight() * fig.dpi
    half_u = max(half[0], half[1] * w_px / h_px)  # equal scale on both axes
    half_v = half_u * h_px / w_px
    ax.set_xlim(mid[0] - half_u, mid[0] + half_u)
    ax.set_ylim(mid[1] - half_v, mid[1] + half_v)
    order = np.argsort(-scene.local[:, d], kind="stable")  # far (large d) first
    ax.scatter(
        pts[order, 0],
        pts[order, 1],
        c=_fade(scene.colors, scene.local[:, d])[order],
        linewidths=0,
        s=_marker_area(scene.spacing * w_px / (2 * half_u), fig.dpi) * scene.size[order] ** 2,
    )
    for corners, (colour, style) in zip(scene.boxes, scene.styles):
        q = uv(corners)
        qlo, qhi = q.min(axis=0), q.max(axis=0)
        ax.add_patch(Rectangle(tuple(qlo), *(qhi - qlo), fill=False, ec=colour, lw=1.2, ls=style))
    for i in np.argsort(-scene.contacts[:, d], kind="stable"):  # nearest contact drawn last
        head = uv(scene.contacts[i])[0]
        tail = uv(scene.contacts[i] - scene.normals[i] * scene.arrow)[0]
        ax.annotate(
            "",
            xy=tuple(head),
            xytext=tuple(tail),
            arrowprops=dict(arrowstyle="-|>", color=FINGER_COLORS[i % 3], lw=2.0),
        )
        ax.scatter([head[0]], [head[1]], color=FINGER_COLORS[i % 3], s=60, edgecolors="black", zorder=5)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.3, color="0.85")


def _spacing(pts: np.ndarray) -> float:
    """Median distance of a point to its nearest neighbour [m] (sets the dot size)."""
    from quickgrasp.spatial import PointIndex

    sample = pts[:: max(1, len(pts) // 2000)]
    d, _ = PointIndex(pts).query(sample, k=2)
    gap = float(np.median(d[:, 1]))
    return gap if gap > 0 else 1e-3


def _fade(colors: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Depth cue: blend (N, 3) RGB in [0, 1] toward white, up to 65 % for the farthest points."""
    span = float(np.ptp(depth))
    w = 0.65 * (depth - depth.min()) / span if span > 0 else np.zeros(len(depth))
    return colors * (1.0 - w[:, None]) + w[:, None]


def _marker_area(diameter_px: float, dpi: int) -> float:
    """Scatter ``s`` (points^2) for a dot about ``diameter_px`` pixels wide (1.3 x the point spacing, 2 to 14 px)."""
    px = float(np.clip(1.3 * diameter_px, 2.0, 14.0))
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
