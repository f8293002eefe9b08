#!/usr/bin/env python
"""Completion methods compared on the paper's trio: how often QuickGrasp finds a grasp on the completed cloud
of one D455 view, and how often the executed grasp lifts the object in physics.

For every object (box, bottle, ellipsoid scenarios) and completion method (oracle, mirror, multiview, none,
superquadric; the scenario's other settings unchanged): ``--renders`` seeded renders (trial indices
0..R-1) are completed and planned (a grasp found or not, with the planner's reason), and the first
``--lifts`` of them are also executed by the UR5e + 2F-85 (``sim.trials.trial.run_trial_detailed``, the
real pipeline). Writes ``completion.md`` and ``completion.json`` into ``--out``.

    python scripts/compare_completion.py --out docs/completion
"""

from __future__ import annotations

import json
import platform
import statistics
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_OK
from quickgrasp.usage import OneLineParser

ROOT = Path(__file__).resolve().parents[1]
OBJECTS = ("box", "bottle", "ellipsoid")
METHODS = ("oracle", "mirror", "multiview", "none", "superquadric")


@dataclass(frozen=True)
class Args:
    """Command-line arguments."""

    out: Path
    renders: int = 20
    lifts: int = 5
    objects: tuple[str, ...] = OBJECTS
    methods: tuple[str, ...] = METHODS


def _parse(argv: list[str] | None) -> Args:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/completion"), help="output folder")
    parser.add_argument("--renders", type=int, default=20, help="seeded renders planned per cell (default 20)")
    parser.add_argument("--lifts", type=int, default=5, help="of those, trials executed in physics (default 5)")
    parser.add_argument("--objects", default=",".join(OBJECTS), help="comma-separated scenario names")
    parser.add_argument("--methods", default=",".join(METHODS), help="comma-separated completion methods")
    ns = parser.parse_args(argv)
    if ns.renders < 1 or not 0 <= ns.lifts <= ns.renders:
        parser.error("need --renders >= 1 and 0 <= --lifts <= --renders")
    return Args(ns.out, ns.renders, ns.lifts, tuple(ns.objects.split(",")), tuple(ns.methods.split(",")))


def _cell(scenario, args: Args) -> dict:
    """Plan on ``args.renders`` renders of ``scenario``, execute the first ``args.lifts``; one table row."""
    from sim.scenario import streams
    from sim.trials.planners import get_planner
    from sim.trials.snapshot import take_snapshot
    from sim.trials.trial import run_trial_detailed

    planner = get_planner("quickgrasp")
    found, reasons, lifts, failures, completion_s, points = [], {}, [], {}, [], []
    for trial in range(args.renders):
        if trial < args.lifts:
            run = run_trial_detailed(scenario, trial, planner="quickgrasp")
            snap, planned, r = run.snapshot, run.planned, run.result
            lifts.append(r.lifted)
            if r.failure is not None:
                failures[r.failure.value] = failures.get(r.failure.value, 0) + 1
        else:
            snap = take_snapshot(scenario, trial=trial)
            planned = planner.plan(snap.cloud, streams(scenario.seed, trial).planner)
        found.append(bool(planned.grasps))
        if not planned.grasps:
            reasons[planned.reason] = reasons.get(planned.reason, 0) + 1
        completion_s.append(snap.timings["completion"])
        points.append(len(snap.cloud.points))
        print(
            f"  {scenario.name:9s} {scenario.completion.method:12s} trial {trial:2d}: "
            f"{'grasp' if planned.grasps else 'no grasp':8s}"
            + (f" | {'lifted' if lifts[-1] else r.failure.value}" if trial < args.lifts else ""),
            file=sys.stderr,
            flush=True,
        )
    return {
        "object": scenario.name,
        "completion": scenario.completion.method,
        "renders": args.renders,
        "grasps_found": sum(found),
        "found": found,
        "lift_trials": len(lifts),
        "lifted": sum(lifts),
        "lift_failures": failures,
        "no_grasp_reasons": reasons,
        "completion_ms_median": 1000 * statistics.median(completion_s),
        "points_median": statistics.median(points),
    }


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    import sim  # noqa: F401  (headless OpenGL before mujoco)
    from quickgrasp.fileio import atomic_write_text, check_output_path
    from sim.scenario import load_scenario

    try:
        check_output_path(args.out, folder=True, what="--out")
        scenarios = {name: load_scenario(ROOT / "scenarios" / f"{name}.toml") for name in args.objects}
        from sim.perception.completion import CompletionConfig

        for method in args.methods:
            CompletionConfig(method=method)
    except Exception as exc:  # one line, exit 2, as the CLIs do
        print(f"compare_completion: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    rows = []
    for base in scenarios.values():
        for method in args.methods:
            scenario = replace(base, completion=replace(base.completion, method=method))
            rows.append(_cell(scenario, args) | {"default": method == base.completion.method})
    elapsed = time.perf_counter() - t_start

    command = f"python scripts/compare_completion.py --out {args.out}"
    if (args.renders, args.lifts) != (20, 5):
        command += f" --renders {args.renders} --lifts {args.lifts}"
    table = [
        "| object | completion | grasp found (renders) | lifted (physics) | lift failures | "
        "completion ms (median) | cloud points (median) |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        fails = ", ".join(f"{k} {v}" for k, v in sorted(row["lift_failures"].items())) or "–"
        method = f"**{row['completion']}**" if row["default"] else row["completion"]
        table.append(
            f"| {row['object']} | {method} | {row['grasps_found']}/{row['renders']} | "
            f"{row['lifted']}/{row['lift_trials']} | {fails} | {row['completion_ms_median']:.0f} | "
            f"{row['points_median']:.0f} |"
        )
    reasons = []
    for row in rows:
        for reason, k in sorted(row["no_grasp_reasons"].items(), key=lambda kv: -kv[1]):
            reasons.append(f"- {row['object']} / {row['completion']} ({k}×): {reason}")
    lines = [
        "# Completion methods compared",
        "",
        f"`{command}` — per object (the scenario file, only `[completion].method` changed): QuickGrasp "
        f"planned on {args.renders} seeded renders (trial indices 0–{args.renders - 1}: object pose, D455 "
        f"noise and completion streams), and the first {args.lifts} executed by the UR5e + 2F-85 in MuJoCo "
        f"(lifted: >= 10 cm and held by both pads). `oracle` is ground truth (the mesh in its simulated pose); "
        f"`multiview` fuses 4 D455 views; the others see one view. Bold: the scenario's default. "
        f"{elapsed:.0f} s on {platform.processor() or platform.machine()}, Python {platform.python_version()}.",
        "",
        *table,
        "",
        "Why no grasp was found:",
        "",
        *(reasons or ["- (every render got a grasp)"]),
        "",
    ]
    atomic_write_text(args.out / "completion.md", "\n".join(lines))
    payload = {"command": command, "renders": args.renders, "lifts": args.lifts, "elapsed_s": elapsed, "rows": rows}
    atomic_write_text(args.out / "completion.json", json.dumps(payload, indent=1, allow_nan=False) + "\n")
    print("\n".join(table))
    print(f"wrote {args.out / 'completion.md'} and completion.json in {elapsed:.0f} s")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
