#!/usr/bin/env python
"""The paper's real-world experiment (Sec. V) in simulation: box, water bottle and ellipsoid, five seeded
trials each, QuickGrasp against the GPD-style sampler, executed by the UR5e + 2F-85 in MuJoCo.

Writes ``experiments.md`` / ``experiments.json`` (per object and planner: lifts k/5, closing
displacement median and max in mm and degrees, slip, planned-vs-executed contact error, failures) and
``grasps.png`` (trial 0 of each object and planner, like the paper's Tables II/III: the grasp closed, then
held 15 cm up, from one zoomed overview view) into ``--out``.

    python scripts/paper_experiments.py --out docs/experiments
"""

from __future__ import annotations

import json
import platform
import statistics
import sys
import time
from pathlib import Path

from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_OK
from quickgrasp.usage import OneLineParser

ROOT = Path(__file__).resolve().parents[1]
OBJECTS = ("box", "bottle", "ellipsoid")
PLANNERS = ("quickgrasp", "sampler")


def _stats(values: list[float]) -> tuple[float | None, float | None]:
    return (statistics.median(values), max(values)) if values else (None, None)


def _fmt(v: float | None, digits: int = 1) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def _picture(run, size=(400, 330)):
    """The executed grasp side by side: closed on the object, then at the end of the hold (or the last
    state), from the overview camera zoomed on where the object was grasped, so the lift shows."""
    import mujoco
    import numpy as np

    from sim.constants import OBJECT_BODY
    from sim.trials.video import PlannedGraspOverlay, render_frame

    scene = run.snapshot.scene
    if run.outcome is None:
        q = scene.data.qpos.copy()
        overlay = None
        if run.planned is not None and run.planned.grasps:
            g = run.planned.grasps[0]
            overlay = PlannedGraspOverlay(g.contacts, g.normals, g.pose, g.width)
        frame = render_frame(scene, q, size=size, overlay=overlay, zoom=2.0)
        return np.concatenate([frame, frame], axis=1)
    rec = run.outcome.recording
    times, qpos = rec.arrays()
    starts = dict(rec.phases)

    def at(t):
        return qpos[int(np.clip(np.searchsorted(times, t) - 1, 0, len(times) - 1))]

    grasped = at(starts.get("lift", times[-1]))
    held = at(next((starts[p] for p in ("disturb", "end") if p in starts), times[-1]))
    data = mujoco.MjData(scene.model)
    data.qpos[:] = grasped
    mujoco.mj_forward(scene.model, data)
    aim = data.xipos[scene.model.body(OBJECT_BODY).id].copy() + np.array([0.0, 0.0, 0.075])
    frames = [render_frame(scene, q, size=size, zoom=2.4, target=aim) for q in (grasped, held)]
    return np.concatenate(frames, axis=1)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/experiments"), help="output folder")
    parser.add_argument("--trials", type=int, default=5, help="trials per object and planner (default 5)")
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error(f"--trials must be at least 1, got {args.trials}")

    import sim  # noqa: F401  (headless OpenGL before mujoco)
    from quickgrasp.fileio import atomic_path, atomic_write_text, check_output_path
    from sim.scenario import load_scenario
    from sim.trials.trial import run_trial_detailed

    try:
        check_output_path(args.out, folder=True, what="--out")
    except Exception as exc:  # one line, exit 2, as the CLIs do
        print(f"paper_experiments: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    rows, pictures, results = [], {}, {}
    for name in OBJECTS:
        scenario = load_scenario(ROOT / "scenarios" / f"{name}.toml")
        for planner in PLANNERS:
            trials = []
            for i in range(args.trials):
                run = run_trial_detailed(scenario, i, planner=planner)
                r = run.result
                trials.append(r)
                print(
                    f"{name:9s} {planner:10s} trial {i}: {'lifted' if r.lifted else r.failure.value:12s} "
                    f"closing {_fmt(r.closing_displacement_mm)} mm, slip {_fmt(r.slip_total_mm, 2)} mm — {r.detail}",
                    file=sys.stderr,
                    flush=True,
                )
                if i == 0:
                    pictures[(name, planner)] = (_picture(run), r)
            results[(name, planner)] = trials
            closing = [r.closing_displacement_mm for r in trials if r.closing_displacement_mm is not None]
            rot = [r.closing_rotation_deg for r in trials if r.closing_rotation_deg is not None]
            slip = [r.slip_total_mm for r in trials if r.slip_total_mm is not None]
            err = [r.contact_error_mm for r in trials if r.contact_error_mm is not None]
            fails: dict[str, int] = {}
            for r in trials:
                if r.failure is not None:
                    fails[r.failure.value] = fails.get(r.failure.value, 0) + 1
            rows.append({
                "object": name, "planner": planner, "completion": scenario.completion.method,
                "oracle": scenario.completion.method == "oracle", "trials": len(trials),
                "lifted": sum(r.lifted for r in trials), "held": sum(r.ok for r in trials),
                "closing_mm_median": _stats(closing)[0], "closing_mm_max": _stats(closing)[1],
                "closing_deg_median": _stats(rot)[0], "closing_deg_max": _stats(rot)[1],
                "slip_mm_median": _stats(slip)[0], "slip_mm_max": _stats(slip)[1],
                "contact_error_mm_median": _stats(err)[0],
                "plan_ms_median": statistics.median([r.plan_ms for r in trials if r.plan_ms is not None]),
                "failures": fails,
            })  # fmt: skip

    # Picture grid: rows objects, columns planners.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2 * 8.4, len(OBJECTS) * 3.9), dpi=100)
    FigureCanvasAgg(fig)
    for i, name in enumerate(OBJECTS):
        for j, planner in enumerate(PLANNERS):
            ax = fig.add_subplot(len(OBJECTS), len(PLANNERS), i * len(PLANNERS) + j + 1)
            image, r = pictures[(name, planner)]
            ax.imshow(image)
            ax.set_xticks([])
            ax.set_yticks([])
            outcome = "lifted" if r.lifted else (r.failure.value if r.failure else "")
            ax.set_title(
                f"{name} · {planner} · trial 0: {outcome} {_fmt(r.lift_height_mm, 0)} mm (left: closed, right: "
                f"held)\nclosing {_fmt(r.closing_displacement_mm)} mm / {_fmt(r.closing_rotation_deg)}°, "
                f"slip {_fmt(r.slip_total_mm, 2)} mm",
                fontsize=9,
            )
    fig.tight_layout()
    with atomic_path(args.out / "grasps.png") as tmp:
        fig.savefig(tmp, dpi=100)

    elapsed = time.perf_counter() - t_start
    methods = ", ".join(sorted({f"`{r['completion']}`" for r in rows})) + " completion from one D455 view"
    oracle = (
        "the ORACLE cloud (ground truth) for " + ", ".join(r["object"] for r in rows if r["oracle"])
        if any(r["oracle"] for r in rows)
        else "no oracle"
    )
    command = "python scripts/paper_experiments.py --out " + str(args.out)
    lines = [
        "# The paper's real-world experiment, in simulation",
        "",
        f"`{command}` — {args.trials} seeded trials per object and planner (trial indices 0–{args.trials - 1}), "
        f"UR5e + Robotiq 2F-85 in MuJoCo, each planner on the cloud the scenario's completion gives it "
        f"({methods}; {oracle}). {elapsed:.0f} s on "
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}.",
        "",
        "Closing displacement: object motion in the world from the first pad contact to fully closed. "
        "Slip: object motion in the gripper from closed to the end of the hold. Contact error: planned "
        "contacts, carried with the object, to the centres of the pads' contact patches at closure.",
        "",
        "| object | planner | lifted | closing mm (median / max) | closing ° (median / max) | slip mm (median / max) "
        "| contact error mm (median) | plan ms | failures |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        fails = ", ".join(f"{k} {v}" for k, v in sorted(row["failures"].items())) or "–"
        lines.append(
            f"| {row['object']} | {row['planner']} | {row['lifted']}/{row['trials']} | "
            f"{_fmt(row['closing_mm_median'])} / {_fmt(row['closing_mm_max'])} | "
            f"{_fmt(row['closing_deg_median'])} / {_fmt(row['closing_deg_max'])} | "
            f"{_fmt(row['slip_mm_median'], 2)} / {_fmt(row['slip_mm_max'], 2)} | "
            f"{_fmt(row['contact_error_mm_median'])} | {_fmt(row['plan_ms_median'], 0)} | {fails} |"
        )
    lines += [
        "",
        "![executed grasps](grasps.png)",
        "",
        "Each row of the picture: one object; left QuickGrasp, right the sampler; trial 0, at the end of the hold.",
        "",
    ]
    atomic_write_text(args.out / "experiments.md", "\n".join(lines))
    payload = {
        "command": command,
        "trials_per_cell": args.trials,
        "elapsed_s": elapsed,
        "rows": rows,
        "trials": {f"{o}/{p}": [r.to_dict() for r in rs] for (o, p), rs in results.items()},
    }
    atomic_write_text(args.out / "experiments.json", json.dumps(payload, indent=1, allow_nan=False) + "\n")
    print("\n".join(lines[7 : 7 + 2 + len(rows)]))
    print(f"wrote {args.out / 'experiments.md'}, experiments.json and grasps.png in {elapsed:.0f} s")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
