#!/usr/bin/env python
"""How near the completed clouds of a batch lie to the true surface: per object of a batch file, its poses
rendered and completed as the batch's trials do (its completion, one D455 view), each cloud against the
object's mesh in its simulated pose.

Per object (medians over its poses): the reconstructed points' median and 90th-percentile distance to the true
surface, and the share of the true surface (its underside on the table left out) within 5 mm of a cloud point.
Writes ``accuracy.md``, ``accuracy.json`` and ``accuracy.png`` into ``--out``. No planning, no physics.

    python scripts/completion_accuracy.py scenarios/ycb_camera_batch.toml --out docs/completion_accuracy
"""

from __future__ import annotations

import json
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_OK
from quickgrasp.usage import OneLineParser

ROOT = Path(__file__).resolve().parents[1]
#: Points sampled on the true surface per pose.
SURFACE_POINTS = 40000


@dataclass(frozen=True)
class Args:
    """Command-line arguments."""

    batch: Path
    out: Path
    poses: int | None
    progress: bool


def _parse(argv: list[str] | None) -> Args:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("batch", type=Path, help="a batch file (e.g. scenarios/ycb_camera_batch.toml)")
    parser.add_argument("--out", type=Path, default=Path("out/completion_accuracy"), help="output folder")
    parser.add_argument("--poses", type=int, default=None, help="the first N poses of each object (default: all)")
    parser.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    ns = parser.parse_args(argv)
    if ns.poses is not None and ns.poses < 1:
        parser.error("--poses must be >= 1")
    return Args(ns.batch, ns.out, ns.poses, ns.progress)


def _mm(value: float | None) -> float | None:
    return None if value is None else round(1000 * value, 2)


def _plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["object"] for r in rows]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 0.32 * len(rows) + 1.6), sharey=True)
    y = range(len(rows))
    ax1.barh(y, [r["reconstructed_p90_mm"] or 0.0 for r in rows], color="tab:orange", label="90th percentile")
    ax1.barh(y, [r["reconstructed_median_mm"] or 0.0 for r in rows], color="tab:blue", label="median")
    ax1.set_xlabel("reconstructed points' distance to the true surface [mm]")
    ax1.set_yticks(list(y), names)
    ax1.invert_yaxis()
    ax1.legend(loc="lower right")
    ax2.barh(y, [100 * r["coverage"] for r in rows], color="tab:green")
    ax2.set_xlabel("true surface within 5 mm of a cloud point [%]")
    ax2.set_xlim(0, 100)
    for ax in (ax1, ax2):
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    import numpy as np

    import sim  # noqa: F401  (headless OpenGL before mujoco)
    from quickgrasp.fileio import atomic_write_text, check_output_path
    from sim.perception.completion import completion_error, oracle_cloud
    from sim.trials.batch import expand, load_batch
    from sim.trials.snapshot import take_snapshot

    try:
        check_output_path(args.out, folder=True, what="--out")
        batch = load_batch(args.batch)
    except Exception as exc:  # one line, exit 2, as the CLIs do
        print(f"completion_accuracy.py: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    # One unit per object and pose: the snapshot (render, completion) does not depend on the planner.
    units = {}
    for unit in expand(batch):
        if args.poses is None or unit.pose < args.poses:
            units.setdefault((unit.label, unit.pose), unit)
    todo = list(units.values())
    bar = None
    if args.progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc="renders", unit="render")
        except ImportError:  # tqdm comes with the `sim` extra
            bar = None
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    per_pose: dict[str, list[dict]] = {}
    for unit in todo:
        snap = take_snapshot(unit.scenario, trial=unit.pose)
        # The true surface from its own stream: the same points on every run, whatever the completion drew.
        rng = np.random.Generator(np.random.PCG64([batch.seed, unit.pose, 7]))
        surface = oracle_cloud(snap.obj, snap.scene.object_pose(), SURFACE_POINTS, rng)
        err = completion_error(snap.cloud, surface, snap.scene.table_top_z)
        per_pose.setdefault(unit.label, []).append(
            {
                "pose": unit.pose,
                "completion": snap.cloud.method,
                "observed": snap.cloud.n_observed,
                "points": len(snap.cloud.points),
                "reconstructed_median_mm": _mm(err.reconstructed_median),
                "reconstructed_p90_mm": _mm(err.reconstructed_p90),
                "coverage": round(err.coverage, 4),
            }
        )
        if bar is not None:
            bar.update(1)
        else:
            print(f"  {unit.label} pose {unit.pose}: p90 {_mm(err.reconstructed_p90)} mm", file=sys.stderr)
    if bar is not None:
        bar.close()
    elapsed = time.perf_counter() - t_start

    def median(values: list) -> float | None:
        kept = [v for v in values if v is not None]
        return round(statistics.median(kept), 2) if kept else None

    rows = [
        {
            "object": label,
            "poses": len(poses),
            "completion": poses[0]["completion"],
            "reconstructed_median_mm": median([p["reconstructed_median_mm"] for p in poses]),
            "reconstructed_p90_mm": median([p["reconstructed_p90_mm"] for p in poses]),
            "worst_p90_mm": max(
                (p["reconstructed_p90_mm"] for p in poses if p["reconstructed_p90_mm"] is not None), default=None
            ),
            "coverage": round(statistics.median(p["coverage"] for p in poses), 4),
            "per_pose": poses,
        }
        for label, poses in per_pose.items()
    ]
    command = f"python scripts/completion_accuracy.py {args.batch} --out {args.out}"
    if args.poses is not None:
        command += f" --poses {args.poses}"

    def cell(v: float | None) -> str:
        return "–" if v is None else f"{v:.1f}"

    table = [
        "| object | completion | poses | reconstructed: median distance [mm] | 90th percentile [mm] | worst pose's "
        "90th percentile [mm] | true surface within 5 mm [%] |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {r['object']} | {r['completion']} | {r['poses']} | {cell(r['reconstructed_median_mm'])} | "
            f"{cell(r['reconstructed_p90_mm'])} | {cell(r['worst_p90_mm'])} | {100 * r['coverage']:.1f} |"
            for r in rows
        ),
    ]
    lines = [
        f"# Completion accuracy: {batch.name}",
        "",
        f"`{command}` — each object's poses rendered and completed as the batch's trials are (one D455 view, the "
        f"batch's completion), each cloud against {SURFACE_POINTS} points sampled on the object's mesh in its "
        "simulated pose. Medians over the poses: the reconstructed points' median and 90th-percentile distance "
        "to the true surface, and the share of the true surface (its underside on the table left out) within "
        f"5 mm of a cloud point. {elapsed:.0f} s on {platform.processor() or platform.machine()}, Python "
        f"{platform.python_version()}.",
        "",
        *table,
        "",
        "![accuracy.png](accuracy.png)",
        "",
    ]
    _plot(rows, args.out / "accuracy.png", f"Completion accuracy: {batch.name}")
    atomic_write_text(args.out / "accuracy.md", "\n".join(lines))
    payload = {"command": command, "batch": batch.name, "elapsed_s": elapsed, "rows": rows}
    atomic_write_text(args.out / "accuracy.json", json.dumps(payload, indent=1, allow_nan=False) + "\n")
    print("\n".join(table))
    print(f"wrote {args.out / 'accuracy.md'}, accuracy.json and accuracy.png in {elapsed:.0f} s")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
