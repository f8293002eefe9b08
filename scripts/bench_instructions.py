#!/usr/bin/env python3
"""Count the instructions the planner executes per plan (valgrind's callgrind), a measure of its
cost that a host shared with other jobs does not move: wall times here swing by a quarter within
minutes, two instruction counts of the same plan agree to about 0.01 %.

One child process runs under ``valgrind --tool=callgrind --instr-atstart=no``: it loads the objects'
meshes and samples their clouds uncounted, then switches counting on around each ``plan()`` call
alone (``callgrind_control``) and dumps the count after it. Prints a table (instructions per object
and gripper, and the mean per plan); writes ``bench_instructions.json``. Needs valgrind (Debian:
``apt-get install valgrind``, which brings ``callgrind_control``); slow (about 15 s per plan).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from tqdm import tqdm

from quickgrasp.errors import ConfigError
from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_OK
from quickgrasp.gripper import get_gripper
from quickgrasp.usage import OneLineParser
from quickgrasp.ycb import ycb_objects, ycb_root

DEFAULT_OBJECTS = ("016_pear", "006_mustard_bottle", "011_banana", "037_scissors")

#: The child: sample every object's cloud, then plan each with each gripper, counting only the plans
#: (each dumped as "<object> <gripper>"); prints a line per plan as it ends.
CHILD = """
import os, subprocess, sys
import numpy as np
from quickgrasp.mesh import load_mesh, sample_surface, ycb_mesh_path
from quickgrasp.planner import plan
from quickgrasp.ycb import ycb_metadata
root, n_points = sys.argv[1], int(sys.argv[2])
objects, grippers = sys.argv[3].split(","), sys.argv[4].split(",")
counted = sys.argv[5] == "counted"
meta = ycb_metadata(root)
clouds = []
for o in objects:
    pts = sample_surface(load_mesh(ycb_mesh_path(o, root)), n_points, np.random.default_rng(0))[0]
    clouds.append((o, pts, meta.get(o, {}).get("center_mass_m")))

def control(*what):
    if counted:
        subprocess.run(["callgrind_control", *what, str(os.getpid())], check=True, capture_output=True)

for g in grippers:
    for o, pts, com in clouds:
        control("--instr=on")
        plan(pts, com=com, gripper=g)
        control("--instr=off")
        control(f"--dump={o} {g}")
        print(o, g, flush=True)
"""


def _counts(args: list[str], plans: int) -> dict[tuple[str, str], int]:
    """Instructions of each plan, by (object, gripper), from the child's callgrind dumps."""
    with tempfile.TemporaryDirectory() as tmp:
        out_file = Path(tmp) / "cg.out"
        with subprocess.Popen(
            [
                "valgrind",
                "--tool=callgrind",
                "--instr-atstart=no",
                f"--callgrind-out-file={out_file}",
                sys.executable,
                "-c",
                CHILD,
                *args,
                "counted",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        ) as child:
            assert child.stdout is not None and child.stderr is not None
            for _ in tqdm(child.stdout, total=plans, desc="plans under callgrind"):
                pass
            err = child.stderr.read()
        if child.returncode != 0:
            raise RuntimeError(f"valgrind failed ({child.returncode}): {err.strip()[-500:]}")
        counts = {}
        for dump in sorted(Path(tmp).glob("cg.out.*"), key=lambda p: int(p.suffix[1:])):
            text = dump.read_text(errors="replace")
            trigger = re.search(r"^desc: Trigger: dump (\S+) (\S+)$", text, re.M)
            total = re.search(r"^totals: (\d+)", text, re.M)
            if trigger and total:
                counts[(trigger.group(1), trigger.group(2))] = int(total.group(1))
    if len(counts) != plans:
        raise RuntimeError(f"expected {plans} callgrind dumps, read {len(counts)}")
    return counts


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ycb", type=Path, default=None, help="YCB folder (default $QUICKGRASP_YCB or ../shared/ycb)")
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="output folder")
    parser.add_argument("--objects", nargs="+", default=list(DEFAULT_OBJECTS))
    parser.add_argument("--grippers", nargs="+", default=["2f85", "3f-pinch"])
    parser.add_argument("--points", type=int, default=30000, help="surface samples per cloud (seed 0)")
    args = parser.parse_args(argv)
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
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
    plans = len(args.objects) * len(args.grippers)
    try:
        counts = _counts([str(root), str(args.points), ",".join(args.objects), ",".join(args.grippers)], plans)
    except RuntimeError as exc:
        print(f"bench_instructions: error: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    print(f"{'object':<22} " + " ".join(f"{g + ' [M]':>12}" for g in args.grippers))
    for o in args.objects:
        print(f"{o:<22} " + " ".join(f"{counts[(o, g)] / 1e6:>12.1f}" for g in args.grippers))
    mean = statistics.fmean(counts.values())
    print(f"{'mean per plan':<22} {mean / 1e6:>12.1f} M instructions ({plans} plans, {args.points} points each)")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "bench_instructions.json"
    record = {
        "points": args.points,
        "plans": [{"object": o, "gripper": g, "instructions": n} for (o, g), n in counts.items()],
        "instructions_per_plan": mean,
    }
    path.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {path}")
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
