#!/usr/bin/env python3
"""Count the instructions the planner executes per plan (valgrind's callgrind), a measure of its
cost that a host shared with other jobs does not move: wall times here swing by a quarter within
minutes, instruction counts repeat to within a few in a million.

Two child processes run under ``valgrind --tool=callgrind``: one loads the objects' meshes, samples
their clouds and plans each with each gripper; the other does everything but the plans. The
difference, divided by the number of plans, is the planner's count. Prints a table; writes
``bench_instructions.json``. Needs valgrind (Debian: ``apt-get install valgrind``); slow (about a
minute per eight plans).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from tqdm import tqdm

from quickgrasp.errors import ConfigError
from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_OK
from quickgrasp.gripper import get_gripper
from quickgrasp.ycb import ycb_objects, ycb_root

DEFAULT_OBJECTS = ("016_pear", "006_mustard_bottle", "011_banana", "037_scissors")

#: The child: plan (or, with "none", only prepare) every object with every gripper.
CHILD = """
import sys
import numpy as np
from quickgrasp.mesh import load_mesh, sample_surface, ycb_mesh_path
from quickgrasp.planner import plan
from quickgrasp.ycb import ycb_metadata
root, mode, n_points = sys.argv[1], sys.argv[2], int(sys.argv[3])
objects, grippers = sys.argv[4].split(","), sys.argv[5].split(",")
meta = ycb_metadata(root)
clouds = []
for o in objects:
    pts = sample_surface(load_mesh(ycb_mesh_path(o, root)), n_points, np.random.default_rng(0))[0]
    clouds.append((pts, meta.get(o, {}).get("center_mass_m")))
if mode == "plan":
    for g in grippers:
        for pts, com in clouds:
            plan(pts, com=com, gripper=g)
"""


def _instructions(args: list[str]) -> int:
    """Instructions callgrind counted for ``python -c CHILD args`` (its 'I refs' line)."""
    # Without address-space randomisation where setarch can turn it off: NumPy's loops take
    # different paths for differently aligned arrays, which moves the count by up to 2 % a plan.
    fixed = ["setarch", "-R"] if shutil.which("setarch") else []
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run(
            [
                *fixed,
                "valgrind",
                "--tool=callgrind",
                f"--callgrind-out-file={Path(tmp) / 'cg.out'}",
                sys.executable,
                "-c",
                CHILD,
                *args,
            ],
            capture_output=True,
            text=True,
            check=False,
            env={**os.environ, "PYTHONHASHSEED": "0"},
        )
    found = re.search(r"I\s+refs:\s+([\d,]+)", out.stderr)
    if out.returncode != 0 or not found:
        raise RuntimeError(f"valgrind failed ({out.returncode}): {out.stderr.strip()[-500:]}")
    return int(found.group(1).replace(",", ""))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ycb", type=Path, default=None, help="YCB folder (default $QUICKGRASP_YCB or ../shared/ycb)")
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="output folder")
    parser.add_argument("--objects", nargs="+", default=list(DEFAULT_OBJECTS))
    parser.add_argument("--grippers", nargs="+", default=["2f85", "3f-pinch"])
    parser.add_argument("--points", type=int, default=30000, help="surface samples per cloud (seed 0)")
    args = parser.parse_args(argv)
    if shutil.which("valgrind") is None:
        print(
            "bench_instructions: error: valgrind not found; install it (Debian: apt-get install valgrind)",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    root = args.ycb or ycb_root()
    missing = [o for o in args.objects if o not in ycb_objects(root)]
    if missing:
        print(
            f"bench_instructions: error: no YCB mesh for {', '.join(missing)} under {root}; "
            "run scripts/fetch_ycb.py or set QUICKGRASP_YCB",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    try:
        for g in args.grippers:
            get_gripper(g)
    except ConfigError as exc:
        print(f"bench_instructions: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.points < 100:
        print("bench_instructions: error: --points must be at least 100", file=sys.stderr)
        return EXIT_BAD_INPUT
    child = [str(root), "", str(args.points), ",".join(args.objects), ",".join(args.grippers)]
    counts = {}
    runs = tqdm(("plan", "none"), desc=f"callgrind ({len(args.objects) * len(args.grippers)} plans, then none)")
    for mode in runs:
        try:
            counts[mode] = _instructions([child[0], mode, *child[2:]])
        except RuntimeError as exc:
            print(f"bench_instructions: error: {exc}", file=sys.stderr)
            return EXIT_FAILURE
    total, base = counts["plan"], counts["none"]
    plans = len(args.objects) * len(args.grippers)
    per_plan = (total - base) / plans
    print(f"{'objects':<60} {'plans':>5} {'M instructions a plan':>22}")
    print(f"{', '.join(args.objects):<60} {plans:>5} {per_plan / 1e6:>22.1f}")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "bench_instructions.json"
    record = {
        "objects": args.objects,
        "grippers": args.grippers,
        "points": args.points,
        "plans": plans,
        "instructions_with_plans": total,
        "instructions_without_plans": base,
        "instructions_per_plan": per_plan,
    }
    path.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {path}")
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
