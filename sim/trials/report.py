"""A batch's report: ``report.md``, ``report.html`` (its figures embedded as PNGs), ``trials.csv`` and figures.

Read from a results folder (``sim.trials.store``): lift success per object and planner with Wilson
95 % intervals (bar chart), closing displacement and slip per planner (box plots with the points),
plan time and trial wall time, failure reasons per planner, a per-object table, the worst trials
with their seeds and the command that re-runs one with a video and its grasp picture
(``sim.trials.grasp_figure``), the pictures the batch drew of each planner's worst failures (linked from
``pictures/``, not embedded), and the commit, batch and seed that produced it all. Figures are
matplotlib (Agg) PNGs at 200 dpi, sized for a paper column pair.
"""

from __future__ import annotations

import base64
import csv
import dataclasses
import html
import io
import json
import math
import os
import re
import statistics
import urllib.parse
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.errors import ScenarioError, SimError
from sim.trials.result import FailureReason, TrialResult
from sim.trials.runner import RUNNER_FAILURES
from sim.trials.store import ResultStore

__all__ = ["wilson_interval", "Group", "group_results", "write_report", "REPORT_FILES", "FIGURES"]

REPORT_FILES: tuple[str, ...] = ("report.md", "report.html", "trials.csv")
FIGURES: tuple[str, ...] = ("lift_success.png", "displacement_slip.png", "timing.png", "failures.png")
FIGURE_DIR = "figures"
_Z95 = 1.959963984540054  # two-sided 95 % normal quantile
_WORST = 10


def wilson_interval(successes: int, n: int, z: float = _Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion; (0, 1) for n = 0.

    Unlike the normal approximation it stays inside [0, 1] and is informative at 0/n and n/n.
    """
    if n == 0:
        return (0.0, 1.0)
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, {n}], got {successes}")
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _label(r: TrialResult) -> str:
    batch = r.extra.get("batch", {})
    label = batch.get("object", r.object)
    grid = batch.get("grid") or {}
    if grid:
        label += " [" + ", ".join(f"{k}={v}" for k, v in grid.items()) + "]"
    return label


@dataclass(frozen=True)
class Group:
    """The trials of one (object label, planner) cell and their statistics."""

    label: str
    planner: str
    results: tuple[TrialResult, ...]

    @property
    def n(self) -> int:
        return len(self.results)

    @property
    def lifted(self) -> int:
        return sum(r.lifted for r in self.results)

    @property
    def held(self) -> int:
        """Lifted and within the slip threshold (``TrialResult.ok``)."""
        return sum(r.ok for r in self.results)

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.lifted, self.n)

    def values(self, name: str) -> list[float]:
        return [getattr(r, name) for r in self.results if getattr(r, name) is not None]

    def median(self, name: str) -> float | None:
        v = self.values(name)
        return statistics.median(v) if v else None

    @property
    def failures(self) -> Counter:
        return Counter(r.failure.value for r in self.results if r.failure is not None)


def group_results(results: Sequence[TrialResult]) -> list[Group]:
    """Groups by (object label, planner), objects in first-seen order, planners sorted."""
    cells: dict[tuple[str, str], list[TrialResult]] = defaultdict(list)
    order: list[str] = []
    for r in results:
        label = _label(r)
        if label not in order:
            order.append(label)
        cells[(label, r.planner)].append(r)
    planners = sorted({p for _, p in cells})
    return [
        Group(label, p, tuple(sorted(cells[(label, p)], key=lambda r: r.trial)))
        for label in order
        for p in planners
        if (label, p) in cells
    ]


def _by_planner(results: Sequence[TrialResult]) -> dict[str, list[TrialResult]]:
    out: dict[str, list[TrialResult]] = defaultdict(list)
    for r in results:
        out[r.planner].append(r)
    return dict(sorted(out.items()))


def _wall_s(r: TrialResult) -> float | None:
    if r.total_s is not None:
        return r.total_s
    return r.extra.get("batch", {}).get("wall_s")


# -- figures ----------------------------------------------------------------------------------------


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "font.size": 9,
            "axes.titlesize": 10,
            "axes.labelsize": 9,
            "legend.fontsize": 8,
            "figure.dpi": 100,
            "savefig.dpi": 200,
            "axes.grid": True,
            "grid.alpha": 0.3,
            "axes.spines.top": False,
            "axes.spines.right": False,
        }
    )
    return plt


_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight", metadata={"Software": None})
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def _fig_lift(groups: list[Group], planners: list[str]) -> bytes:
    plt = _plt()
    labels = list(dict.fromkeys(g.label for g in groups))
    cell = {(g.label, g.planner): g for g in groups}
    width = 0.8 / max(1, len(planners))
    fig, ax = plt.subplots(figsize=(max(4.0, 0.55 * len(labels) * max(1, len(planners)) + 1.5), 3.2))
    for j, planner in enumerate(planners):
        xs, ys, lo, hi = [], [], [], []
        for i, label in enumerate(labels):
            g = cell.get((label, planner))
            if g is None or g.n == 0:
                continue
            p = g.lifted / g.n
            a, b = g.interval
            xs.append(i + (j - (len(planners) - 1) / 2) * width)
            ys.append(p)
            lo.append(max(0.0, p - a))
            hi.append(max(0.0, b - p))
        ax.bar(
            xs,
            ys,
            width * 0.95,
            yerr=[lo, hi],
            capsize=2,
            label=planner,
            color=_COLOURS[j % len(_COLOURS)],
            error_kw={"elinewidth": 0.8},
        )
    # Slanted where level labels would run into each other: many objects, or grid points' long labels.
    slant = len(labels) > 4 or max(map(len, labels), default=0) > 10
    ax.set_xticks(range(len(labels)), labels, rotation=40 if slant else 0, ha="right" if slant else "center")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("lift success (Wilson 95 %)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    ax.set_title("Lift success per object and planner")
    return _png(fig)


def _boxes(ax, data: list[list[float]], names: list[str], ylabel: str, title: str) -> None:
    import numpy as np

    shown = [d if d else [math.nan] for d in data]
    ax.boxplot(shown, tick_labels=names, showfliers=False, widths=0.5)
    rng = np.random.default_rng(0)  # fixed jitter: the figure is byte-stable
    for i, d in enumerate(data):
        if d:
            ax.scatter(
                i + 1 + rng.uniform(-0.12, 0.12, len(d)),
                d,
                s=6,
                alpha=0.5,
                color=_COLOURS[i % len(_COLOURS)],
                linewidths=0,
            )
        ax.annotate(
            f"n={len(d)}",
            (i + 1, 0),
            xycoords=("data", "axes fraction"),
            xytext=(0, 2),
            textcoords="offset points",
            ha="center",
            fontsize=7,
        )
    ax.set_ylabel(ylabel)
    ax.set_title(title)


def _fig_pairs(per: dict[str, list[TrialResult]], specs: list[tuple[Any, str, str]]) -> bytes:
    plt = _plt()
    fig, axes = plt.subplots(1, len(specs), figsize=(3.2 * len(specs), 3.0))
    names = list(per)
    for ax, (get, ylabel, title) in zip(axes, specs):
        data = [[v for v in map(get, rs) if v is not None] for rs in per.values()]
        _boxes(ax, data, names, ylabel, title)
    fig.tight_layout()
    return _png(fig)


# One fixed colour per outcome, the same in every report.
_OUTCOME_COLOURS = {
    "lifted": "#2ca02c",
    "no_grasp": "#7f7f7f",
    "ik_unreachable": "#bcbd22",
    "collision": "#8c564b",
    "missed": "#ff7f0e",
    "dropped": "#d62728",
    "slipped": "#e377c2",
    "sim_unstable": "#9467bd",
    "error": "#000000",
    "timeout": "#17becf",
    "crashed": "#1f1f5f",
}


def _fig_failures(per: dict[str, list[TrialResult]]) -> bytes:
    plt = _plt()
    reasons = ["lifted"] + [f.value for f in FailureReason]
    counts = {p: Counter("lifted" if r.failure is None else r.failure.value for r in rs) for p, rs in per.items()}
    reasons = [x for x in reasons if any(c[x] for c in counts.values())]
    fig, ax = plt.subplots(figsize=(4.5, 0.5 + 0.45 * max(2, len(per))))
    left = [0] * len(per)
    for reason in reasons:
        vals = [counts[p][reason] for p in per]
        ax.barh(list(per), vals, left=left, label=reason, color=_OUTCOME_COLOURS[reason])
        left = [a + b for a, b in zip(left, vals)]
    ax.set_xlabel("trials")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.35), ncols=min(4, len(reasons)), frameon=False)
    ax.set_title("Outcome per planner")
    return _png(fig)


# -- tables -----------------------------------------------------------------------------------------


def _f(value: float | None, fmt: str = ".1f") -> str:
    return "–" if value is None else format(value, fmt)


def _rate(k: int, n: int) -> str:
    if n == 0:
        return "–"
    a, b = wilson_interval(k, n)
    return f"{k}/{n} = {100 * k / n:.0f} % [{100 * a:.0f}, {100 * b:.0f}]"


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _planner_rows(per: dict[str, list[TrialResult]]) -> list[list[str]]:
    rows = []
    for planner, rs in per.items():
        g = Group("", planner, tuple(rs))
        rows.append(
            [
                planner,
                str(g.n),
                _rate(g.lifted, g.n),
                _rate(g.held, g.n),
                _f(g.median("closing_displacement_mm"), ".2f"),
                _f(g.median("slip_total_mm"), ".2f"),
                _f(g.median("plan_ms"), ".0f"),
                _f(_median([w for w in map(_wall_s, rs) if w is not None]), ".2f"),
            ]
        )
    return rows


_PLANNER_HEAD = [
    "planner",
    "trials",
    "lifted [Wilson 95 %]",
    "held, slip within threshold",
    "median closing displacement [mm]",
    "median slip [mm]",
    "median plan [ms]",
    "median trial wall [s]",
]
_OBJECT_HEAD = [
    "object",
    "planner",
    "lifted [Wilson 95 %]",
    "median closing disp. [mm]",
    "median slip [mm]",
    "failures",
]


def _object_rows(groups: list[Group]) -> list[list[str]]:
    return [
        [
            g.label,
            g.planner,
            _rate(g.lifted, g.n),
            _f(g.median("closing_displacement_mm"), ".2f"),
            _f(g.median("slip_total_mm"), ".2f"),
            ", ".join(f"{k} {v}" for k, v in g.failures.most_common()) or "–",
        ]
        for g in groups
    ]


def _failure_rows(per: dict[str, list[TrialResult]]) -> tuple[list[str], list[list[str]]]:
    counts = {p: Counter(r.failure.value for r in rs if r.failure is not None) for p, rs in per.items()}
    reasons = [f.value for f in FailureReason if any(c[f.value] for c in counts.values())]
    return ["reason", *per], [[reason, *(str(counts[p][reason]) for p in per)] for reason in reasons]


def _badness(r: TrialResult) -> tuple:
    """Sort key, worst first: no physics (error, timeout, crash), failed, then by displacement + slip."""
    tier = 0 if r.failure in RUNNER_FAILURES else (1 if not r.lifted else (2 if r.failure else 3))
    motion = (r.closing_displacement_mm or 0.0) + (r.slip_total_mm or 0.0)
    return (tier, -motion, r.planner, r.object, r.trial)


def _rerun(r: TrialResult, files: dict[str, Path], root: Path) -> str:
    scenario = files.get(r.scenario_digest) or Path(f"<scenario {r.scenario}>")
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{r.scenario}_{r.planner}_trial{r.trial}")
    return (
        f"quickgrasp-sim run {scenario} --out {root / 'rerun' / name} --planner {r.planner} "
        f"--first {r.trial} --trials 1 --video"
    )


def _scenario_files(meta: dict[str, Any] | None, root: Path) -> dict[str, Path]:
    """The scenario file of each scenario digest: a batch folder's resolved scenarios (batch.json),
    and the file a ``quickgrasp-sim run`` folder's summary.json names."""
    files = {d: root / e["file"] for d, e in (meta or {}).get("scenarios", {}).items() if "file" in e}
    try:
        summary = json.loads((root / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        summary = None
    if isinstance(summary, dict) and summary.get("scenario_digest") and summary.get("scenario_file"):
        files.setdefault(str(summary["scenario_digest"]), Path(str(summary["scenario_file"])))
    return files


def _worst_rows(results: Sequence[TrialResult], meta: dict[str, Any] | None, root: Path) -> list[list[str]]:
    worst = sorted(results, key=_badness)[:_WORST]
    files = _scenario_files(meta, root)
    return [
        [
            _label(r),
            r.planner,
            str(r.trial),
            str(r.seed),
            r.failure.value if r.failure else "ok",
            _f(r.closing_displacement_mm, ".2f"),
            _f(r.slip_total_mm, ".2f"),
            r.detail[:80],
            f"`{_rerun(r, files, root)}`",
        ]
        for r in worst
    ]


_DRAWN_HEADING = "The worst trials as the planner saw them"
_DRAWN_PER_PLANNER = 5
_DRAWN_TEXT = (
    f"Each planner's {_DRAWN_PER_PLANNER} worst trials that did not lift and hold (one per object and failure), "
    "as the batch drew them (pictures/, "
    "sim.trials.grasp_figure): two sections through the pads and the object from above, the planner's cloud by "
    "confidence (blue observed, green bounded by the silhouette, orange guessed) over the true surface it did not "
    "see (grey), the planned pads (red) and where they stopped (dashed). A planned contact far off the true "
    "surface is a perception error; one on it, a grasp that physics let go."
)


def _drawn(results: Sequence[TrialResult], root: Path, out: Path) -> list[tuple[TrialResult, str]]:
    """Each planner's ``_DRAWN_PER_PLANNER`` worst trials whose grasp picture the batch drew, one per object and
    failure (ten no-grasp pictures of one too-wide can say no more than one), planners in order of appearance,
    worst first; each with the picture's path relative to ``out`` (the report links it; a batch's hundreds of
    pictures would not embed)."""
    drawn: list[tuple[TrialResult, str]] = []
    for planner in dict.fromkeys(r.planner for r in results):
        seen: set[tuple[str, str]] = set()
        for r in sorted(results, key=_badness):
            name = r.extra.get("picture")
            kind = (_label(r), r.failure.value if r.failure else "")
            if r.planner != planner or kind in seen or not (isinstance(name, str) and (root / name).is_file()):
                continue
            seen.add(kind)
            drawn.append((r, urllib.parse.quote(Path(os.path.relpath(root / name, out)).as_posix())))
            if len(seen) == _DRAWN_PER_PLANNER:
                break
    return drawn


def _drawn_caption(r: TrialResult) -> str:
    outcome = r.failure.value if r.failure else ("lifted" if r.lifted else "not lifted")
    return f"{_label(r)}, {r.planner}, trial {r.trial}: {outcome}: {r.detail}"


_WORST_HEAD = [
    "object",
    "planner",
    "trial",
    "seed",
    "outcome",
    "closing disp. [mm]",
    "slip [mm]",
    "detail",
    "re-run with a video and a grasp picture",
]


def _md_table(head: list[str], rows: list[list[str]]) -> str:
    def cell(x: str) -> str:
        return x.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cell(x) for x in row) + " |" for row in rows]
    return "\n".join(lines)


def _html_table(head: list[str], rows: list[list[str]]) -> str:
    def cell(x: str) -> str:
        if x.startswith("`") and x.endswith("`"):
            return f"<code>{html.escape(x[1:-1])}</code>"
        return html.escape(x)

    out = ["<table><thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr></thead><tbody>"]
    out += ["<tr>" + "".join(f"<td>{cell(x)}</td>" for x in row) + "</tr>" for row in rows]
    return "\n".join(out) + "</tbody></table>"


# -- csv --------------------------------------------------------------------------------------------

_CSV_SKIP = ("phases", "extra")


def _write_csv(path: Path, results: Sequence[TrialResult]) -> None:
    names = [f.name for f in dataclasses.fields(TrialResult) if f.name not in _CSV_SKIP]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["label", *names, "batch_unit", "batch_wall_s", "grid"])
        for r in results:
            d = r.to_dict()
            batch = r.extra.get("batch", {})
            w.writerow(
                [
                    _label(r),
                    *("" if d[n] is None else d[n] for n in names),
                    batch.get("unit", ""),
                    batch.get("wall_s", ""),
                    json.dumps(batch.get("grid", {}), sort_keys=True),
                ]
            )


# -- the report -------------------------------------------------------------------------------------


def write_report(root: str | Path, *, out: str | Path | None = None) -> dict[str, Path]:
    """Write ``report.md``, ``report.html``, ``trials.csv`` and ``figures/*.png`` for results folder ``root``.

    Args:
        root: a batch's ``--out`` folder (``trials.jsonl``, ``batch.json``).
        out: where to write (default ``root``).

    Returns:
        name -> path of every file written.

    Raises:
        SimError: the folder has no results.
    """
    root = Path(root)
    out = Path(out) if out is not None else root
    if not (root / "trials.jsonl").is_file():
        raise SimError(f"{root} has no trials.jsonl; run `quickgrasp-sim batch SCENARIO --out {root}` first")
    store = ResultStore(root, read_only=True)  # a report never changes the results (a batch may be writing)
    results = store.results
    if not results:
        raise ScenarioError(f"{root}/trials.jsonl holds no finished trial yet; run or resume its batch first")
    meta = store.meta
    out.mkdir(parents=True, exist_ok=True)
    (out / FIGURE_DIR).mkdir(exist_ok=True)

    groups = group_results(results)
    per = _by_planner(results)
    planners = list(per)
    figures = {
        "lift_success.png": _fig_lift(groups, planners),
        "displacement_slip.png": _fig_pairs(
            per,
            [
                (lambda r: r.closing_displacement_mm, "mm", "Closing displacement"),
                (lambda r: r.slip_total_mm, "mm", "Slip (closed to end)"),
            ],
        ),
        "timing.png": _fig_pairs(per, [(lambda r: r.plan_ms, "ms", "Plan time"), (_wall_s, "s", "Trial wall time")]),
        "failures.png": _fig_failures(per),
    }
    paths: dict[str, Path] = {}
    for name, data in figures.items():
        path = out / FIGURE_DIR / name
        path.write_bytes(data)
        paths[name] = path

    b = (meta or {}).get("batch", {})
    prov = (meta or {}).get("provenance", {})
    total = b.get("n_trials")
    commit = prov.get("git_commit") or "unknown"
    if prov.get("git_dirty"):
        commit += " (with local changes)"
    about = [
        ("batch", f"{b.get('name', '?')}" + (f" ({b['description']})" if b.get("description") else "")),
        (
            "trials",
            f"{len(results)} finished"
            + (f" of {total}" if total else "")
            + ("" if not total or len(results) >= total else " (incomplete: rerun the batch command to resume)"),
        ),
        ("root seed", str(b.get("seed", "?"))),
        ("planners", ", ".join(b.get("planners", planners))),
        ("poses per object", str(b.get("poses", "?"))),
        ("grid", json.dumps(b.get("grid", {})) if b.get("grid") else "none"),
        ("batch digest", str(b.get("digest", "?"))),
        ("commit", commit),
        ("quickgrasp", str(prov.get("quickgrasp_version", "?"))),
        ("packages", ", ".join(f"{k} {v}" for k, v in prov.get("packages", {}).items()) or "?"),
        ("host", f"{prov.get('host', '?')}, {prov.get('cpus', '?')} CPUs, Python {prov.get('python', '?')}"),
        ("command", " ".join((meta or {}).get("command", [])) or "?"),
        ("started", str((meta or {}).get("created", "?"))),
    ]
    fail_head, fail_rows = _failure_rows(per)
    sections = [
        ("Summary per planner", _PLANNER_HEAD, _planner_rows(per)),
        ("Per object", _OBJECT_HEAD, _object_rows(groups)),
        ("Failure reasons", fail_head, fail_rows),
        (f"Worst {_WORST} trials", _WORST_HEAD, _worst_rows(results, meta, root)),
    ]
    captions = {
        "lift_success.png": "Lift success per object and planner; bars are the fraction of trials lifted "
        "(object ≥ the lift threshold above its start and between both pads at the end), "
        "whiskers the Wilson 95 % interval.",
        "displacement_slip.png": "Closing displacement (object translation from first pad contact to closed) and "
        "slip (object motion in the TCP frame from closed to the end) per planner; boxes are "
        "quartiles, points individual trials.",
        "timing.png": "Plan time and wall time per trial.",
        "failures.png": "Outcome of every trial per planner.",
    }
    title = f"Batch report: {b.get('name', root.name)}"

    md = [f"# {title}", ""]
    md += [f"- **{k}**: {v}" for k, v in about] + [""]
    md += [
        "Lift success is the fraction of trials whose object was lifted and still between both pads at the end; "
        "intervals are Wilson 95 %. Error, timeout and crashed trials (the testbed, not the planner, failed) "
        "are counted as not lifted.",
        "",
    ]
    for heading, head, rows in sections[:1]:
        md += [f"## {heading}", "", _md_table(head, rows), ""]
    for name in FIGURES:
        md += [f"![{name}]({FIGURE_DIR}/{name})", "", f"*{captions[name]}*", ""]
    for heading, head, rows in sections[1:]:
        md += [f"## {heading}", "", _md_table(head, rows) if rows else "none", ""]
    drawn = _drawn(results, root, out)
    if drawn:
        md += [f"## {_DRAWN_HEADING}", "", _DRAWN_TEXT, ""]
        for r, rel in drawn:
            md += [f"**{_drawn_caption(r)}**", "", f"![{_label(r)} {r.planner} trial {r.trial}]({rel})", ""]
    paths["report.md"] = out / "report.md"
    paths["report.md"].write_text("\n".join(md), encoding="utf-8")

    css = (
        "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;margin:1em 0;font-size:0.9em}th,td{border:1px solid #ccc;padding:3px 6px;"
        "text-align:left;vertical-align:top}th{background:#f3f3f3}img{max-width:100%}code{font-size:0.85em}"
        "figure{margin:1.5em 0}figcaption{font-size:0.9em;color:#555}"
    )
    body = [f"<h1>{html.escape(title)}</h1>", "<ul>"]
    body += [f"<li><b>{html.escape(k)}</b>: {html.escape(v)}</li>" for k, v in about] + ["</ul>"]
    for heading, head, rows in sections[:1]:
        body += [f"<h2>{html.escape(heading)}</h2>", _html_table(head, rows)]
    for name in FIGURES:
        b64 = base64.b64encode(figures[name]).decode("ascii")
        body += [
            f'<figure><img alt="{name}" src="data:image/png;base64,{b64}">'
            f"<figcaption>{html.escape(captions[name])}</figcaption></figure>"
        ]
    for heading, head, rows in sections[1:]:
        body += [f"<h2>{html.escape(heading)}</h2>", _html_table(head, rows) if rows else "<p>none</p>"]
    if drawn:
        body += [f"<h2>{html.escape(_DRAWN_HEADING)}</h2>", f"<p>{html.escape(_DRAWN_TEXT)}</p>"]
        body += [
            f'<figure><img alt="{html.escape(_label(r))}" loading="lazy" src="{html.escape(rel)}">'
            f"<figcaption>{html.escape(_drawn_caption(r))}</figcaption></figure>"
            for r, rel in drawn
        ]
    page = (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{css}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )
    paths["report.html"] = out / "report.html"
    paths["report.html"].write_text(page, encoding="utf-8")

    paths["trials.csv"] = out / "trials.csv"
    _write_csv(paths["trials.csv"], results)
    return paths
