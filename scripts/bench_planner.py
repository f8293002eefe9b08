#!/usr/bin/env python3
"""Benchmark the planner on every YCB object: prints a table and writes bench_planner.json."""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

from tqdm import tqdm

from quickgrasp.bench import bench_planner, format_table, write_json
from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_OK
from quickgrasp.ycb import ycb_objects, ycb_root


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ycb", type=Path, default=None, help="YCB folder (default $QUICKGRASP_YCB or ../shared/ycb)")
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="output folder")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--objects", nargs="*", default=None)
    parser.add_argument("--grippers", nargs="*", default=["2f85", "3f-pinch"])
    args = parser.parse_args()
    root = args.ycb or ycb_root()
    if not ycb_objects(root):
        print(
            f"bench_planner: error: no YCB meshes under {root}; run scripts/fetch_ycb.py or set QUICKGRASP_YCB",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    rows, summary = bench_planner(
        root=root,
        objects=args.objects,
        repeats=args.repeats,
        grippers=tuple(args.grippers),
        progress=lambda x: tqdm(x, desc="objects"),
    )
    print(format_table(rows, summary))
    machine = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "processor": platform.processor(),
    }
    write_json(args.out / "bench_planner.json", rows, summary, machine)
    print(f"wrote {args.out / 'bench_planner.json'}")
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
