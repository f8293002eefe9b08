"""Pictures of Table I: ours against the best achievable grasp per object and σ, and the spread of
the top grasp under resampling (Matplotlib, Agg backend; the ``viz`` extra)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quickgrasp.errors import InputError
from quickgrasp.table1 import (
    RESAMPLE_SETTINGS,
    RESAMPLE_SPREAD_M,
    CeilingCell,
    ceiling_cells,
    ceiling_summary,
    has_best_achievable,
    ours_on_own_trials,
    resample_spread,
    resample_within,
    squeeze_midpoint,
    versus_trials,
)
from quickgrasp.table1_result import ObjectRow, ResampleCount, Table1Result
from quickgrasp.viz import FINGER_COLORS, new_figure, save_png

__all__ = [
    "plot_scores",
    "plot_stability",
    "plot_grasps",
    "plot_resampled",
    "worst_cell",
    "MET",
    "SHORT",
    "UNCOUNTED",
    "PLAIN",
    "BEST",
]

#: Ours where it reaches 0.9 x the best achievable, where it falls short, where the cell does not
#: count (the best is below the summary's floor, 0.3): the markers' colours.
MET = "#2ca02c"
SHORT = "#d62728"
UNCOUNTED = "#7f7f7f"
#: Ours on a table without a best-achievable estimate (``--no-ceiling``).
PLAIN = "#1f77b4"
#: The best achievable grasp (an upper bound: collisions ignored): the bars' colour.
BEST = "#dedede"
#: From 0.9 x best to best on a counted cell: where ours must reach.
ZONE = "#a8a8a8"
#: Floating, on a table, on a table with depth noise: the resampling markers.
_SETTING_STYLE = {"floating": ("o", "#1f77b4"), "table": ("s", "#ff7f0e"), "noisy": ("^", "#9467bd")}
#: The grasp tiles' point greys, near to far.
GREYS = np.array([0.45, 0.58, 0.7, 0.82])
#: The resampling tiles' colours, sample after sample.
SAMPLE_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")
#: Spreads below this are drawn at it (a log axis) [mm].
_SPREAD_FLOOR_MM = 0.1


def _gripper_label(result: Table1Result, *, support: bool = True) -> str:
    """The gripper, its opening, the test, and (``support``) whether a table was under Table I's clouds."""
    s = result.setup
    label = f"{s.gripper} ({s.max_opening_m * 1000:.0f} mm), {s.closure}"
    if support and s.support_plane is not None:
        label += ", floating clouds" if s.support_plane.ours == "none" else ", a table under the clouds"
    return label


def plot_scores(results: dict[str, Table1Result], path: str | Path, *, dpi: int = 100) -> Path:
    """Ours against the best achievable grasp: one row of panels per gripper, one panel per σ (mm).

    Each object is a row: a grey bar up to the best achievable robust force closure (an upper
    bound, collisions ignored) with a tick at 0.9 x it, the sampler's mean over its seeds (``|``)
    and ours, green where it reaches 0.9 x best, red where it falls short (``x`` at 0: no grasp)
    and grey where the cell does not count (best below 0.3), the cells
    :func:`quickgrasp.table1.ceiling_summary` counts. A table without a best-achievable estimate
    draws ours and the sampler only.

    Returns:
        ``path``.
    """
    tables = list(results.values())
    n_sigma = max(len(t.setup.sigmas_mm) for t in tables)
    n_obj = max(len(t.objects) for t in tables)
    row_h = 0.22 * n_obj + 1.3
    head, foot = 0.45, 0.45
    fig = new_figure(4.0 * n_sigma + 1.6, row_h * len(tables) + head + foot, dpi)
    ratios = [head] + [row_h] * len(tables) + [foot]
    parts = list(np.asarray(fig.subfigures(len(tables) + 2, 1, height_ratios=ratios, squeeze=False))[:, 0])
    has_best = any(has_best_achievable(r) for t in tables for r in t.objects)
    what = "the best achievable grasp (an upper bound: collisions ignored) and " if has_best else ""
    parts[0].text(
        0.01, 0.5, f"Table I: robust force closure of ours against {what}the sampler", fontsize=10.5, va="center"
    )
    rows = parts[1:-1]
    for row, table in enumerate(tables):
        _score_row(rows[row], table, row_h)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    def dot(color: str) -> Line2D:
        return Line2D([], [], ls="", marker="o", ms=6.5, color=color, mec="white", mew=0.6)

    cross = Line2D([], [], ls="", marker="x", ms=7, mew=2, color=SHORT if has_best else UNCOUNTED)
    sampler = Line2D([], [], ls="", marker="|", ms=9, mew=1.6, color="black")
    if has_best:
        handles = [dot(MET), dot(SHORT), dot(UNCOUNTED), cross, Patch(color=BEST), Patch(color=ZONE), sampler]
        labels = [
            "ours ≥ 0.9 × best",
            "ours < 0.9 × best",
            "ours, best < 0.3 (not counted)",
            "ours: no grasp (grey: not counted)",
            "best achievable",
            "0.9 × best to best",
            "sampler (mean of seeds)",
        ]
    else:
        handles, labels = [dot(PLAIN), cross, sampler], ["ours", "ours: no grasp", "sampler (mean of seeds)"]
    parts[-1].legend(handles=handles, labels=labels, loc="center", ncol=len(handles), fontsize=8, frameon=False)
    return save_png(fig, path)


def _score_row(fig, table: Table1Result, height: float) -> None:
    """One gripper's panels on the subfigure ``fig``, ``height`` inches tall."""
    setup = table.setup
    names = [r.name for r in table.objects]
    y_of = {r.object_id: len(names) - 1 - i for i, r in enumerate(table.objects)}
    has_best = any(has_best_achievable(r) for r in table.objects)
    cells = ceiling_cells(table)
    summary = ceiling_summary(table)
    headline = setup.headline
    n_versus = versus_trials(setup)
    # Ours on its own trials (ceiling_mm) where the table has them: say how many each mark stands for.
    if has_best and ours_on_own_trials(table):
        label = f"robust force closure (ours, best: {n_versus} trials; sampler: {setup.trials})"
    elif has_best and n_versus != setup.trials:
        label = f"robust force closure (ours, sampler: {setup.trials} trials; best: {n_versus})"
    else:
        label = f"robust force closure ({setup.trials} trials)"
    head = _gripper_label(table)
    if summary.cells:
        head += f": {summary.at_target} of {summary.cells} cells at ≥ 0.9 × best"
    fig.suptitle(head, fontsize=9.5, weight="bold", x=0.01, ha="left")
    # Margins in inches: the row's title and the panels' titles above, the x labels below.
    fig.subplots_adjust(left=0.12, right=0.99, top=1 - 0.65 / height, bottom=0.6 / height, wspace=0.06)
    for col, sigma in enumerate(setup.sigmas_mm):
        ax = fig.add_subplot(1, len(setup.sigmas_mm), col + 1)
        here = [c for c in cells if c.sigma_mm == sigma]
        ax.barh([y_of[c.object_id] for c in here], [c.best for c in here], height=0.7, color=BEST, zorder=1)
        # The last tenth of a counted cell's bar, darker: where ours must reach.
        zone = [c for c in here if c.counted]
        ax.barh(
            [y_of[c.object_id] for c in zone],
            [0.1 * c.best for c in zone],
            left=[0.9 * c.best for c in zone],
            height=0.7,
            color=ZONE,
            zorder=1,
        )
        points = [(y_of[c.object_id], c.ours, c.sampler, c.counted, c.short, True) for c in here]
        for r in table.objects:  # objects without a best-achievable estimate: ours and the sampler
            if not has_best_achievable(r):
                mine, base = r.ours[headline].mm["robust_fc"], r.baseline.mm["robust_fc"]
                at = (None if mine is None else mine[col], None if base is None else base[col])
                points.append((y_of[r.object_id], *at, False, False, False))
        if has_best:
            met = sum(c.counted and not c.short for c in here)
            title = f"σ = {sigma:g} mm: {met} of {len(zone)} cells at ≥ 0.9 × best"
        else:
            title = f"σ = {sigma:g} mm"
        for y, ours, sampler, is_counted, is_short, with_best in points:
            if sampler is not None:  # over a no-grasp cross at 0
                ax.plot([sampler], [y], marker="|", ms=9, mew=1.6, color="black", zorder=5)
            if ours is None:
                ax.plot([0.0], [y], marker="x", ms=7, mew=2, color=SHORT if is_counted else UNCOUNTED, zorder=4)
                continue
            color = (SHORT if is_short else MET) if is_counted else (UNCOUNTED if with_best else PLAIN)
            ax.plot([ours], [y], marker="o", ms=6.5, color=color, mec="white", mew=0.6, zorder=4)
        ax.set_xlim(-0.03, 1.04)
        ax.set_ylim(-0.6, len(names) - 0.4)
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels(names[::-1] if col == 0 else [], fontsize=8)
        ax.tick_params(axis="x", labelsize=8)
        ax.grid(axis="x", color="0.9", lw=0.6, zorder=0)
        ax.set_axisbelow(True)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(label, fontsize=8)


def plot_stability(results: dict[str, Table1Result], path: str | Path, *, dpi: int = 100) -> Path:
    """The spread of the top grasp over the resamplings: one panel per gripper, one row per
    object, a marker per setting (floating, on a table, on a table with depth noise) at the
    largest distance between the top grasps' squeeze-line midpoints up to the object's symmetry
    (log axis; the issue's 10 mm bound dashed). A setting where some sample got no grasp is
    written as ``found/runs`` at the right edge instead.

    Returns:
        ``path``.

    Raises:
        InputError: no table holds a resampling.
    """
    tables = [t for t in results.values() if any(r.resampled is not None for r in t.objects)]
    if not tables:
        raise InputError("no table holds a resampling (run without --resamples 0)")
    n_obj = max(len(t.objects) for t in tables)
    fig = new_figure(6.4 * len(tables) + 0.4, 0.3 * n_obj + 1.7, dpi)
    height = fig.get_figheight()
    fig.subplots_adjust(left=0.09, right=0.99, top=1 - 0.75 / height, bottom=0.85 / height, wspace=0.3)
    runs = max((t.setup.resamples or 0) for t in tables)
    fig.suptitle(
        f"Top grasp over {runs} fresh surface samples: largest distance between squeeze-line midpoints, "
        f"up to the object's symmetry (dashed: the {RESAMPLE_SPREAD_M * 1000:g} mm bound)",
        fontsize=10,
        x=0.01,
        ha="left",
    )
    spreads = [
        resample_spread(e)
        for t in tables
        for r in t.objects
        if r.resampled is not None
        for e in (getattr(r.resampled, label) for label in RESAMPLE_SETTINGS)
        if e is not None
    ]
    top_mm = max([300.0] + [2.0 * x * 1000 for x in spreads if x is not None])
    for k, table in enumerate(tables):
        ax = fig.add_subplot(1, len(tables), k + 1)
        rows = table.objects
        names = [r.name for r in rows]
        offsets = dict(zip(RESAMPLE_SETTINGS, (0.25, 0.0, -0.25)))
        ax.axvspan(RESAMPLE_SPREAD_M * 1000, top_mm, color="#fdecea", zorder=0)
        ax.axvline(RESAMPLE_SPREAD_M * 1000, color="0.25", ls="--", lw=1.2, zorder=2)
        for i, r in enumerate(rows):
            y = len(rows) - 1 - i
            settings = [
                (label, e)
                for label in RESAMPLE_SETTINGS
                if r.resampled is not None and (e := getattr(r.resampled, label)) is not None
            ]
            if settings and all(e.found == 0 for _, e in settings):
                ax.text(top_mm * 0.95, y, "no grasp on any sample", color=SHORT, fontsize=7, ha="right", va="center")
                continue
            for label, e in settings:
                marker, color = _SETTING_STYLE[label]
                spread = resample_spread(e)
                if e.found < e.runs or spread is None:
                    note = f"{label}: a grasp on {e.found}/{e.runs}"
                    ax.text(top_mm * 0.95, y + offsets[label], note, color=SHORT, fontsize=6.5, ha="right", va="center")
                    continue
                x = max(spread * 1000, _SPREAD_FLOOR_MM)
                ax.plot([x], [y + offsets[label]], marker=marker, ms=6, color=color, mec="white", mew=0.5, zorder=3)
        ax.set_xscale("log")
        ax.set_xlim(_SPREAD_FLOOR_MM * 0.8, top_mm)
        ax.set_ylim(-0.6, len(rows) - 0.4)
        ax.set_yticks(range(len(rows)))
        ax.set_yticklabels(names[::-1], fontsize=8)
        ax.tick_params(axis="x", labelsize=8)
        ax.grid(axis="x", which="major", color="0.88", lw=0.6, zorder=0)
        ax.set_xlabel("spread of the top grasp [mm] (below 0.1 drawn at 0.1)", fontsize=8)
        counts = []
        for label in RESAMPLE_SETTINGS:
            entries, _, within = resample_within(rows, label)
            if entries:
                counts.append(f"{label} {within}/{entries}")
        bound = f"{RESAMPLE_SPREAD_M * 1000:g} mm"
        ax.set_title(f"{_gripper_label(table, support=False)}\nwithin {bound}: " + ", ".join(counts), fontsize=9)
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], ls="", marker=marker, ms=6, color=color, mec="white", mew=0.5)
        for marker, color in _SETTING_STYLE.values()
    ]
    fig.legend(
        handles=handles,
        labels=["floating", "on a table", "on a table, 1 mm depth noise"],
        loc="lower center",
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    return save_png(fig, path)


def plot_grasps(table: Table1Result, clouds: dict[str, np.ndarray], path: str | Path, *, dpi: int = 100) -> Path:
    """Where the grasps are: one tile per object of ``table`` with a cloud in ``clouds`` (object id
    -> (N, 3) surface points [m]), seen along its least principal axis turned across our squeeze
    line (nearer points darker). Ours as filled dots in the finger colours, its squeeze line solid;
    the best achievable grasp as hollow circles on a dashed line, of the counted cell (best >= 0.3)
    where ours is lowest against it: a short cell first (its tile's title in red); the title names
    both scores at that σ. Objects without a counted cell show ours alone.

    Returns:
        ``path``.

    Raises:
        InputError: no object of ``table`` has a cloud in ``clouds``.
    """
    headline = table.setup.headline
    cells: dict[str, list[CeilingCell]] = {}
    for c in ceiling_cells(table):
        if c.counted:
            cells.setdefault(c.object_id, []).append(c)
    k = next((len(e.contacts) for r in table.objects if (e := r.ours[headline]).contacts is not None), 2)
    fingers = "A red, B blue, C green" if k == 3 else "finger 1 red, finger 2 blue"
    best_part = (
        "\nand the best achievable grasp (hollow, dashed) at the σ where ours is lowest against it (red: short of "
        "0.9 × best)"
        if cells
        else ""
    )
    title = f"{_gripper_label(table)}: ours (filled: {fingers}){best_part}"

    def tile(ax, r: ObjectRow, pts: np.ndarray) -> str:
        entry = r.ours[headline]
        ours = None if entry.contacts is None else np.asarray(entry.contacts)
        mine = entry.mm["robust_fc"]
        here = cells.get(r.object_id, [])
        pick = worst_cell(here)
        best = None
        if pick is not None and r.best_achievable is not None:
            detail = r.best_achievable.detail
            at = table.setup.sigmas_mm.index(pick.sigma_mm)
            best = np.asarray(detail[at].contacts) if at < len(detail) else None
        screen = _cloud_tile(ax, pts, ours, best)
        if best is not None:
            _draw_grasp(ax, screen(best), FINGER_COLORS, hollow=True)
        if ours is not None:
            _draw_grasp(ax, screen(ours), FINGER_COLORS, hollow=False)
        if pick is not None:
            o = "no grasp" if pick.ours is None else f"{pick.ours:.2f}"
            if pick.short:
                ax.title.set_color(SHORT)
            return f"σ = {pick.sigma_mm:g} mm: ours {o}, best {pick.best:.2f}"
        if mine is None:
            return "no grasp"
        return "σ = " + ", ".join(f"{s:g}: {v:.2f}" for s, v in zip(table.setup.sigmas_mm, mine))

    return _tiles(table, clouds, title, tile, path, dpi)


def worst_cell(cells: list[CeilingCell]) -> CeilingCell | None:
    """Of one object's counted cells, the one a grasp tile shows: a short cell before any other,
    then the lowest ratio of ours (no grasp: 0) to the best, capped at 1; the first σ on a tie."""
    return min(
        (c for c in cells if c.counted), key=lambda c: (not c.short, min((c.ours or 0.0) / c.best, 1.0)), default=None
    )


def plot_resampled(
    table: Table1Result, clouds: dict[str, np.ndarray], path: str | Path, *, setting: str = "table", dpi: int = 100
) -> Path:
    """What the resampling spread is: one tile per object of ``table`` with a cloud in ``clouds`` and
    kept top grasps, each resample's top grasp in ``setting`` ("floating", "table" or "noisy") in its
    own colour (squeeze line, contacts and a ``+`` at the squeeze-line midpoint the spread is measured
    between); the tile names the spread, plain and up to the object's symmetry.

    Raises:
        InputError: ``setting`` unknown, or no object has both a cloud and kept top grasps.
    """
    if setting not in RESAMPLE_SETTINGS:
        raise InputError(f"unknown resampling setting {setting!r}; use one of {', '.join(RESAMPLE_SETTINGS)}")

    def entry(r: ObjectRow) -> ResampleCount | None:
        e = None if r.resampled is None else getattr(r.resampled, setting)
        return e if e is not None and e.tops is not None else None

    kept = {oid: pts for oid, pts in clouds.items() if any(r.object_id == oid and entry(r) for r in table.objects)}
    if not kept:
        raise InputError(f"no object of the table has a cloud and the top grasps of its {setting} resamples")
    where = {"floating": "floating", "table": "on a table", "noisy": "on a table with 1 mm of depth noise"}[setting]
    title = (
        f"{_gripper_label(table, support=False)}: the top grasp of each fresh surface sample {where},\n"
        "one colour a sample (+: the squeeze-line midpoint the spread is measured between)"
    )

    def tile(ax, r: ObjectRow, pts: np.ndarray) -> str:
        e = entry(r)
        assert e is not None and e.tops is not None
        tops = [None if t is None else np.asarray(t) for t in e.tops]
        first = next((t for t in tops if t is not None), None)
        screen = _cloud_tile(ax, pts, first)
        for i, t in enumerate(tops):
            if t is None:
                continue
            c = screen(t)
            color = SAMPLE_COLORS[i % len(SAMPLE_COLORS)]
            _draw_grasp(ax, c, (color,), hollow=False, line_color=color)
            mid = squeeze_midpoint(c)
            ax.plot([mid[0]], [mid[1]], marker="+", ms=10, mew=2.0, color=color, zorder=6)
        spread = resample_spread(e)
        if e.found < e.runs or spread is None:
            return f"a grasp on {e.found}/{e.runs} samples"
        plain = f"{e.spread_m * 1000:.1f}" if e.spread_m is not None else "?"
        symmetric = "" if e.symmetric_spread_m is None else f" ({e.symmetric_spread_m * 1000:.1f} up to symmetry)"
        return f"spread {plain} mm{symmetric}"

    rows = dataclasses.replace(table, objects=tuple(r for r in table.objects if entry(r) is not None))
    return _tiles(rows, kept, title, tile, path, dpi)


def _tiles(
    table: Table1Result,
    clouds: dict[str, np.ndarray],
    title: str,
    tile: Callable[[Any, ObjectRow, np.ndarray], str],
    path: str | Path,
    dpi: int,
) -> Path:
    """A grid of tiles, four a row, one per object of ``table`` with a cloud: ``tile(ax, row, points)``
    draws one and returns the line under the object's name."""
    rows = [r for r in table.objects if r.object_id in clouds]
    if not rows:
        raise InputError("no object of the table has a cloud to draw on")
    cols = min(4, len(rows))
    n_rows = -(-len(rows) // cols)
    fig = new_figure(3.3 * cols, 3.3 * n_rows + 0.9, dpi)
    height = fig.get_figheight()
    fig.subplots_adjust(left=0.01, right=0.99, top=1 - 1.15 / height, bottom=0.2 / height, wspace=0.04, hspace=0.3)
    fig.suptitle(title, fontsize=9.5, x=0.01, y=1 - 0.1 / height, ha="left", va="top")
    for k, r in enumerate(rows):
        ax = fig.add_subplot(n_rows, cols, k + 1)
        label = tile(ax, r, np.asarray(clouds[r.object_id], dtype=float))
        ax.set_title(f"{r.name}\n{label}", fontsize=8.5, color=ax.title.get_color())
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_color("0.85")
    return save_png(fig, path)


def _cloud_tile(
    ax, pts: np.ndarray, contacts: np.ndarray | None, other: np.ndarray | None = None
) -> Callable[[np.ndarray], np.ndarray]:
    """Draw ``pts`` (N, 3) [m] seen as :func:`_view` turns it for ``contacts`` (and ``other``);
    returns the map from points [m] to the tile's (right, up, toward the reader) [mm]."""
    centre = pts.mean(axis=0)
    basis = _view(pts - centre, contacts, other)

    def screen(p: np.ndarray) -> np.ndarray:
        return (np.asarray(p, dtype=float) - centre) @ basis * 1000.0

    uv = screen(pts)
    order = np.argsort(uv[:, 2])  # far first: near points drawn over them
    # Four grey levels by depth (near dark), dots without antialiasing: a small PNG that reads the same.
    depth = uv[:, 2] - uv[:, 2].min()
    level = np.minimum((4.0 * (1.0 - depth / max(float(depth.max()), 1e-12))).astype(int), 3)
    grey = np.repeat(GREYS[level][:, None], 3, axis=1)
    ax.scatter(uv[order, 0], uv[order, 1], s=1.5, c=grey[order], linewidths=0, antialiased=False, zorder=1)
    return screen


def _view(rel: np.ndarray, contacts: np.ndarray | None, other: np.ndarray | None = None) -> np.ndarray:
    """(3, 3) columns screen right, screen up, toward the reader: looking along the object's least
    principal axis, tilted to lie across the squeeze line of ``contacts`` (k, 3) so that the line is
    drawn at its full length (a squeeze along the least axis is seen from the side); where that view
    would draw the squeeze line of ``other`` at less than half its length, looking across both
    lines instead (both at their full length)."""
    _, vecs = np.linalg.eigh(np.cov(rel.T))
    largest, middle, least = vecs[:, 2], vecs[:, 1], vecs[:, 0]
    d = least
    lines = [_squeeze(c) for c in (contacts, other) if c is not None]
    if lines:
        x = lines[0]
        for axis in (least, middle):
            d = axis - (axis @ x) * x
            if np.linalg.norm(d) > 0.5:  # the squeeze line is within 60 degrees of the screen
                break
        d /= np.linalg.norm(d)
        if len(lines) == 2 and abs(lines[1] @ d) > np.sqrt(0.75):  # the other seen at < half its length
            both = np.cross(x, lines[1])
            if np.linalg.norm(both) > 1e-6:
                d = both / np.linalg.norm(both)
                d = d if d @ least >= 0 else -d
    right = largest - (largest @ d) * d
    if np.linalg.norm(right) < 1e-6:
        right = middle - (middle @ d) * d
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(d, right), d], axis=1)


def _squeeze(contacts: np.ndarray) -> np.ndarray:
    """The unit squeeze direction of (k, 3) contacts: finger 1 / A toward the others' centre."""
    x = contacts[1:].mean(axis=0) - contacts[0]
    return x / max(float(np.linalg.norm(x)), 1e-12)


def _draw_grasp(ax, contacts: np.ndarray, colors: tuple[str, ...], *, hollow: bool, line_color: str = "black") -> None:
    """Contacts (k, 3) in screen millimetres: the squeeze line from finger 1 / A to the others'
    centre, and a dot per finger (hollow: the best achievable grasp)."""
    a, rest = contacts[0], contacts[1:].mean(axis=0)
    style = "--" if hollow else "-"
    ax.plot([a[0], rest[0]], [a[1], rest[1]], color=line_color, lw=1.0, ls=style, zorder=3)
    if len(contacts) == 3:  # B and C side by side
        ax.plot(contacts[1:, 0], contacts[1:, 1], color=line_color, lw=1.0, ls=style, zorder=3)
    for i, c in enumerate(contacts):
        color = colors[i % len(colors)]
        if hollow:
            ax.plot([c[0]], [c[1]], marker="o", ms=9, mfc="none", mec=color, mew=1.8, zorder=4)
        else:
            ax.plot([c[0]], [c[1]], marker="o", ms=6.5, color=color, mec="black", mew=0.6, zorder=5)
