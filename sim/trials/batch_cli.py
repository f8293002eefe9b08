"""``quickgrasp-sim batch`` and ``quickgrasp-sim report``: argument parsing and the two handlers.

``sim.cli`` wires them in with ``add_commands(subparsers)``; each sub-parser stores its handler as
``handler`` (``handler(namespace) -> exit status``).
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from quickgrasp.exitcodes import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK
from quickgrasp.usage import OneLineParser

if TYPE_CHECKING:
    from sim.trials.batch import Batch
    from sim.trials.store import ResultStore

__all__ = ["BatchArgs", "ReportArgs", "add_commands", "batch_command", "report_command", "EXIT_INTERRUPTED"]


@dataclass(frozen=True)
class BatchArgs:
    """Arguments of ``quickgrasp-sim batch``."""

    scenario: Path
    out: Path
    workers: int
    backend: str = "local"
    ray_address: str | None = None
    video_every: int = 0
    timeout: float | None = None
    pictures: bool = True


@dataclass(frozen=True)
class ReportArgs:
    """Arguments of ``quickgrasp-sim report``."""

    folder: Path
    out: Path | None = None


def _default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``batch`` and ``report`` to the ``quickgrasp-sim`` sub-command parsers."""
    batch = subparsers.add_parser(
        "batch",
        help="run a batch of trials (objects x poses x planners), resumable, in parallel",
        description="Run every trial of the batch file SCENARIO (e.g. scenarios/trio_batch.toml) on local worker "
        "processes or Ray, appending each result to DIR/trials.jsonl as it ends. Rerunning the same "
        "command resumes: finished trials are never repeated. A trial that raises, runs past the time "
        "limit or kills its worker is recorded with its reason. Ctrl-C stops cleanly.",
    )
    batch.add_argument("scenario", type=Path, help="batch TOML file, e.g. scenarios/trio_batch.toml")
    batch.add_argument("--out", type=Path, required=True, help="results folder (created; reused to resume)")
    batch.add_argument(
        "--workers",
        type=int,
        default=_default_workers(),
        help="parallel trials: worker processes, or CPUs of a Ray instance started here "
        "(default: the CPUs available, %(default)s)",
    )
    batch.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local worker processes (default) or Ray tasks (pip install 'quickgrasp[ray]')",
    )
    batch.add_argument(
        "--ray-address",
        default=None,
        help="an existing Ray cluster (e.g. auto or ray://HOST:10001); default: start a local one",
    )
    batch.add_argument(
        "--video-every",
        type=int,
        default=0,
        metavar="K",
        help="write an mp4 of every K-th trial to DIR/videos (default 0: none)",
    )
    batch.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="S",
        help="per-trial wall-time limit in seconds (default: the batch file's timeout_s)",
    )
    batch.add_argument(
        "--no-pictures",
        dest="pictures",
        action="store_false",
        help="draw no grasp pictures (by default each trial that does not lift and hold gets one in "
        "DIR/pictures, about 0.9 s of CPU and 110 kB each)",
    )
    batch.set_defaults(
        handler=lambda ns: batch_command(
            BatchArgs(
                ns.scenario, ns.out, ns.workers, ns.backend, ns.ray_address, ns.video_every, ns.timeout, ns.pictures
            )
        )
    )

    report = subparsers.add_parser(
        "report",
        help="write report.md, report.html and trials.csv for a batch's results folder",
        description="Summarise DIR/trials.jsonl: lift success per object and planner (Wilson 95 % intervals), "
        "closing displacement, slip, timings, failure reasons, the worst trials and how to re-run them.",
    )
    report.add_argument("folder", type=Path, metavar="DIR", help="a batch's --out folder")
    report.add_argument("--out", type=Path, default=None, help="where to write the report (default: DIR)")
    report.set_defaults(handler=lambda ns: report_command(ReportArgs(ns.folder, ns.out)))


def batch_command(args: BatchArgs) -> int:
    """Run (or resume) a batch; returns 0 when every trial is stored, 130 when interrupted."""
    from quickgrasp.fileio import check_output_path
    from sim.errors import ScenarioError
    from sim.trials.batch import load_batch
    from sim.trials.store import ResultStore

    if args.workers < 1:
        raise ScenarioError(f"--workers must be >= 1, got {args.workers}")
    cpus = _default_workers()
    if args.backend == "local" and args.workers > cpus:
        # Measured: 8 workers on 2 CPUs ran 64 trials/min against about 90 with 2, in 6.5 GB.
        print(
            f"quickgrasp-sim batch: warning: --workers {args.workers} on {cpus} CPUs: the trials share them "
            f"(slower than --workers {cpus}, and each worker holds its scenes in memory)",
            file=sys.stderr,
        )
    if args.video_every < 0:
        raise ScenarioError(f"--video-every must be >= 0, got {args.video_every}")
    if args.timeout is not None and not args.timeout > 0:
        raise ScenarioError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    if args.ray_address and args.backend != "ray":
        raise ScenarioError("--ray-address needs --backend ray")
    batch = load_batch(args.scenario)
    check_output_path(args.out, folder=True, what="--out", inputs=(args.scenario,))
    store = ResultStore(args.out, lock=True)
    try:
        return _run_batch(args, batch, store)
    finally:
        store.close()  # releases the lock, also when the batch could not start


def _run_batch(args: BatchArgs, batch: Batch, store: ResultStore) -> int:
    from sim.trials.batch import expand
    from sim.trials.interrupt import terminate_as_interrupt
    from sim.trials.runner import Progress, run_batch
    from sim.trials.store import StoreError

    store.write_meta(batch, command=["quickgrasp-sim", "batch", *sys.argv[2:]] if len(sys.argv) > 1 else None)
    units = expand(batch)
    foreign = store.keys - {u.key for u in units}
    if foreign:
        raise StoreError(
            f"{store.path} holds {len(foreign)} trial(s) that are not of this batch (e.g. {min(foreign)}): "
            "lines of another batch were added to it; move them (or the folder) away"
        )
    done = sum(u.key in store for u in units)
    print(
        f"quickgrasp-sim batch: {batch.name}: {len(units)} trials ({len(batch.objects)} objects x "
        f"{batch.poses} poses x {len(batch.planners)} planners"
        + (
            f" x {len(units) // (len(batch.objects) * batch.poses * len(batch.planners))} grid points"
            if batch.grid
            else ""
        )
        + f"), {done} already in {args.out}; {args.backend} backend, {args.workers} workers",
        file=sys.stderr,
    )
    if store.discarded:
        print(f"  discarded a half-written last line ({store.discarded} bytes) of {store.path}", file=sys.stderr)
    progress = Progress(len(units), done, name=batch.name)
    try:
        with terminate_as_interrupt():
            summary = run_batch(
                units,
                store,
                workers=args.workers,
                backend=args.backend,
                timeout_s=args.timeout if args.timeout is not None else batch.timeout_s,
                video_every=args.video_every,
                pictures=args.pictures,
                ray_address=args.ray_address,
                progress=progress,
            )
    finally:
        progress.close()
    outcomes = ", ".join(f"{k} {v}" for k, v in sorted(summary.failures.items(), key=lambda kv: -kv[1])) or "none"
    print(
        f"ran {summary.ran} trials in {summary.wall_s:.1f} s ({60 * summary.ran / max(summary.wall_s, 1e-9):.1f} "
        f"trials/min): {outcomes}; {len(store)}/{len(units)} stored in {store.path}"
    )
    if summary.interrupted:
        print(f"interrupted: {summary.remaining} trials left; rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"report: quickgrasp-sim report {args.out}")
    return EXIT_OK


def report_command(args: ReportArgs) -> int:
    """Write the report of a results folder; prints where."""
    from quickgrasp.fileio import check_output_path
    from sim.errors import ScenarioError
    from sim.trials.report import write_report
    from sim.trials.store import TRIALS_FILE

    if not (args.folder / TRIALS_FILE).is_file():  # bad input (exit 2), not a failure of the testbed
        raise ScenarioError(
            f"{args.folder} has no {TRIALS_FILE}; run `quickgrasp-sim batch SCENARIO --out {args.folder}` first"
        )
    if args.out is not None:
        check_output_path(args.out, folder=True, what="--out")
    paths = write_report(args.folder, out=args.out)
    print(
        "wrote "
        + ", ".join(str(paths[n]) for n in ("report.md", "report.html", "trials.csv"))
        + f" and {sum(1 for n in paths if n.endswith('.png'))} figures"
    )
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m sim.trials.batch_cli batch ...``), same as ``quickgrasp-sim``."""
    import sim  # noqa: F401  (selects the headless OpenGL backend before anything imports mujoco)

    parser = OneLineParser(prog="quickgrasp-sim")
    add_commands(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    ns = parser.parse_args(argv)
    from quickgrasp.errors import QuickGraspError
    from sim.errors import SimError, exit_code

    try:
        return ns.handler(ns)
    except (SimError, QuickGraspError) as exc:
        code = exit_code(exc)
        print(f"quickgrasp-sim: {'error' if code == EXIT_BAD_INPUT else 'failed'}: {exc}", file=sys.stderr)
        return code


if __name__ == "__main__":
    sys.exit(main())
