"""``quickgrasp-sim run``: a few trials of one scenario in this process, one JSON line each as it ends.

For thousands of trials, resumable, on several workers, use the batch runner (``quickgrasp-sim batch``).
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from quickgrasp.errors import OutputError as PathError
from quickgrasp.fileio import check_output_path
from sim.errors import OutputError, ScenarioError
from sim.scenario import Scenario
from sim.trials.result import TrialResult

__all__ = ["RunSummary", "run_trials", "summarize"]


def _median(values: list[float]) -> float | None:
    return float(statistics.median(values)) if values else None


@dataclass
class RunSummary:
    """Aggregates of a run: counts, medians over the trials that reached each phase, failures by reason."""

    scenario: str
    planner: str
    trials: int
    lifted: int
    held: int
    failures: dict[str, int]
    median_closing_displacement_mm: float | None
    max_closing_displacement_mm: float | None
    median_closing_rotation_deg: float | None
    median_slip_mm: float | None
    median_contact_error_mm: float | None
    median_plan_ms: float | None
    median_realtime_factor: float | None
    median_trial_s: float | None
    oracle: bool
    completion: str
    videos: list[str] = field(default_factory=list)
    pictures: list[str] = field(default_factory=list)
    #: Trials asked for that did not run (Ctrl-C or SIGTERM stopped the run after the others).
    not_run: list[int] = field(default_factory=list)

    def to_dict(self) -> dict:
        return dict(self.__dict__)

    def table(self) -> str:
        """A short human-readable table."""

        def f(v: float | None, unit: str, digits: int = 1) -> str:
            return "-" if v is None else f"{v:.{digits}f} {unit}"

        fails = ", ".join(f"{k} {v}" for k, v in sorted(self.failures.items())) or "none"
        oracle = "  (ORACLE cloud: the planner saw ground truth)" if self.oracle else ""
        rows = [
            f"scenario {self.scenario}, planner {self.planner}, completion {self.completion}{oracle}",
            f"  lifted                      {self.lifted}/{self.trials}  (held within the slip threshold: {self.held})",
            f"  closing displacement        median {f(self.median_closing_displacement_mm, 'mm')}, "
            f"max {f(self.max_closing_displacement_mm, 'mm')}; "
            f"rotation median {f(self.median_closing_rotation_deg, 'deg')}",
            f"  slip (closed -> end)        median {f(self.median_slip_mm, 'mm', 2)}",
            f"  planned vs executed contact median {f(self.median_contact_error_mm, 'mm')}",
            f"  plan time                   median {f(self.median_plan_ms, 'ms')}",
            f"  trial wall time             median {f(self.median_trial_s, 's', 2)}; physics "
            f"{f(self.median_realtime_factor, 'x real time', 0)}",
            f"  failures                    {fails}",
        ]
        return "\n".join(rows)


def summarize(results: list[TrialResult], videos: Iterable[str] = (), pictures: Iterable[str] = ()) -> RunSummary:
    """The ``RunSummary`` of ``results`` (all of one scenario and planner)."""
    if not results:
        raise ScenarioError("no trial results to summarise")
    closing = [r.closing_displacement_mm for r in results if r.closing_displacement_mm is not None]
    return RunSummary(
        scenario=results[0].scenario,
        planner=results[0].planner,
        trials=len(results),
        lifted=sum(r.lifted for r in results),
        held=sum(r.ok for r in results),
        failures=dict(Counter(r.failure.value for r in results if r.failure is not None)),
        median_closing_displacement_mm=_median(closing),
        max_closing_displacement_mm=max(closing) if closing else None,
        median_closing_rotation_deg=_median(
            [r.closing_rotation_deg for r in results if r.closing_rotation_deg is not None]
        ),
        median_slip_mm=_median([r.slip_total_mm for r in results if r.slip_total_mm is not None]),
        median_contact_error_mm=_median([r.contact_error_mm for r in results if r.contact_error_mm is not None]),
        median_plan_ms=_median([r.plan_ms for r in results if r.plan_ms is not None]),
        median_realtime_factor=_median([r.realtime_factor for r in results if r.realtime_factor is not None]),
        median_trial_s=_median([r.total_s for r in results if r.total_s is not None]),
        oracle=any(r.oracle for r in results),
        completion=results[0].completion,
        videos=list(videos),
        pictures=list(pictures),
    )


def _write_json(path: Path, data: dict) -> None:
    """Write ``data`` as strict JSON atomically (temp file in the same folder, fsynced, then renamed)."""
    from quickgrasp.fileio import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n", fsync=True)


def run_trials(
    scenario: Scenario,
    trials: Iterable[int],
    *,
    out: Path,
    planner: str = "quickgrasp",
    video: bool = False,
    pictures: bool = True,
    overwrite: bool = False,
    status: Callable[[str], None] | None = None,
    scenario_path: Path | None = None,
) -> RunSummary:
    """Run ``trials`` of ``scenario`` one after another; append each result to ``out/trials.jsonl`` as it ends
    (flushed and fsynced), with ``pictures`` ``out/trial_NNN_grasp.png`` (the grasp against the true surface,
    ``sim.trials.grasp_figure``) and with ``video`` ``out/trial_NNN.mp4``; then write ``out/summary.json``.

    Raises:
        OutputError: ``out`` is unusable or already holds results (pass ``overwrite``).
    """
    from sim.trials.planners import get_planner
    from sim.trials.trial import run_trial

    get_planner(planner)  # an unknown planner is an error before any work
    out = Path(out)
    try:  # a folder that takes files, or one that can be made (the CLI checked it too; Python callers)
        check_output_path(out, folder=True, what="--out")
    except PathError as exc:
        raise OutputError(str(exc)) from None
    jsonl = out / "trials.jsonl"
    if jsonl.exists() and not overwrite:
        raise OutputError(f"{jsonl} already exists; pass --overwrite or choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot make --out {out}: {exc.strerror or exc}") from None
    if overwrite:  # the earlier run's summary and videos go too: none is left beside the new results
        for old in (out / "summary.json", *out.glob("trial_*.mp4"), *out.glob("trial_*_grasp.png")):
            old.unlink(missing_ok=True)
    indices = list(trials)
    results: list[TrialResult] = []
    videos: list[str] = []
    drawn: list[str] = []
    say = status or (lambda msg: None)
    with open(jsonl, "w", encoding="utf-8") as fh:
        try:
            for n, index in enumerate(indices):
                t0 = time.perf_counter()
                path = out / f"trial_{index:03d}.mp4" if video else None
                picture = out / f"trial_{index:03d}_grasp.png" if pictures else None
                result = run_trial(scenario, index, planner=planner, video=path, picture=picture, status=say)
                fh.write(result.to_json() + "\n")
                fh.flush()
                os.fsync(fh.fileno())
                results.append(result)
                if path is not None:
                    videos.append(str(path))
                if picture is not None and picture.exists():
                    drawn.append(str(picture))
                outcome = "lifted" if result.lifted else f"failed: {result.failure.value if result.failure else ''}"
                print(
                    f"[{n + 1}/{len(indices)}] trial {index}: {outcome} — {result.detail} "
                    f"({time.perf_counter() - t0:.1f} s)",
                    file=sys.stderr,
                    flush=True,
                )
        except KeyboardInterrupt:  # the finished trials are kept and summarised; the caller says what is left
            fh.flush()
            # What the file holds is what finished (the interrupt may land between a line's fsync
            # and its result being counted here).
            results = [TrialResult.from_json(line) for line in jsonl.read_text(encoding="utf-8").splitlines()]
            videos = [str(out / f"trial_{r.trial:03d}.mp4") for r in results] if video else []
            drawn = [str(p) for r in results if (p := out / f"trial_{r.trial:03d}_grasp.png").exists()]
            for left in indices[len(results) :]:  # the stopped trial's picture, if it got one, has no result
                (out / f"trial_{left:03d}_grasp.png").unlink(missing_ok=True)
            if not results:
                jsonl.unlink()  # nothing finished: no results, and nothing to refuse a rerun into this folder
                raise
        except Exception:
            if not results:  # bad input the first trial found (a missing mesh): no empty results left behind
                jsonl.unlink(missing_ok=True)
            raise
    summary = summarize(results, videos, drawn)
    summary.not_run = indices[len(results) :]
    data = summary.to_dict()
    # Resolved: the report's rerun commands then work from any folder.
    data["scenario_file"] = str(Path(scenario_path).resolve()) if scenario_path else None
    data["scenario_digest"] = results[0].scenario_digest
    data["seed"] = scenario.seed
    data["trial_indices"] = indices
    _write_json(out / "summary.json", data)
    return summary
