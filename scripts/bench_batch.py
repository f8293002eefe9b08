"""Benchmark batch throughput: trials/min with 1 and 2 local workers, and where a trial's time goes.

Usage: python scripts/bench_batch.py [--out out/bench] [--batch scenarios/trio_batch.toml] [--trials 16]

Runs the same ``--trials`` units of the batch (spread over its objects and planners) with 1 worker and
with 2, each into a fresh results folder, and reports throughput (whole call, worker start-up
included), the speed-up, whether both runs gave identical results, and the median split of a trial
into perception (scene build + settle + render + completion), plan, IK, physics and the rest, plus
the parent's cost of writing one result (append + fsync). Writes the numbers as JSON.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import sim  # noqa: F401  (selects the headless OpenGL backend before anything imports mujoco)
from quickgrasp.exitcodes import EXIT_FAILURE, EXIT_OK
from quickgrasp.usage import OneLineParser
from sim.errors import SimError, exit_code
from sim.trials.batch import expand, load_batch
from sim.trials.runner import run_batch
from sim.trials.store import ResultStore

_VOLATILE = {"plan_ms", "ik_ms", "perception_s", "sim_wall_s", "realtime_factor", "total_s", "extra"}


def _pick(units: list, n: int) -> list:
    """``n`` units spread evenly over the expansion (so every object and planner appears)."""
    if n >= len(units):
        return units
    step = len(units) / n
    return [units[int(i * step)] for i in range(n)]


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _phases(results: list) -> dict[str, float | None]:
    """Median seconds per phase of a trial (TrialResult timings) and the runner's wall per trial."""

    def med(get):
        return _median([v for v in map(get, results) if v is not None])

    out = {
        "perception_s": med(lambda r: r.perception_s),
        "plan_s": med(lambda r: None if r.plan_ms is None else r.plan_ms / 1000),
        "ik_s": med(lambda r: None if r.ik_ms is None else r.ik_ms / 1000),
        "physics_s": med(lambda r: r.sim_wall_s),
        "trial_total_s": med(lambda r: r.total_s),
        "runner_wall_s": med(lambda r: r.extra.get("batch", {}).get("wall_s")),
        "worker_cpu_s": med(lambda r: r.extra.get("batch", {}).get("cpu_s")),
    }
    rest = [
        r.total_s
        - sum(x or 0.0 for x in (r.perception_s, (r.plan_ms or 0) / 1000, (r.ik_ms or 0) / 1000, r.sim_wall_s))
        for r in results
        if r.total_s is not None
    ]
    out["other_s"] = _median(rest)  # video, metrics, planner adapter overhead
    return out


def _perception_split(units: list, n: int = 3) -> dict[str, float]:
    """Median seconds of each perception step (object, scene build, settle, render, completion) over the
    first trial of up to ``n`` objects, from ``take_snapshot``'s own timings, in this process."""
    from sim.trials.snapshot import take_snapshot

    seen, timings = set(), []
    for u in units:
        if u.label in seen or len(seen) >= n:
            continue
        seen.add(u.label)
        timings.append(take_snapshot(u.scenario, trial=u.trial).timings)
    return {k: round(statistics.median(t[k] for t in timings), 4) for k in timings[0]} if timings else {}


def _write_cost(results: list, repeats: int = 50) -> float:
    """Median seconds to append and fsync one result line (the parent's cost per trial)."""
    with tempfile.TemporaryDirectory() as tmp:
        store = ResultStore(tmp)
        times = []
        for i in range(repeats):
            r = results[i % len(results)]
            r = type(r).from_dict({**r.to_dict(), "trial": 10_000 + i})
            t0 = time.perf_counter()
            store.append(r)
            times.append(time.perf_counter() - t0)
        store.close()
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/bench"),
        help="JSON file, or a folder to write bench_batch.json into (default out/bench)",
    )
    parser.add_argument(
        "--batch", type=Path, default=Path(__file__).resolve().parents[1] / "scenarios" / "trio_batch.toml"
    )
    parser.add_argument("--trials", type=int, default=16, help="trials per run (default 16)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts (default 1 2)")
    ns = parser.parse_args(argv)
    if ns.trials < 1 or min(ns.workers) < 1:
        parser.error(f"--trials and --workers must be at least 1, got {ns.trials} and {' '.join(map(str, ns.workers))}")
    out = ns.out if ns.out.suffix == ".json" else ns.out / "bench_batch.json"
    try:
        batch = load_batch(ns.batch)
    except SimError as exc:
        print(f"bench_batch: error: {exc}", file=sys.stderr)
        return exit_code(exc)
    units = _pick(expand(batch), ns.trials)
    runs = {}
    results_by_workers = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in ns.workers:
            store = ResultStore(Path(tmp) / f"w{workers}")
            t0 = time.perf_counter()
            # Trials only: the pictures of failures (sim.trials.grasp_figure) would add ~0.9 s of CPU each.
            summary = run_batch(units, store, workers=workers, timeout_s=batch.timeout_s, pictures=False)
            wall = time.perf_counter() - t0
            results = store.results
            store.close()
            results_by_workers[workers] = results
            runs[workers] = {
                "trials": summary.ran,
                "wall_s": round(wall, 2),
                "trials_per_min": round(60 * summary.ran / wall, 2),
                "trials_per_s": round(summary.ran / wall, 3),
                "outcomes": summary.failures,
                "phases_median_s": {k: None if v is None else round(v, 4) for k, v in _phases(results).items()},
            }
            print(
                f"{workers} worker(s): {summary.ran} trials in {wall:.1f} s = {60 * summary.ran / wall:.1f} "
                f"trials/min ({summary.ran / wall:.2f} trials/s)",
                flush=True,
            )

    def det(results):
        return {r.key: {k: v for k, v in r.to_dict().items() if k not in _VOLATILE} for r in results}

    base = ns.workers[0]
    identical = all(det(results_by_workers[w]) == det(results_by_workers[base]) for w in ns.workers)
    speedup = {w: round(runs[w]["trials_per_min"] / runs[base]["trials_per_min"], 2) for w in ns.workers}
    write_s = _write_cost(results_by_workers[base])
    split = _perception_split(units)
    phases = runs[ns.workers[-1]]["phases_median_s"]
    print(f"speed-up over {base} worker: " + ", ".join(f"{w}: {s:.2f}x" for w, s in speedup.items()))
    load = os.getloadavg()
    cpu = {w: runs[w]["phases_median_s"]["worker_cpu_s"] for w in ns.workers}
    print(
        "worker CPU per trial (median): "
        + ", ".join(f"{w} workers {c:.3f} s" for w, c in cpu.items() if c)
        + f"; load average at the end {load[0]:.2f} on {os.cpu_count()} CPUs (other processes count too)"
    )
    print(f"identical results across worker counts: {'yes' if identical else 'NO'}")
    print(
        "median time per trial ("
        + f"{ns.workers[-1]} workers): "
        + ", ".join(f"{k.removesuffix('_s')} {v:.3f} s" for k, v in phases.items() if v is not None)
        + f", write (append + fsync) {1000 * write_s:.2f} ms"
    )
    print(
        "perception split (first trial per object, one process, cold caches): "
        + ", ".join(f"{k} {v:.3f} s" for k, v in split.items())
    )
    report = {
        "batch": str(ns.batch),
        "trials": len(units),
        "runs": {str(w): r for w, r in runs.items()},
        "speedup": {str(w): s for w, s in speedup.items()},
        "identical_results": identical,
        "write_ms": round(1000 * write_s, 3),
        "perception_split_s": split,
        "cpus": os.cpu_count(),
        "load_avg_at_end": os.getloadavg(),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {out}")
    return EXIT_OK if identical else EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
