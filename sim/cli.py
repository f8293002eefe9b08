"""The ``quickgrasp-sim`` command line: ``run`` grasp trials in physics, ``render`` a scenario's D455 frame."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK
from quickgrasp.usage import OneLineParser

__all__ = ["main", "RenderArgs"]


@dataclass(frozen=True)
class RenderArgs:
    """Arguments of ``quickgrasp-sim render``."""

    scenario: Path
    out: Path
    trial: int = 0
    overwrite: bool = False


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="quickgrasp-sim",
        description="QuickGrasp MuJoCo testbed: UR5e + Robotiq 2F-85, a table, one object and a virtual D455.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    render = sub.add_parser(
        "render",
        help="build a scenario's scene and write the D455 frame and the object cloud",
        description="Build the scene of SCENARIO (trial TRIAL), settle it, render the virtual D455 and write "
        "rgb.png, depth.png (colour-mapped, invalid black), depth.npy (metres), seg.png (object "
        "white), cloud.ply (completed object cloud, world frame, with per-point confidence), "
        "observed.ply (the object pixels alone, no completion) and camera.json (intrinsics, "
        "T_world_cam, viewpoint_world: the camera position) into DIR, and print the quickgrasp "
        "plan command for each cloud.",
    )
    render.add_argument("scenario", type=Path, help="scenario TOML file, e.g. scenarios/box.toml")
    render.add_argument("--out", type=Path, required=True, help="output folder (created)")
    render.add_argument("--trial", type=int, default=0, help="trial index: selects the random streams (default 0)")
    render.add_argument("--overwrite", action="store_true", help="replace output files that already exist")
    run = sub.add_parser(
        "run",
        help="run grasp trials in physics: plan on what the D455 saw, execute with the UR5e + 2F-85",
        description="Run N trials of SCENARIO (trial indices 0..N-1, or from --first): build the scene, render "
        "the D455, complete the cloud, plan, solve IK, close, lift, hold (and disturb). Writes "
        "trials.jsonl (one line per trial, as each ends), summary.json, trial_NNN_grasp.png (the grasp in "
        "sections through the pads: the planner's cloud by confidence over the true surface it did not see; "
        "not with --no-pictures) and, with --video, trial_NNN.mp4 into DIR.",
    )
    run.add_argument("scenario", type=Path, help="scenario TOML file, e.g. scenarios/bottle.toml")
    run.add_argument("--out", type=Path, required=True, help="output folder (created)")
    run.add_argument("--planner", default="quickgrasp", help="quickgrasp (default) or sampler")
    run.add_argument("--trials", type=int, default=1, help="number of trials (default 1)")
    run.add_argument("--first", type=int, default=0, help="index of the first trial (default 0)")
    run.add_argument("--video", action="store_true", help="also write an mp4 per trial (rendered after the rollout)")
    run.add_argument(
        "--no-pictures",
        dest="pictures",
        action="store_false",
        help="write no trial_NNN_grasp.png (about 0.9 s of CPU each)",
    )
    run.add_argument("--overwrite", action="store_true", help="replace a trials.jsonl that already exists")
    __import__("sim.trials.batch_cli", fromlist=["add_commands"]).add_commands(sub)  # batch, report
    return parser


def _status(msg: str) -> None:
    print(f"  {msg} ...", file=sys.stderr, flush=True)


def _render(args: RenderArgs) -> int:
    from quickgrasp.fileio import check_output_path
    from sim.errors import OutputError, ScenarioError
    from sim.perception.completion import partial_cloud
    from sim.scenario import load_scenario
    from sim.trials.snapshot import SNAPSHOT_FILES, plan_commands, take_snapshot, write_snapshot

    if args.trial < 0:
        raise ScenarioError(f"--trial must be >= 0, got {args.trial}")
    check_output_path(args.out, folder=True, what="--out", inputs=(args.scenario,))
    existing = [name for name in SNAPSHOT_FILES if (args.out / name).exists()]
    if existing and not args.overwrite:
        raise OutputError(f"{args.out} already holds {', '.join(existing)}; pass --overwrite or choose another --out")
    scenario = load_scenario(args.scenario)
    t0 = time.perf_counter()
    print(
        f"quickgrasp-sim render: scenario {scenario.name} (seed {scenario.seed}, trial {args.trial})", file=sys.stderr
    )
    snap = take_snapshot(scenario, trial=args.trial, status=_status)
    _status("writing files")
    paths = write_snapshot(snap, args.out)
    cloud = snap.cloud
    seen = len(partial_cloud(snap.frame, snap.scene.object_geom_ids))
    # An oracle cloud is the true mesh's samples: none of it is what the camera saw.
    made = "sampled on the true mesh" if cloud.method == "oracle" else f"{cloud.n_observed} of them observed"
    print(
        f"wrote {', '.join(paths)} to {args.out} in {time.perf_counter() - t0:.1f} s "
        f"({cloud.method} cloud: {len(cloud.points)} points, {made}; observed.ply: the {seen} object points "
        "the D455 saw)"
    )
    completed, observed = plan_commands(snap, args.out)
    print(f"plan on the completed cloud:   {completed}")
    print(f"plan on what the D455 saw:     {observed}")
    return EXIT_OK


def _run(ns: argparse.Namespace) -> int:
    from quickgrasp.fileio import check_output_path
    from sim.errors import ScenarioError
    from sim.scenario import load_scenario
    from sim.trials.interrupt import terminate_as_interrupt
    from sim.trials.run import run_trials

    check_output_path(ns.out, folder=True, what="--out", inputs=(ns.scenario,))
    if ns.trials < 1:
        raise ScenarioError(f"--trials must be >= 1, got {ns.trials}")
    if ns.first < 0:
        raise ScenarioError(f"--first must be >= 0, got {ns.first}")
    scenario = load_scenario(ns.scenario)
    with terminate_as_interrupt():  # `kill` stops as cleanly as Ctrl-C
        summary = run_trials(
            scenario,
            range(ns.first, ns.first + ns.trials),
            out=ns.out,
            planner=ns.planner,
            video=ns.video,
            pictures=ns.pictures,
            overwrite=ns.overwrite,
            status=_status,
            scenario_path=ns.scenario,
        )
    print(summary.table())
    print(
        f"wrote {ns.out / 'trials.jsonl'}, {ns.out / 'summary.json'}"
        + (f", {len(summary.pictures)} grasp picture(s) ({summary.pictures[0]} ...)" if summary.pictures else "")
        + (f" and {len(summary.videos)} video(s) ({summary.videos[0]} ...)" if summary.videos else "")
    )
    if summary.not_run:
        rest = summary.not_run
        print(
            f"quickgrasp-sim run: interrupted after {summary.trials} of {summary.trials + len(rest)} trials; "
            f"the rest: --first {rest[0]} --trials {len(rest)} (another --out)",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quickgrasp-sim`` console script; returns the exit status.

    Bad input (missing file, unknown key, bad value, unusable asset) prints one line
    ``quickgrasp-sim: error: ...`` and returns 2 (so does a scene the scenario cannot build, e.g. an
    object larger than the table); other testbed failures return 1.
    """
    import sim  # noqa: F401  (selects the headless OpenGL backend before anything imports mujoco)

    ns = _parser().parse_args(argv)
    from quickgrasp.errors import QuickGraspError
    from sim.errors import SimError, exit_code

    try:
        if ns.command == "render":
            return _render(RenderArgs(ns.scenario, ns.out, ns.trial, ns.overwrite))
        if ns.command == "run":
            return _run(ns)
        if hasattr(ns, "handler"):  # batch, report (sim.trials.batch_cli)
            return ns.handler(ns)
    except (SimError, QuickGraspError) as exc:
        code = exit_code(exc)
        print(f"quickgrasp-sim: {'error' if code == EXIT_BAD_INPUT else 'failed'}: {exc}", file=sys.stderr)
        return code
    except KeyboardInterrupt:  # before anything was finished (run and batch keep and report what was)
        print("quickgrasp-sim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    raise AssertionError(f"unhandled command {ns.command!r}")


if __name__ == "__main__":
    sys.exit(main())
