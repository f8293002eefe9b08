"""Benchmark the testbed: scene compile time, physics us/step (gripper closed on a box), render ms/frame.

Usage: MUJOCO_GL=osmesa python scripts/bench_sim.py [--out out/bench] [--steps 2000] [--width 848 --height 480]
Prints a table and writes the numbers (plus the machine) as JSON.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")  # must precede the first `import mujoco` (CPU rendering)

from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_OK  # noqa: E402
from quickgrasp.usage import OneLineParser
from sim.errors import SimError, exit_code  # noqa: E402
from sim.trials.benchmark import BenchConfig, run_benchmark  # noqa: E402


@dataclass(frozen=True)
class Args:
    out: Path
    config: BenchConfig


def parse_args(argv: list[str] | None = None) -> Args:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/bench"),
        help="JSON file, or a folder to write bench_sim.json into (default out/bench)",
    )
    parser.add_argument("--steps", type=int, default=2000, help="physics steps per timing")
    parser.add_argument("--repeats", type=int, default=3, help="timings per number (median reported)")
    parser.add_argument("--frames", type=int, default=20, help="renders per timing")
    parser.add_argument("--width", type=int, default=848)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--ycb", default="006_mustard_bottle", help="YCB object for compile and render ('' = none)")
    ns = parser.parse_args(argv)
    try:
        config = BenchConfig(ns.steps, ns.repeats, ns.width, ns.height, ns.frames, ns.ycb or None)
    except SimError as exc:
        parser.error(str(exc))
    out = ns.out if ns.out.suffix == ".json" else ns.out / "bench_sim.json"
    return Args(out, config)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        result = run_benchmark(args.config)
    except SimError as exc:
        code = exit_code(exc)
        print(f"bench_sim: {'error' if code == EXIT_BAD_INPUT else 'failed'}: {exc}", file=sys.stderr)
        return code
    m = result.machine
    print(f"machine: {m.cpu} ({m.cores} cores), mujoco {m.mujoco}, MUJOCO_GL={m.mujoco_gl}")
    rows = [(f"compile {k}", v, "s") for k, v in result.compile_s.items()]
    rows += [(f"physics {k}", v, "us/step") for k, v in result.physics_us_per_step.items()]
    rows += [
        (f"render {k} {args.config.width}x{args.config.height}", v, "ms/frame")
        for k, v in result.render_ms_per_frame.items()
    ]
    rows += [(f"grasp {k}", v, "") for k, v in result.grasp.to_json().items()]
    width = max(len(r[0]) for r in rows)
    for name, value, unit in rows:
        print(f"{name:<{width}}  {value:>10.3f} {unit}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result.to_json(), indent=2))
    print(f"wrote {args.out}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
