#!/usr/bin/env python3
"""Benchmark the planner on every YCB object: plan() per object and gripper, and what a user calling the CLI
per object waits for (import time, a whole `quickgrasp plan` process). Prints tables, writes bench_planner.json."""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from quickgrasp.bench import BenchMachine, BenchReport, Startup, bench_planner, coverage, format_table, write_json
from quickgrasp.exitcodes import EXIT_OK
from quickgrasp.gripper import GRIPPERS
from quickgrasp.usage import OneLineParser
from quickgrasp.ycb import ycb_objects, ycb_root


def _process_s(argv: list[str], repeats: int) -> float:
    """Median wall time [s] of a fresh process running ``argv`` (stdout and stderr discarded)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(argv, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def startup(object_id: str, root: Path, repeats: int, n_points: int = 30000, seed: int = 0) -> Startup:
    """Fresh-process times [ms]: Python alone, `import quickgrasp.planner`, `quickgrasp --version` and a whole
    `quickgrasp plan` of one object's seeded cloud (the plan() call inside it is timed by the JSON's total)."""
    import json

    import numpy as np

    from quickgrasp.io import save_ply
    from quickgrasp.mesh import load_mesh, sample_surface, ycb_mesh_path

    py = sys.executable
    cli = [py, "-m", "quickgrasp.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        cloud = Path(tmp) / f"{object_id}.ply"
        pts, _, _ = sample_surface(load_mesh(ycb_mesh_path(object_id, root)), n_points, np.random.default_rng(seed))
        save_ply(cloud, pts)
        out = Path(tmp) / "plan.json"
        python_s = _process_s([py, "-c", "pass"], repeats)
        import_planner_ms = 1e3 * (_process_s([py, "-c", "import quickgrasp.planner"], repeats) - python_s)
        cli_version_ms = 1e3 * _process_s([*cli, "--version"], repeats)
        cli_plan_process_ms = 1e3 * _process_s([*cli, "plan", str(cloud), "--out", str(out)], repeats)
        return Startup(
            object_id=object_id,
            python_ms=1e3 * python_s,
            import_planner_ms=import_planner_ms,
            cli_version_ms=cli_version_ms,
            cli_plan_process_ms=cli_plan_process_ms,
            plan_call_ms=json.loads(out.read_text())["timing_ms"]["total"],
        )


def main() -> int:
    parser = OneLineParser(description=__doc__)
    parser.add_argument("--ycb", type=Path, default=None, help="YCB folder (default $QUICKGRASP_YCB or ../shared/ycb)")
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="output folder")
    parser.add_argument("--repeats", type=int, default=7, help="timed plans per object and gripper (>= 1)")
    parser.add_argument("--objects", nargs="*", default=None, help="YCB ids (default: every one under --ycb)")
    parser.add_argument("--grippers", nargs="*", default=["2f85", "3f-pinch"], choices=sorted(GRIPPERS))
    parser.add_argument("--startup-object", default="006_mustard_bottle", help="object of the whole-process timing")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    root = args.ycb or ycb_root()
    have = ycb_objects(root)
    if not have:
        parser.error(f"no YCB meshes under {root}; run scripts/fetch_ycb.py or set QUICKGRASP_YCB")
    unknown = [o for o in args.objects or () if o not in have]
    if unknown:
        parser.error(f"--objects {' '.join(unknown)}: no such mesh under {root} (there: {', '.join(have)})")
    rows, summary = bench_planner(
        root=root,
        objects=args.objects,
        repeats=args.repeats,
        grippers=tuple(args.grippers),
        progress=lambda x: tqdm(x, desc="objects"),
    )
    print(format_table(rows, summary))
    per_gripper = coverage(rows)
    for gripper, c in per_gripper.items():
        if c.median_of_medians_ms is None:
            print(f"{gripper}: no grasp on any object")
            continue
        print(
            f"{gripper}: median of the median plan() times {c.median_of_medians_ms:.1f} ms over the "
            f"{c.objects_with_grasp} objects with a grasp ({c.objects_without_grasp} without); slowest "
            f"{c.slowest_object} {c.slowest_median_ms:.1f} ms"
        )
    startup_object = args.startup_object if args.startup_object in ycb_objects(root) else rows[0].object_id
    s = startup(startup_object, root, args.repeats)
    print(
        f"start-up ({s.object_id}, median of {args.repeats} fresh processes): python {s.python_ms:.0f} ms; "
        f"import quickgrasp.planner +{s.import_planner_ms:.0f} ms; "
        f"quickgrasp --version {s.cli_version_ms:.0f} ms; "
        f"whole `quickgrasp plan` {s.cli_plan_process_ms:.0f} ms, of which plan() {s.plan_call_ms:.0f} ms"
    )
    machine = BenchMachine(
        platform=platform.platform(),
        python=platform.python_version(),
        cpus=os.cpu_count(),
        processor=platform.processor(),
        loadavg_at_end=os.getloadavg(),
    )
    summary = replace(summary, per_gripper_with_grasp=per_gripper, startup=s)
    write_json(args.out / "bench_planner.json", BenchReport(machine=machine, summary=summary, rows=tuple(rows)))
    print(f"wrote {args.out / 'bench_planner.json'}")
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
