"""A trial's grasp against the truth: what the planner was given, the true surface it was not, and the pads.

A camera trial fails for one of two reasons: the cloud the planner saw misled it (the completion guessed a
far side that is not there), or the grasp it chose on a faithful cloud did not hold. The video cannot tell
them apart; this picture can. Two cross-sections through the pads in the grasp's TCP frame (closing axis x,
across the pads y, approach z, the palm at the top) show the true surface (grey, sampled on the object's
mesh at the pose it settled in) under the planner's cloud coloured by confidence (observed, bounded by the
silhouette, guessed), the pads as they approached (dotted: the pre-shape, wider where a contact was
doubted), where the plan put them (red) and where they stopped closing (dashed); a top
view shows the whole object. The title gives the outcome, and how far each planned contact lies from the
true surface: a far contact 20 mm off it is a completion error, not a physics one.

Matplotlib (Agg), no GL: about 0.9 s of CPU per picture (half of it matplotlib's), the same bytes on every run.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image
from scipy.spatial import cKDTree

from quickgrasp.gripper import ROBOTIQ_2F85, GripperSpec
from sim.perception.completion import CompletedCloud, completion_error, oracle_cloud
from sim.trials.trial import TrialRun

__all__ = ["GraspView", "TRUTH_POINTS", "grasp_view", "write_grasp_figure"]

#: Samples of the true surface drawn (and measured against): about 1.5 mm apart on a mustard bottle.
TRUTH_POINTS = 40_000
#: Half-thickness of each cross-section's slab beyond the pads [m]: the slice holds the object under the pads.
SLAB_MARGIN = 0.004
#: Confidence bins of the cloud's points (the completions' levels: observed 1, bounded 0.85, guessed 0.5).
CONFIDENCE_BINS = (
    (0.99, "observed", "#1f4e9c"),
    (0.70, "bounded by the silhouette", "#1b9e77"),
    (-1.0, "guessed", "#e6850e"),
)
TRUTH_COLOR = "0.72"
PAD_THICKNESS = 0.006  # [m]: the pads drawn along the closing axis (the 2F-85's silicone pads are ~5 mm)
#: Pad outlines: as planned, as they approached (pre-shaped), where they stopped closing.
PLANNED_STYLE: dict[str, Any] = dict(ec="#c00000", lw=1.6)
APPROACH_STYLE: dict[str, Any] = dict(ec="0.45", lw=1.0, ls=":")
STOPPED_STYLE: dict[str, Any] = dict(ec="black", lw=1.2, ls="--")
_LABEL_BOX = dict(facecolor="white", alpha=0.8, edgecolor="none", pad=1.5)


@dataclass(frozen=True)
class GraspView:
    """The numbers a grasp figure shows.

    Attributes:
        pose: (4, 4) T_world_tcp of the grasp drawn (the executed one, else the planner's first), or None.
        width: its planned width [m]; closed_width: where the pads stopped, or None (not executed).
        opening: the pad-to-pad opening the fingers approached with (or would have) [m], or None.
        contacts: (k, 3) its planned contacts, world [m] (k = 0 without a grasp).
        contact_offsets: (k,) each contact's distance to the true surface [m].
        truth: (TRUTH_POINTS, 3) samples of the true surface, world [m], in the pose the object settled in.
        reconstructed_median, reconstructed_p90: the reconstructed points' distances to it [m] (None: none).
        executed: whether the grasp drawn was executed (else the IK or the planner stopped the trial first).
    """

    pose: np.ndarray | None
    width: float | None
    closed_width: float | None
    contacts: np.ndarray
    opening: float | None
    contact_offsets: np.ndarray
    truth: np.ndarray
    reconstructed_median: float | None
    reconstructed_p90: float | None
    executed: bool


def grasp_view(run: TrialRun, rng: np.random.Generator) -> GraspView:
    """The grasp of ``run`` against the true surface, sampled with ``rng`` (the trial's ``truth`` stream).

    Raises:
        ValueError: the run has no snapshot or no settled object pose (a trial that built no scene).
    """
    snap = run.snapshot
    if snap is None or run.object_pose is None:
        raise ValueError("the trial built no scene: nothing to draw")
    truth = oracle_cloud(snap.obj, run.object_pose, TRUTH_POINTS, rng)
    pose = width = closed = opening = None
    contacts = np.zeros((0, 3))
    executed = run.motion is not None
    if run.motion is not None:
        t = run.motion.target
        pose, width, contacts = np.asarray(run.motion.T_grasp), float(t.width), np.asarray(t.contacts)
        if run.result.preshape_width_mm is not None:  # what the rollout drove, as the trial recorded it
            opening = run.result.preshape_width_mm / 1000
        if run.outcome is not None:
            closed = float(run.outcome.closed_width)
    elif run.planned is not None and run.planned.grasps:
        g = run.planned.grasps[0]
        pose, width, contacts, opening = np.asarray(g.pose), float(g.width), np.asarray(g.contacts), float(g.opening)
    offsets = cKDTree(truth).query(contacts)[0] if len(contacts) else np.zeros(0)
    err = completion_error(snap.cloud, truth, snap.scene.table_top_z)
    return GraspView(
        pose=pose,
        width=width,
        closed_width=closed,
        contacts=contacts,
        opening=opening,
        contact_offsets=np.asarray(offsets, dtype=np.float64),
        truth=truth,
        reconstructed_median=err.reconstructed_median,
        reconstructed_p90=err.reconstructed_p90,
        executed=executed,
    )


def _title(run: TrialRun, view: GraspView) -> tuple[str, str]:
    r = run.result
    oracle = " [ORACLE cloud: the true mesh]" if r.oracle else ""
    outcome = "lifted and held" if r.ok else ("lifted" if r.lifted else "failed")
    if r.failure is not None:
        outcome += f" ({r.failure.value})"
    head = f"{r.scenario} #{r.trial} | {r.planner} on {r.completion}{oracle} | {outcome}: {r.detail}"
    parts = []
    if view.width is not None:
        w = f"{'executed' if view.executed else 'planned (not executed)'} grasp {1000 * view.width:.1f} mm wide"
        if view.opening is not None:
            w += f", approached {1000 * view.opening:.1f} mm open"
        if view.closed_width is not None:
            w += f", the pads stopped at {1000 * view.closed_width:.1f} mm"
        parts.append(w)
        offs = " / ".join(f"{1000 * d:.1f}" for d in view.contact_offsets)
        parts.append(f"planned contacts {offs} mm from the true surface")
    if view.reconstructed_median is not None:
        parts.append(
            f"reconstructed points {1000 * view.reconstructed_median:.1f} mm from it (median; "
            f"90 % within {1000 * (view.reconstructed_p90 or 0.0):.1f})"
        )
    return head, "; ".join(parts)


def _scatter(ax, uv_truth: np.ndarray, uv_cloud: np.ndarray, confidence: np.ndarray, size: float) -> None:
    ax.scatter(uv_truth[:, 0], uv_truth[:, 1], s=size, c=TRUTH_COLOR, linewidths=0, label="true surface (unseen)")
    for i, (lo, name, colour) in enumerate(CONFIDENCE_BINS):
        hi = np.inf if i == 0 else CONFIDENCE_BINS[i - 1][0]
        m = (confidence >= lo) & (confidence < hi)
        if m.any():
            label = f"{name} ({m.sum()})"
            ax.scatter(uv_cloud[m, 0], uv_cloud[m, 1], s=2.2 * size, c=colour, linewidths=0, label=label)


def _pads(ax, half_open: float, u_axis: int, v_axis: int, spec: GripperSpec, style: dict) -> None:
    """The two pads as rectangles in the (u, v) panel of TCP axes ``u_axis``, ``v_axis`` (v drawn as -axis)."""
    from matplotlib.patches import Rectangle

    half = {1: 0.5 * spec.pad_width, 2: 0.5 * spec.pad_height}
    for side in (-1.0, 1.0):
        lo = np.zeros(3)
        hi = np.zeros(3)
        lo[0], hi[0] = sorted((side * half_open, side * (half_open + PAD_THICKNESS)))
        for a in (1, 2):
            lo[a], hi[a] = -half[a], half[a]
        u0, u1 = 1000 * lo[u_axis], 1000 * hi[u_axis]
        v0, v1 = -1000 * hi[v_axis], -1000 * lo[v_axis]
        ax.add_patch(Rectangle((u0, v0), u1 - u0, v1 - v0, fill=False, **style))


def _pad_legend(ax, view: GraspView) -> None:
    """Which pad outline is which, in the second section's lower right."""
    from matplotlib.lines import Line2D

    entries = [(PLANNED_STYLE, "pads as planned")]
    if view.opening is not None:
        entries.insert(0, (APPROACH_STYLE, "pads as they approached"))
    if view.closed_width is not None:
        entries.append((STOPPED_STYLE, "pads where they stopped"))
    handles = [Line2D([], [], color=s["ec"], lw=s["lw"], ls=s.get("ls", "-"), label=t) for s, t in entries]
    ax.legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.85)


def _up_arrow(ax, up_local: np.ndarray, u: int, v: int) -> None:
    """World up as seen in a section panel (screen axes: TCP ``u`` right, TCP ``-v`` up), lower left."""
    d = np.array([up_local[u], -up_local[v]])
    n = float(np.linalg.norm(d))
    base = (0.08, 0.1)
    if n < 0.2:  # up runs along the viewing axis
        ax.text(*base, "world up: along the view", transform=ax.transAxes, fontsize=8, color="0.25", bbox=_LABEL_BOX)
        return
    tip = (base[0] + 0.07 * d[0] / n, base[1] + 0.07 * d[1] / n)
    ax.annotate("", xy=tip, xytext=base, xycoords="axes fraction",
                arrowprops=dict(arrowstyle="-|>", color="0.25", lw=1.5))  # fmt: skip
    ax.text(tip[0] + 0.01, tip[1] + 0.01, "world up", transform=ax.transAxes, fontsize=8, color="0.25", bbox=_LABEL_BOX)


def write_grasp_figure(
    run: TrialRun, path: str | Path, rng: np.random.Generator, *, gripper: GripperSpec = ROBOTIQ_2F85
) -> GraspView:
    """Write the PNG of ``run``'s grasp against the true surface (module docstring) and return its numbers.

    Args:
        run: a finished trial (``sim.trials.trial.run_trial_detailed``).
        path: the .png to write (parent folders are made).
        rng: samples the true surface (the trial's ``truth`` stream: the same picture on every run).
        gripper: the pads' size.
    """
    import matplotlib

    view = grasp_view(run, rng)
    with matplotlib.rc_context():
        matplotlib.rcdefaults()  # the same picture whatever another module set globally (report.py's style)
        _draw(run, view, Path(path), gripper)
    return view


def _draw(run: TrialRun, view: GraspView, out: Path, gripper: GripperSpec) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cloud: CompletedCloud = run.snapshot.cloud  # type: ignore[union-attr]  # grasp_view checked it
    fig = Figure(figsize=(18, 6.6), dpi=90)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    head, sub = _title(run, view)
    fig.suptitle(head + ("\n" + sub if sub else ""), fontsize=10)
    size = 1.2
    if view.pose is not None and view.width is not None:
        R, o = view.pose[:3, :3], view.pose[:3, 3]
        lt, lc = (view.truth - o) @ R, (cloud.points - o) @ R
        half_open = 0.5 * view.width
        across = 0.5 * gripper.pad_width + SLAB_MARGIN
        tall = 0.5 * gripper.pad_height + SLAB_MARGIN
        panels = (
            # (u axis, v axis, slab axis, slab half-width, title)
            (0, 1, 2, tall, "section through the pads, seen from behind the palm (x closing, y across)"),
            (0, 2, 1, across, "section through the pads, seen across them (x closing, z approach, palm up)"),
        )
        for ax, (u, v, d, slab, title) in zip(axes[:2], panels):
            mt, mc = np.abs(lt[:, d]) < slab, np.abs(lc[:, d]) < slab
            _scatter(ax, 1000 * np.c_[lt[mt, u], -lt[mt, v]], 1000 * np.c_[lc[mc, u], -lc[mc, v]],
                     cloud.confidence[mc], size)  # fmt: skip
            if view.opening is not None:
                _pads(ax, 0.5 * view.opening, u, v, gripper, APPROACH_STYLE)
            _pads(ax, half_open, u, v, gripper, PLANNED_STYLE)
            if view.closed_width is not None:
                _pads(ax, 0.5 * view.closed_width, u, v, gripper, STOPPED_STYLE)
            ax.set_title(title, fontsize=9)
            ax.set_xlabel(f"{'xyz'[u]} [mm]", fontsize=8)
            ax.set_ylabel(f"-{'xyz'[v]} [mm]", fontsize=8)  # drawn negated: the views stay right-handed
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, lw=0.3, color="0.88")
            ax.tick_params(labelsize=7)
            _up_arrow(ax, R.T @ np.array([0.0, 0.0, 1.0]), u, v)
        axes[0].legend(loc="upper right", fontsize=7, markerscale=5, framealpha=0.85)
        _pad_legend(axes[1], view)
    else:  # no grasp: the object from two sides, world frame
        for ax, (u, name) in zip(axes[:2], ((0, "x"), (1, "y"))):
            _scatter(ax, 1000 * view.truth[:, [u, 2]], 1000 * cloud.points[:, [u, 2]], cloud.confidence, size)
            ax.set_title(f"the whole object from the side (world {name}, z)", fontsize=9)
            ax.set_xlabel(f"{name} [mm]", fontsize=8)
            ax.set_ylabel("z [mm]", fontsize=8)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, lw=0.3, color="0.88")
            ax.tick_params(labelsize=7)
        axes[0].legend(loc="upper right", fontsize=7, markerscale=5, framealpha=0.85)
    ax = axes[2]
    _scatter(ax, 1000 * view.truth[:, :2], 1000 * cloud.points[:, :2], cloud.confidence, size)
    if len(view.contacts):
        c = 1000 * view.contacts
        ax.plot(c[:, 0], c[:, 1], color="#c00000", lw=1.5)
        ax.scatter(c[:, 0], c[:, 1], s=40, color="#c00000", edgecolors="black", zorder=5, label="planned contacts")
    cam = np.asarray(run.snapshot.camera.pos[:2], dtype=float) * 1000  # type: ignore[union-attr]  # checked
    mid = 1000 * cloud.points[:, :2].mean(axis=0)
    reach = 0.45 * float(np.ptp(1000 * view.truth[:, :2], axis=0).max())
    d = reach * (cam - mid) / max(float(np.linalg.norm(cam - mid)), 1e-9)
    ax.annotate("", xy=tuple(mid + d), xytext=tuple(mid), arrowprops=dict(arrowstyle="-|>", color="#1f4e9c"))
    ax.text(*(mid + 1.1 * d), "D455", color="#1f4e9c", fontsize=8, ha="center", va="center")
    ax.set_title("the whole object from above (world x, y); arrow: toward the camera", fontsize=9)
    ax.set_xlabel("x [mm]", fontsize=8)
    ax.set_ylabel("y [mm]", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3, color="0.88")
    ax.tick_params(labelsize=7)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi)  # the figure's own dpi, not rcParams' (report.py sets them)
    # A 64-colour palette (the picture has a dozen colours and their anti-aliasing): a quarter of the bytes,
    # which a batch's failures and the docs add up.
    image = (
        Image.open(buf).convert("RGB").quantize(colors=64, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    image.save(tmp, format="PNG", optimize=True)
    os.replace(tmp, out)  # whole or absent: a worker killed while writing leaves no half picture
