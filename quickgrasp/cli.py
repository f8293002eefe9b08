"""The ``quickgrasp`` command line: ``plan``, ``segment`` and ``demo``."""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from quickgrasp.config import PlannerConfig, load_config
from quickgrasp.errors import InputError, MissingDependencyError, OutputError, QuickGraspError
from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_NO_GRASP, EXIT_OK
from quickgrasp.fileio import atomic_write_text, check_input_path, check_output_path
from quickgrasp.gripper import GRIPPERS, GripperSpec, load_gripper
from quickgrasp.usage import OneLineParser

if TYPE_CHECKING:  # NumPy and the result type load when a command runs, not for --version or --help
    import numpy as np

    from quickgrasp.result import GraspPlan

__all__ = ["main", "EXIT_OK", "EXIT_BAD_INPUT", "EXIT_NO_GRASP"]


#: The embedded default object of ``quickgrasp demo``: a 60 x 50 x 120 mm box, 6000
#: surface samples from a fixed seed.
DEMO_BOX_SIZE = (0.06, 0.05, 0.12)
DEMO_POINTS = 6000
DEMO_SEED = 0
#: Surface samples drawn from a mesh given to ``plan``/``segment`` (``--mesh-points``).
DEFAULT_MESH_POINTS = 30000
MESH_POINTS_RANGE = (100, 1_000_000)


@dataclass(frozen=True)
class _PlanArgs:
    cloud: Path
    out: Path | None
    config: Path | None
    gripper: str
    png: Path | None
    com: tuple[float, float, float] | None
    viewpoint: tuple[float, float, float] | None
    mesh_points: int


class _UsageError(Exception):
    """A command-line usage error (argparse's), reported as one line."""


class _Parser(OneLineParser):
    """argparse, but a usage error is one line on stderr (the CLI contract), not a usage block:
    raised, so that ``main`` prints it after the ``quickgrasp: error:`` of every other error."""

    def error(self, message: str) -> NoReturn:
        raise _UsageError(f"{self.prog}: {message} (see '{self.prog} --help')")


def _path(text: str) -> Path:
    """argparse type: a non-empty path without NUL characters."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path; give a file name")
    if "\x00" in text:
        raise argparse.ArgumentTypeError(f"{text!r} holds a NUL character")
    return Path(text)


def _point_option(parser: argparse.ArgumentParser, flag: str, help: str) -> None:
    """An option of three finite numbers, X Y Z."""
    parser.add_argument(flag, type=_finite, nargs=3, metavar=("X", "Y", "Z"), help=help)


def _gripper_arg(text: str) -> str:
    """argparse type: a gripper preset's name, or a path to a TOML gripper file (read when the command
    runs, so that its errors name the file and the key)."""
    if text in GRIPPERS or text.lower().endswith(".toml") or os.sep in text or "/" in text or Path(text).exists():
        return text
    raise argparse.ArgumentTypeError(
        f"unknown gripper {text!r}: give a preset ({', '.join(sorted(GRIPPERS))}) or a TOML file of "
        "GripperSpec fields (copy assets/grippers/2f85.toml)"
    )


def _gripper(text: str) -> str | GripperSpec:
    """The preset's name, or the gripper the TOML file ``text`` describes."""
    return text if text in GRIPPERS else load_gripper(Path(text))


def _mesh_points(text: str) -> int:
    """argparse type: the number of surface samples drawn from a mesh."""
    low, high = MESH_POINTS_RANGE
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(
            f"{value} is outside {low}..{high} (the planner downsamples to "
            f"{PlannerConfig().max_points} points; more samples only cost time)"
        )
    return value


def _finite(text: str) -> float:
    """argparse type: a finite float (coordinates in metres)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="quickgrasp",
        description="Deterministic antipodal grasp planning on object point clouds (metres).",
        epilog="Exit status: 0 a grasp was found, 3 no grasp exists (the JSON says why), 2 bad input.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log the planner's steps to stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "plan",
        help="plan ranked grasps on a cloud file",
        description="Plan ranked antipodal grasps on CLOUD (.ply, .pcd, .xyz, .txt, .npy, "
        ".npz; metres) or on a mesh (.obj, .stl, .ply with faces; its surface "
        "is sampled) and print a summary.",
    )
    p.add_argument("cloud", type=_path, metavar="CLOUD", help="object point cloud or mesh file")
    p.add_argument("--out", type=_path, metavar="JSON", help="write the plan as JSON here")
    p.add_argument("--config", type=_path, metavar="TOML", help="planner parameters (PlannerConfig fields)")
    p.add_argument(
        "--gripper",
        default="2f85",
        type=_gripper_arg,
        metavar="NAME|TOML",
        help=f"gripper preset ({', '.join(sorted(GRIPPERS))}; default 2f85) or a TOML file of GripperSpec "
        "fields in metres (templates: assets/grippers/*.toml; a preset's name wins over a file of that "
        "name: write ./NAME for the file)",
    )
    p.add_argument("--png", type=_path, metavar="PNG", help="draw the plan into this picture")
    p.add_argument(
        "--scene",
        action="store_true",
        help="CLOUD is a scene: find the table (the lowest dense layer along the config's up, +z by default), "
        "drop it, plan on the largest object standing on it (or the one nearest --pick), with the table as "
        "the support plane",
    )
    _point_option(p, "--pick", "with --scene: plan on the object nearest this point [m]")
    _point_option(p, "--com", "centre of mass in the cloud frame [m] (default: the cloud's centroid)")
    _point_option(p, "--viewpoint", "sensor position [m] for a partial cloud: normals are oriented toward it")
    p.add_argument(
        "--mesh-points",
        type=_mesh_points,
        default=DEFAULT_MESH_POINTS,
        metavar="N",
        help=f"surface samples drawn from a mesh CLOUD, area-uniform, fixed seed (default {DEFAULT_MESH_POINTS})",
    )
    p.set_defaults(run=_run_plan)

    s = sub.add_parser(
        "segment",
        help="soft region growing: write the cloud coloured by patch",
        description="Preprocess CLOUD and split it into planar patches (the paper's soft "
        "region growing); write a PLY coloured by patch with a 'patch' property.",
    )
    s.add_argument("cloud", type=_path, metavar="CLOUD", help="object point cloud or mesh file")
    s.add_argument("--out", type=_path, required=True, metavar="PLY", help="coloured patches PLY to write")
    s.add_argument("--png", type=_path, metavar="PNG", help="also draw the patches into this picture")
    s.add_argument("--config", type=_path, metavar="TOML", help="planner parameters (PlannerConfig fields)")
    _point_option(s, "--viewpoint", "sensor position [m] for a partial cloud")
    s.add_argument(
        "--mesh-points",
        type=_mesh_points,
        default=DEFAULT_MESH_POINTS,
        metavar="N",
        help=f"surface samples drawn from a mesh CLOUD (default {DEFAULT_MESH_POINTS})",
    )
    s.set_defaults(run=_run_segment)

    d = sub.add_parser(
        "demo",
        help="plan on the embedded default object and write all outputs",
        description="Generate the default object (a 60 x 50 x 120 mm box cloud, fixed seed), "
        "plan with the Robotiq 2F-85 and write cloud.ply, plan.json, plan.png, "
        "patches.ply and patches.png into DIR.",
    )
    d.add_argument(
        "--out", type=_path, default=Path("out/demo"), metavar="DIR", help="output folder (default out/demo)"
    )
    d.set_defaults(run=_run_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 grasp, 3 no grasp, 2 bad input).

    On bad input stderr holds exactly one line, ``quickgrasp: error: ...``: log
    warnings and Python warnings raised during the run are held back, and printed
    (log warnings only; Python warnings with ``-v``) after a run that succeeds.
    """
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        return _fail(str(exc))
    except SystemExit as exc:  # --help, --version
        return int(exc.code) if isinstance(exc.code, int) else EXIT_BAD_INPUT
    if args.verbose:
        logging.basicConfig(level=logging.DEBUG, format="%(name)s: %(message)s", stream=sys.stderr)
    held = _HeldDiagnostics(keep_logs=not args.verbose)
    with held:
        try:
            code = args.run(args)
        except QuickGraspError as exc:
            return _fail(str(exc))
        except MemoryError:
            return _fail("out of memory: the input is too large for this machine; downsample it first")
        except OSError as exc:
            where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
            return _fail(f"{exc.strerror or exc}{where}")
    held.report(python_warnings=args.verbose)
    return code


class _HeldDiagnostics(logging.Handler):
    """Collects log records (WARNING and up) and Python warnings while a command runs."""

    def __init__(self, *, keep_logs: bool) -> None:
        super().__init__(level=logging.WARNING)
        self.keep_logs = keep_logs
        self.records: list[logging.LogRecord] = []
        self._warnings: warnings.catch_warnings | None = None
        self.caught: list[warnings.WarningMessage] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)

    def __enter__(self) -> _HeldDiagnostics:
        self._warnings = warnings.catch_warnings(record=True)
        self.caught = self._warnings.__enter__()
        warnings.simplefilter("default")
        import numpy as np

        self._np = np.seterr(all="ignore")  # overflow/invalid warnings are not the user's business
        if self.keep_logs:
            logging.getLogger().addHandler(self)
        return self

    def __exit__(self, *exc) -> None:
        if self.keep_logs:
            logging.getLogger().removeHandler(self)
        import numpy as np

        np.seterr(**self._np)
        assert self._warnings is not None
        self._warnings.__exit__(*exc)

    def report(self, *, python_warnings: bool) -> None:
        seen: set[str] = set()
        lines = [r.getMessage() for r in self.records]
        if python_warnings:
            lines += [f"{w.category.__name__}: {w.message}" for w in self.caught]
        for line in lines:
            if line not in seen:
                seen.add(line)
                print(f"quickgrasp: warning: {' '.join(line.split())}", file=sys.stderr)


def _say(text: str) -> None:
    """A line on stdout. A reader that has gone (``quickgrasp plan ... | head -1``) does not stop
    the command: its files are still written and its exit status is the run's."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        # stdout to /dev/null: the rest is not shown, and the interpreter's flush at exit stays quiet.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _fail(message: str) -> int:
    print(f"quickgrasp: error: {' '.join(message.split())}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _require_pictures(what: str) -> None:
    """Pictures need Matplotlib (the ``viz`` extra): say so before any work, not after the plan."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise MissingDependencyError(
            f"{what} needs Matplotlib, which is not installed; pip install 'quickgrasp[viz]' (or drop {what})"
        ) from None


def _check_outputs(outputs: Sequence[tuple[Path | None, str, bool]], inputs: Sequence[Path | None]) -> None:
    """Every output (path, option, whether it is a picture) writable, none an input, no two the same
    file, a picture named .png: checked before any work."""
    sources = [p for p in inputs if p is not None]
    seen: dict[str, str] = {}
    for path, what, picture in outputs:
        if path is None:
            continue
        check_output_path(path, inputs=sources, what=what)
        if picture and path.suffix.lower() != ".png":
            raise OutputError(f"{what} {path}: the picture is a PNG; give a name ending in .png")
        key = os.path.realpath(path)
        if key in seen:
            raise OutputError(f"{what} and {seen[key]} are the same file {path}; give each its own name")
        seen[key] = what


def _version() -> str:
    from quickgrasp import __version__

    return __version__


def _config(path: Path | None) -> PlannerConfig:
    return load_config(path) if path is not None else PlannerConfig()


def _run_plan(ns: argparse.Namespace) -> int:
    from quickgrasp.io import load_cloud

    args = _PlanArgs(
        ns.cloud,
        ns.out,
        ns.config,
        ns.gripper,
        ns.png,
        None if ns.com is None else tuple(ns.com),
        None if ns.viewpoint is None else tuple(ns.viewpoint),
        ns.mesh_points,
    )
    if ns.pick is not None and not ns.scene:
        raise InputError("--pick chooses an object of a scene: give --scene too")
    config = _config(args.config)  # read before the cloud: a bad config fails fast
    gripper = _gripper(args.gripper)  # and a bad gripper file
    gripper_file = None if isinstance(gripper, str) else Path(args.gripper)
    check_input_path(args.cloud, what="cloud file")
    _check_outputs([(args.out, "--out", False), (args.png, "--png", True)], [args.cloud, args.config, gripper_file])
    if args.png is not None:
        _require_pictures("--png")
    cloud = load_cloud(args.cloud, mesh_points=args.mesh_points)
    header = (
        f"cloud: {args.cloud} ({len(cloud)} points"
        f"{', normals' if cloud.normals is not None else ''}"
        f"{', confidence' if cloud.confidence is not None else ''})"
    )
    points, normals, confidence = cloud.points, cloud.normals, cloud.confidence
    if ns.scene:
        from dataclasses import replace

        from quickgrasp.scene import extract_object

        found = extract_object(points, up=config.up, pick=ns.pick)
        keep = found.index
        points = points[keep]
        normals = None if normals is None else normals[keep]
        confidence = None if confidence is None else confidence[keep]
        n = found.plane_normal
        config = replace(config, up=(float(n[0]), float(n[1]), float(n[2])), support_plane="auto")
        header += (
            f"\nscene: a support plane of {found.plane_points} points (RMS {1e3 * found.plane_rms:.1f} mm, normal "
            f"{n[0]:.3f} {n[1]:.3f} {n[2]:.3f}), {found.clusters} object(s) on it; planning on the "
            f"{'one nearest --pick' if ns.pick is not None else 'largest'}, {len(keep)} points, "
            "the plane as the support"
        )
    return _plan_and_write(
        points,
        normals=normals,
        confidence=confidence,
        config=config,
        gripper=gripper,
        com=args.com,
        viewpoint=args.viewpoint,
        out=args.out,
        png=args.png,
        header=header,
    )


def _plan_and_write(
    points: np.ndarray,
    *,
    normals: np.ndarray | None,
    confidence: np.ndarray | None,
    config: PlannerConfig,
    gripper: str | GripperSpec,
    com,
    viewpoint,
    out: Path | None,
    png: Path | None,
    patches_ply: Path | None = None,
    patches_png: Path | None = None,
    header: str | None = None,
) -> int:
    """Plan, print ``header`` (once the input has passed the planner's checks: nothing precedes a
    bad-input error) and the summary, write the outputs."""
    from quickgrasp.planner import plan_with_details

    result, details = plan_with_details(
        points, config=config, gripper=gripper, normals=normals, confidence=confidence, com=com, viewpoint=viewpoint
    )
    if header is not None:
        _say(header)
    _print_summary(result)
    written: list[Path] = []
    if out is not None:
        written.append(atomic_write_text(out, result.to_json() + "\n"))
    if png is not None:
        from quickgrasp.viz import plot_plan

        written.append(plot_plan(result, details.cloud, details.patches, png, gripper=gripper))
    if patches_ply is not None:
        written.append(_write_patches(patches_ply, details.cloud, details.patches))
    if patches_png is not None:
        from quickgrasp.viz import plot_patches

        written.append(plot_patches(details.cloud, details.patches, patches_png))
    if written:
        _say("wrote: " + ", ".join(str(p) for p in written))
    return EXIT_OK if result.ok else EXIT_NO_GRASP


def _print_summary(result: GraspPlan) -> None:
    stats = result.stats
    if stats:
        _say(
            f"prepared: {stats.get('points')} points after downsampling "
            f"(voxel {1e3 * float(stats.get('voxel', 0.0)):.1f} mm), {stats.get('patches')} patches, "
            f"{stats.get('candidates')} candidate contact pairs"
        )
    if result.ok:
        best = result.grasp(0)
        flags = ", ".join(f"{k} {'yes' if v else 'no'}" for k, v in best.force_closure.items())
        _say(f"status: ok, {len(result.grasps)} grasp(s) with the {result.gripper}")
        _say(
            f"best: width {1e3 * best.width:.1f} mm (approached {1e3 * best.opening:.1f} mm open, contact "
            f"confidence {best.confidence:.2f}), cost {best.cost:.6g}, force closure: {flags}"
        )
    else:
        _say(f"status: no_grasp: {result.reason}")
    timing = result.timing_ms
    if "total" in timing:
        stages = ", ".join(f"{k} {v:.1f}" for k, v in timing.items() if k != "total")
        _say(f"time: {timing['total']:.1f} ms total" + (f" ({stages})" if stages else ""))


def _write_patches(path: Path, cloud, patches) -> Path:
    from quickgrasp.io import save_ply
    from quickgrasp.viz import segment_colors

    return save_ply(
        path,
        cloud.points,
        normals=cloud.normals,
        colors=segment_colors(patches.labels),
        confidence=cloud.confidence,
        patch=patches.labels,
    )


def _run_segment(ns: argparse.Namespace) -> int:
    from quickgrasp.cloud import prepare_cloud
    from quickgrasp.io import load_cloud
    from quickgrasp.segment import soft_region_growing

    config = _config(ns.config)
    check_input_path(ns.cloud, what="cloud file")
    _check_outputs([(ns.out, "--out", False), (ns.png, "--png", True)], [ns.cloud, ns.config])
    if ns.png is not None:
        _require_pictures("--png")
    cloud_file = load_cloud(ns.cloud, mesh_points=ns.mesh_points)
    cloud = prepare_cloud(
        cloud_file.points,
        normals=cloud_file.normals,
        confidence=cloud_file.confidence,
        viewpoint=ns.viewpoint,
        config=config,
    )
    import numpy as np

    patches = soft_region_growing(cloud, config)
    labels = np.asarray(patches.labels)
    sizes = np.sort(np.asarray(patches.sizes))[::-1]
    _say(f"cloud: {ns.cloud} ({len(cloud_file)} points -> {len(cloud)} after downsampling)")
    _say(
        f"patches: {len(patches)} (largest: {', '.join(str(int(s)) for s in sizes[:8])}"
        f"{', ...' if len(sizes) > 8 else ''} points); {int((labels < 0).sum())} points in no patch (grey)"
    )
    written = [_write_patches(ns.out, cloud, patches)]
    if ns.png is not None:
        from quickgrasp.viz import plot_patches

        written.append(plot_patches(cloud, patches, ns.png))
    _say("wrote: " + ", ".join(str(p) for p in written))
    return EXIT_OK


def _run_demo(ns: argparse.Namespace) -> int:
    import numpy as np

    from quickgrasp.io import save_ply
    from quickgrasp.shapes import box

    out: Path = ns.out
    check_output_path(out, folder=True, what="--out")
    names = ("cloud.ply", "plan.json", "plan.png", "patches.ply", "patches.png")
    _check_outputs([(out / name, f"--out {out}: {name}", False) for name in names], [])
    _require_pictures("quickgrasp demo (plan.png, patches.png)")
    shape = box(DEMO_BOX_SIZE, n=DEMO_POINTS, rng=np.random.default_rng(DEMO_SEED))
    # Plan on exactly what cloud.ply holds (positions only, normals estimated), so
    # `quickgrasp plan DIR/cloud.ply` reproduces plan.json.
    cloud_ply = save_ply(out / "cloud.ply", shape.points)
    _say(
        f"demo object: box {' x '.join(f'{1e3 * s:.0f}' for s in DEMO_BOX_SIZE)} mm, "
        f"{DEMO_POINTS} points (seed {DEMO_SEED}) -> {cloud_ply}"
    )
    return _plan_and_write(
        shape.points,
        normals=None,
        confidence=None,
        config=PlannerConfig(),
        gripper="2f85",
        com=None,
        viewpoint=None,
        out=out / "plan.json",
        png=out / "plan.png",
        patches_ply=out / "patches.ply",
        patches_png=out / "patches.png",
    )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
