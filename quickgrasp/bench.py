"""Planner benchmark: median plan time, peak memory and sizes per YCB object (README, Benchmarks)."""

from __future__ import annotations

import json
import resource
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quickgrasp.config import PlannerConfig
from quickgrasp.jsonrecord import JsonReader, JsonRecord, optional, renamed
from quickgrasp.mesh import load_mesh, sample_surface, ycb_mesh_path
from quickgrasp.planner import plan
from quickgrasp.ycb import ycb_metadata, ycb_objects

__all__ = [
    "BenchRow",
    "GripperTiming",
    "GripperCoverage",
    "Startup",
    "BenchSummary",
    "BenchMachine",
    "BenchReport",
    "bench_planner",
    "coverage",
    "format_table",
    "write_json",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class BenchRow(JsonRecord):
    """One object and gripper: the plan's sizes, median / fastest wall and median CPU time of ``plan()``
    [ms], the median time per stage [ms], and whether every repeat gave the same plan JSON."""

    object_id: str
    gripper: str
    status: str
    points_in: int
    points: int
    patches: int
    pairs: int
    candidates: int
    median_ms: float
    min_ms: float
    cpu_ms: float
    stage_ms: dict[str, float]
    identical: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class GripperTiming(JsonRecord):
    """One gripper over every object: median of the per-object median wall / CPU time [ms]. CPU time
    (this process only) is what other load on a shared machine does not inflate."""

    median_ms: float
    cpu_ms: float


@dataclass(frozen=True, slots=True, kw_only=True)
class GripperCoverage(JsonRecord):
    """One gripper over the objects where it found a grasp (no-grasp rows stop early and would flatter
    the timings, so they are counted apart): the median of their median plan() times and the slowest."""

    objects_with_grasp: int
    objects_without_grasp: int
    median_of_medians_ms: float | None
    slowest_object: str | None
    slowest_median_ms: float | None


@dataclass(frozen=True, slots=True, kw_only=True)
class Startup(JsonRecord):
    """Fresh-process times [ms] for one object's cloud: Python alone, ``import quickgrasp.planner`` on top
    of it, ``quickgrasp --version``, a whole ``quickgrasp plan`` process, and the plan() call inside it."""

    object_id: str = renamed("object")
    python_ms: float
    import_planner_ms: float
    cli_version_ms: float
    cli_plan_process_ms: float
    plan_call_ms: float


@dataclass(frozen=True, slots=True, kw_only=True)
class BenchSummary(JsonRecord):
    """Over every row: median and worst of the median plan times [ms], peak RSS [MB], whether every
    repeat was bit-identical, grasps found of rows; per gripper timings; and, when the benchmark
    script measured them, per gripper coverage and the start-up times."""

    median_of_medians_ms: float
    max_median_ms: float
    peak_rss_mb: float
    bit_identical: bool
    found: int
    rows: int
    per_gripper: dict[str, GripperTiming]
    per_gripper_with_grasp: dict[str, GripperCoverage] | None = optional()
    startup: Startup | None = optional()


@dataclass(frozen=True, slots=True, kw_only=True)
class BenchMachine(JsonRecord):
    """Where the benchmark ran."""

    platform: str
    python: str
    cpus: int | None
    processor: str
    loadavg_at_end: tuple[float, ...]


@dataclass(frozen=True, slots=True, kw_only=True)
class BenchReport(JsonRecord):
    """``bench_planner.json``: the machine, the summary and every row."""

    machine: BenchMachine
    summary: BenchSummary
    rows: tuple[BenchRow, ...]

    @classmethod
    def from_json(cls, data: object) -> BenchReport:
        """Read the dict ``to_json()`` wrote.

        Raises:
            InputError: a key missing or a value of the wrong type, naming its path.
        """
        return cls.from_reader(JsonReader(data, "bench_planner.json"))


def bench_planner(
    *,
    root: Path | None = None,
    objects: list[str] | None = None,
    repeats: int = 7,
    n_points: int = 30000,
    seed: int = 0,
    grippers: tuple[str, ...] = ("2f85", "3f-pinch"),
    config: PlannerConfig = PlannerConfig(),
    progress=None,
) -> tuple[list[BenchRow], BenchSummary]:
    """Plan ``repeats`` times on a seeded complete cloud of each object and time it.

    Returns:
        rows, and a summary (median of medians, peak RSS [MB], all runs bit-identical).
    """
    ids = objects or ycb_objects(root)
    meta = ycb_metadata(root)
    rows = []
    iterator = progress(ids) if progress else ids
    for oid in iterator:
        mesh = load_mesh(ycb_mesh_path(oid, root))
        pts, _, _ = sample_surface(mesh, n_points, np.random.default_rng(seed))
        com = meta.get(oid, {}).get("center_mass_m")
        for gripper in grippers:
            times, cpu, jsons, stages = [], [], [], []
            result = None
            for _ in range(repeats):
                c0, t0 = time.process_time(), time.perf_counter()
                result = plan(pts, com=com, gripper=gripper, config=config)
                times.append((time.perf_counter() - t0) * 1e3)
                cpu.append((time.process_time() - c0) * 1e3)
                jsons.append(result.to_json(timings=False))
                stages.append(result.timing_ms)
            assert result is not None
            stage_ms = {k: statistics.median(s[k] for s in stages) for k in stages[0]}
            rows.append(
                BenchRow(
                    object_id=oid,
                    gripper=gripper,
                    status=result.status.value,
                    points_in=result.stats["points_in"],
                    points=result.stats["points"],
                    patches=result.stats["patches"],
                    pairs=result.stats["pairs"],
                    candidates=result.stats["candidates"],
                    median_ms=statistics.median(times),
                    min_ms=min(times),
                    cpu_ms=statistics.median(cpu),
                    stage_ms=stage_ms,
                    identical=len(set(jsons)) == 1,
                )
            )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    summary = BenchSummary(
        median_of_medians_ms=statistics.median(r.median_ms for r in rows) if rows else float("nan"),
        max_median_ms=max((r.median_ms for r in rows), default=float("nan")),
        peak_rss_mb=peak_mb,
        bit_identical=all(r.identical for r in rows),
        found=sum(r.status == "ok" for r in rows),
        rows=len(rows),
        per_gripper={
            g: GripperTiming(
                median_ms=statistics.median(r.median_ms for r in rows if r.gripper == g),
                cpu_ms=statistics.median(r.cpu_ms for r in rows if r.gripper == g),
            )
            for g in dict.fromkeys(r.gripper for r in rows)
        },
    )
    return rows, summary


def coverage(rows: list[BenchRow]) -> dict[str, GripperCoverage]:
    """Per gripper, over the objects where it found a grasp: median of the median plan() times, the slowest object."""
    out: dict[str, GripperCoverage] = {}
    for gripper in dict.fromkeys(r.gripper for r in rows):
        ok = [r for r in rows if r.gripper == gripper and r.status == "ok"]
        slowest = max(ok, key=lambda r: r.median_ms) if ok else None
        out[gripper] = GripperCoverage(
            objects_with_grasp=len(ok),
            objects_without_grasp=sum(r.gripper == gripper and r.status != "ok" for r in rows),
            median_of_medians_ms=statistics.median(r.median_ms for r in ok) if ok else None,
            slowest_object=slowest.object_id if slowest else None,
            slowest_median_ms=slowest.median_ms if slowest else None,
        )
    return out


def format_table(rows: list[BenchRow], summary: BenchSummary) -> str:
    """A fixed-width table of the rows and the summary line."""
    head = (
        f"{'object':<22}{'gripper':<10}{'status':<10}{'pts in':>8}{'pts':>6}{'patch':>6}"
        f"{'pairs':>6}{'cands':>6}{'med ms':>8}{'min ms':>8}{'cpu ms':>8}{'same':>6}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r.object_id:<22}{r.gripper:<10}{r.status:<10}{r.points_in:>8}{r.points:>6}"
            f"{r.patches:>6}{r.pairs:>6}{r.candidates:>6}{r.median_ms:>8.1f}{r.min_ms:>8.1f}{r.cpu_ms:>8.1f}"
            f"{'yes' if r.identical else 'NO':>6}"
        )
    lines.append("-" * len(head))
    lines.append(
        f"median of medians {summary.median_of_medians_ms:.1f} ms, worst median "
        f"{summary.max_median_ms:.1f} ms, peak RSS {summary.peak_rss_mb:.0f} MB, "
        f"bit-identical: {summary.bit_identical}, grasps found {summary.found}/{summary.rows}"
    )
    for g, v in summary.per_gripper.items():
        lines.append(f"{g}: median plan time {v.median_ms:.1f} ms wall, {v.cpu_ms:.1f} ms CPU")
    return "\n".join(lines)


def write_json(path: Path, report: BenchReport) -> None:
    """Write ``bench_planner.json`` atomically (NaN refused: a benchmark with no rows has nothing to write)."""
    from quickgrasp.fileio import atomic_write_text

    atomic_write_text(path, json.dumps(report.to_json(), indent=2, allow_nan=False))
