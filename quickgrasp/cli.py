"""The ``quickgrasp`` command line: ``plan``, ``segment`` and ``demo``."""

from __future__ import annotations

import argparse
import logging
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from quickgrasp.config import PlannerConfig, load_config
from quickgrasp.errors import QuickGraspError
from quickgrasp.gripper import GRIPPERS
from quickgrasp.result import GraspPlan

__all__ = ["main", "EXIT_OK", "EXIT_BAD_INPUT", "EXIT_NO_GRASP"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NO_GRASP = 3

#: The embedded default object of ``quickgrasp demo``: a 60 x 50 x 120 mm box, 6000
#: surface samples from a fixed seed.
DEMO_BOX_SIZE = (0.06, 0.05, 0.12)
DEMO_POINTS = 6000
DEMO_SEED = 0


@dataclass(frozen=True)
class _PlanArgs:
    cloud: Path
    out: Path | None
    config: Path | None
    gripper: str
    png: Path | None
    com: tuple[float, float, float] | None
    viewpoint: tuple[float, float, float] | None


def _finite(text: str) -> float:
    """argparse type: a finite float (coordinates in metres)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quickgrasp",
        description="Deterministic antipodal grasp planning on object point clouds (metres).",
        epilog="Exit status: 0 a grasp was found, 3 no grasp exists (the JSON says why), 2 bad input.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log the planner's steps to stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("plan", help="plan ranked grasps on a cloud file",
                       description="Plan ranked antipodal grasps on CLOUD (.ply, .pcd, .xyz, .txt, .npy, "
                                   ".npz; metres) and print a summary.")
    p.add_argument("cloud", type=Path, metavar="CLOUD", help="object point cloud file")
    p.add_argument("--out", type=Path, metavar="JSON", help="write the plan as JSON here")
    p.add_argument("--config", type=Path, metavar="TOML", help="planner parameters (PlannerConfig fields)")
    p.add_argument("--gripper", default="2f85", choices=sorted(GRIPPERS), help="gripper preset (default 2f85)")
    p.add_argument("--png", type=Path, metavar="PNG", help="draw the plan into this picture")
    p.add_argument("--com", type=_finite, nargs=3, metavar=("X", "Y", "Z"),
                   help="centre of mass in the cloud frame [m] (default: the cloud's centroid)")
    p.add_argument("--viewpoint", type=_finite, nargs=3, metavar=("X", "Y", "Z"),
                   help="sensor position [m] for a partial cloud: normals are oriented toward it")
    p.set_defaults(run=_run_plan)

    s = sub.add_parser("segment", help="soft region growing: write the cloud coloured by patch",
                       description="Preprocess CLOUD and split it into planar patches (the paper's soft "
                                   "region growing); write a PLY coloured by patch with a 'patch' property.")
    s.add_argument("cloud", type=Path, metavar="CLOUD", help="object point cloud file")
    s.add_argument("--out", type=Path, required=True, metavar="PLY", help="coloured patches PLY to write")
    s.add_argument("--png", type=Path, metavar="PNG", help="also draw the patches into this picture")
    s.add_argument("--config", type=Path, metavar="TOML", help="planner parameters (PlannerConfig fields)")
    s.add_argument("--viewpoint", type=_finite, nargs=3, metavar=("X", "Y", "Z"),
                   help="sensor position [m] for a partial cloud")
    s.set_defaults(run=_run_segment)

    d = sub.add_parser("demo", help="plan on the embedded default object and write all outputs",
                       description="Generate the default object (a 60 x 50 x 120 mm box cloud, fixed seed), "
                                   "plan with the Robotiq 2F-85 and write cloud.ply, plan.json, plan.png, "
                                   "patches.ply and patches.png into DIR.")
    d.add_argument("--out", type=Path, default=Path("out/demo"), metavar="DIR",
                   help="output folder (default out/demo)")
    d.set_defaults(run=_run_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 grasp, 3 no grasp, 2 bad input)."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors (argparse uses 2)
        return int(exc.code) if isinstance(exc.code, int) else EXIT_BAD_INPUT
    if args.verbose:
        logging.basicConfig(level=logging.DEBUG, format="%(name)s: %(message)s", stream=sys.stderr)
    try:
        return args.run(args)
    except QuickGraspError as exc:
        return _fail(str(exc))
    except OSError as exc:
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        return _fail(f"{exc.strerror or exc}{where}")


def _fail(message: str) -> int:
    print(f"quickgrasp: error: {' '.join(message.split())}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _version() -> str:
    from quickgrasp import __version__

    return __version__


def _config(path: Path | None) -> PlannerConfig:
    return load_config(path) if path is not None else PlannerConfig()


def _run_plan(ns: argparse.Namespace) -> int:
    from quickgrasp.io import load_cloud

    args = _PlanArgs(ns.cloud, ns.out, ns.config, ns.gripper, ns.png,
                     None if ns.com is None else tuple(ns.com),
                     None if ns.viewpoint is None else tuple(ns.viewpoint))
    config = _config(args.config)  # read before the cloud: a bad config fails fast
    cloud = load_cloud(args.cloud)
    print(f"cloud: {args.cloud} ({len(cloud)} points"
          f"{', normals' if cloud.normals is not None else ''}"
          f"{', confidence' if cloud.confidence is not None else ''})")
    return _plan_and_write(cloud.points, normals=cloud.normals, confidence=cloud.confidence,
                           config=config, gripper=args.gripper, com=args.com, viewpoint=args.viewpoint,
                           out=args.out, png=args.png)


def _plan_and_write(points: np.ndarray, *, normals: np.ndarray | None, confidence: np.ndarray | None,
                    config: PlannerConfig, gripper: str, com, viewpoint, out: Path | None,
                    png: Path | None, patches_ply: Path | None = None,
                    patches_png: Path | None = None) -> int:
    from quickgrasp.planner import plan_with_details

    result, details = plan_with_details(points, config=config, gripper=gripper, normals=normals,
                                        confidence=confidence, com=com, viewpoint=viewpoint)
    _print_summary(result)
    written: list[Path] = []
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(result.to_json() + "\n")
        written.append(out)
    if png is not None:
        from quickgrasp.viz import plot_plan

        written.append(plot_plan(result, details.cloud, details.patches, png, gripper=gripper))
    if patches_ply is not None:
        written.append(_write_patches(patches_ply, details.cloud, details.patches))
    if patches_png is not None:
        from quickgrasp.viz import plot_patches

        written.append(plot_patches(details.cloud, details.patches, patches_png))
    if written:
        print("wrote: " + ", ".join(str(p) for p in written))
    return EXIT_OK if result.ok else EXIT_NO_GRASP


def _print_summary(result: GraspPlan) -> None:
    stats = result.stats
    if stats:
        print(f"prepared: {stats.get('points')} points after downsampling "
              f"(voxel {1e3 * float(stats.get('voxel', 0.0)):.1f} mm), {stats.get('patches')} patches, "
              f"{stats.get('candidates')} candidate contact pairs")
    if result.ok:
        best = result.grasp(0)
        flags = ", ".join(f"{k} {'yes' if v else 'no'}" for k, v in best["force_closure"].items())
        print(f"status: ok, {len(result.grasps)} grasp(s) with the {result.gripper}")
        print(f"best: width {1e3 * best['width']:.1f} mm, cost {best['cost']:.6g}, force closure: {flags}")
    else:
        print(f"status: no_grasp: {result.reason}")
    timing = result.timing_ms
    if "total" in timing:
        stages = ", ".join(f"{k} {v:.1f}" for k, v in timing.items() if k != "total")
        print(f"time: {timing['total']:.1f} ms total" + (f" ({stages})" if stages else ""))


def _write_patches(path: Path, cloud, patches) -> Path:
    from quickgrasp.io import save_ply
    from quickgrasp.viz import segment_colors

    return save_ply(path, cloud.points, normals=cloud.normals, colors=segment_colors(patches.labels),
                    confidence=cloud.confidence, patch=patches.labels)


def _run_segment(ns: argparse.Namespace) -> int:
    from quickgrasp.cloud import prepare_cloud
    from quickgrasp.io import load_cloud
    from quickgrasp.segment import soft_region_growing

    config = _config(ns.config)
    cloud_file = load_cloud(ns.cloud)
    cloud = prepare_cloud(cloud_file.points, normals=cloud_file.normals, confidence=cloud_file.confidence,
                          viewpoint=ns.viewpoint, config=config)
    patches = soft_region_growing(cloud, config)
    labels = np.asarray(patches.labels)
    sizes = np.sort(np.asarray(patches.sizes))[::-1]
    print(f"cloud: {ns.cloud} ({len(cloud_file)} points -> {len(cloud)} after downsampling)")
    print(f"patches: {len(patches)} (largest: {', '.join(str(int(s)) for s in sizes[:8])}"
          f"{', ...' if len(sizes) > 8 else ''} points); {int((labels < 0).sum())} points in no patch (grey)")
    written = [_write_patches(ns.out, cloud, patches)]
    if ns.png is not None:
        from quickgrasp.viz import plot_patches

        written.append(plot_patches(cloud, patches, ns.png))
    print("wrote: " + ", ".join(str(p) for p in written))
    return EXIT_OK


def _run_demo(ns: argparse.Namespace) -> int:
    from quickgrasp.io import save_ply
    from quickgrasp.shapes import box

    out: Path = ns.out
    out.mkdir(parents=True, exist_ok=True)
    shape = box(DEMO_BOX_SIZE, n=DEMO_POINTS, rng=np.random.default_rng(DEMO_SEED))
    # Plan on exactly what cloud.ply holds (positions only, normals estimated), so
    # `quickgrasp plan DIR/cloud.ply` reproduces plan.json.
    cloud_ply = save_ply(out / "cloud.ply", shape.points)
    print(f"demo object: box {' x '.join(f'{1e3 * s:.0f}' for s in DEMO_BOX_SIZE)} mm, "
          f"{DEMO_POINTS} points (seed {DEMO_SEED}) -> {cloud_ply}")
    return _plan_and_write(shape.points, normals=None, confidence=None, config=PlannerConfig(),
                           gripper="2f85", com=None, viewpoint=None, out=out / "plan.json",
                           png=out / "plan.png", patches_ply=out / "patches.ply",
                           patches_png=out / "patches.png")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
