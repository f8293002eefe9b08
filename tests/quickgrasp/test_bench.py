"""The planner benchmark's records: per-gripper coverage against hand counts, the printed table, and
bench_planner.json read back to the same records and bytes."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from quickgrasp.bench import (
    BenchMachine,
    BenchReport,
    BenchRow,
    BenchSummary,
    GripperTiming,
    Startup,
    coverage,
    format_table,
    write_json,
)
from quickgrasp.errors import InputError


def _row(object_id: str, gripper: str, status: str, median_ms: float) -> BenchRow:
    return BenchRow(
        object_id=object_id,
        gripper=gripper,
        status=status,
        points_in=30000,
        points=2390,
        patches=7,
        pairs=4,
        candidates=76,
        median_ms=median_ms,
        min_ms=median_ms - 1,
        cpu_ms=median_ms / 2,
        stage_ms={"prepare": 1.5, "total": median_ms},
        identical=True,
    )


ROWS = [
    _row("061_foam_brick", "2f85", "ok", 40.0),
    _row("002_master_chef_can", "2f85", "no_grasp", 10.0),
    _row("035_power_drill", "2f85", "ok", 90.0),
    _row("061_foam_brick", "3f-pinch", "no_grasp", 12.0),
]


def test_coverage_counts_only_rows_with_a_grasp() -> None:
    """2f85: two objects with a grasp (median 65 ms, slowest the drill at 90), one without; the pinch: none."""
    cov = coverage(ROWS)
    assert list(cov) == ["2f85", "3f-pinch"]
    c = cov["2f85"]
    assert (c.objects_with_grasp, c.objects_without_grasp) == (2, 1)
    assert (c.median_of_medians_ms, c.slowest_object, c.slowest_median_ms) == (65.0, "035_power_drill", 90.0)
    p = cov["3f-pinch"]
    assert (p.objects_with_grasp, p.objects_without_grasp, p.median_of_medians_ms, p.slowest_object) == (
        0,
        1,
        None,
        None,
    )


def _report() -> BenchReport:
    summary = BenchSummary(
        median_of_medians_ms=25.0,
        max_median_ms=90.0,
        peak_rss_mb=512.25,
        bit_identical=True,
        found=2,
        rows=4,
        per_gripper={
            "2f85": GripperTiming(median_ms=40.0, cpu_ms=20.0),
            "3f-pinch": GripperTiming(median_ms=12, cpu_ms=6),
        },
    )
    summary = replace(
        summary,
        per_gripper_with_grasp=coverage(ROWS),
        startup=Startup(
            object_id="006_mustard_bottle",
            python_ms=20.5,
            import_planner_ms=310.0,
            cli_version_ms=45.0,
            cli_plan_process_ms=900.0,
            plan_call_ms=80.25,
        ),
    )
    machine = BenchMachine(
        platform="Linux", python="3.11.7", cpus=2, processor="x86_64", loadavg_at_end=(1.5, 1.0, 0.5)
    )
    return BenchReport(machine=machine, summary=summary, rows=tuple(ROWS))


def test_table_prints_every_row_and_the_summary() -> None:
    lines = format_table(ROWS, _report().summary).splitlines()
    assert lines[0].split() == ["object", "gripper", "status", "pts", "in", "pts", "patch", "pairs", "cands", "med",
                                "ms", "min", "ms", "cpu", "ms", "same"]  # fmt: skip
    assert lines[2].split() == ["061_foam_brick", "2f85", "ok", "30000", "2390", "7", "4", "76", "40.0", "39.0",
                                "20.0", "yes"]  # fmt: skip
    assert len(lines) == 2 + len(ROWS) + 1 + 1 + 2
    assert lines[-3] == (
        "median of medians 25.0 ms, worst median 90.0 ms, peak RSS 512 MB, bit-identical: True, grasps found 2/4"
    )
    assert lines[-1] == "3f-pinch: median plan time 12.0 ms wall, 6.0 ms CPU"


def test_report_json_reads_back_to_the_same_records_and_bytes(tmp_path) -> None:
    """bench_planner.json: the keys in the order written, `object` for the start-up's object, and
    BenchReport.from_json of it equal to the report, writing the same bytes again."""
    report = _report()
    path = tmp_path / "bench_planner.json"
    write_json(path, report)
    data = json.loads(path.read_text())
    assert list(data) == ["machine", "summary", "rows"]
    assert list(data["summary"])[-2:] == ["per_gripper_with_grasp", "startup"]
    assert data["summary"]["startup"]["object"] == "006_mustard_bottle"
    assert data["rows"][0]["stage_ms"] == {"prepare": 1.5, "total": 40.0}
    back = BenchReport.from_json(data)
    assert back == report
    write_json(tmp_path / "again.json", back)
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()
    # A summary from bench_planner() alone (no coverage or start-up yet) leaves both keys out.
    bare = replace(report, summary=replace(report.summary, per_gripper_with_grasp=None, startup=None))
    assert "startup" not in bare.to_json()["summary"] and BenchReport.from_json(bare.to_json()) == bare


def test_a_malformed_report_names_the_bad_value() -> None:
    data = _report().to_json()
    data["rows"][1]["points"] = 2390.5
    with pytest.raises(InputError, match=r"bench_planner\.json\.rows\[1\]\.points must be an integer, got float"):
        BenchReport.from_json(data)
