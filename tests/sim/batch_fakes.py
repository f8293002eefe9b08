"""Fake trial functions for the batch tests: deterministic in (scenario, trial, planner), fast, picklable.

They stand in for ``sim.trials.trial.run_trial`` so the runner's bookkeeping (resume, time limits,
crashes, Ray) is tested in seconds. ``QG_FAKE_SLEEP`` (seconds, default 0) makes each trial take
that long, so a test can kill a batch mid-run.
"""

from __future__ import annotations

import hashlib
import os
import signal
import time
from pathlib import Path

import numpy as np

from sim.scenario import Scenario, scenario_digest, streams
from sim.trials.result import FailureReason, TrialResult

if os.environ.get("QG_FAKE_BROKEN_IMPORT"):  # a worker whose imports fail (the parent imported us before)
    raise ImportError("batch_fakes cannot be imported in this environment")


def fake_trial(scenario: Scenario, trial: int, *, planner: str = "quickgrasp", video=None, picture=None) -> TrialResult:
    """A plausible result drawn from the trial's rollout stream (the planner shifts the odds)."""
    time.sleep(float(os.environ.get("QG_FAKE_SLEEP", "0")))
    tag = int.from_bytes(hashlib.sha256(planner.encode()).digest()[:4], "little")
    rng = np.random.default_rng([scenario.seed, trial, tag])
    p_lift = 0.9 if planner == "quickgrasp" else 0.6
    lifted = bool(rng.uniform() < p_lift)
    failure = None if lifted else FailureReason(rng.choice(["dropped", "missed", "ik_unreachable"]))
    pose = streams(scenario.seed, trial).pose.uniform(-0.05, 0.05, size=3)
    return TrialResult(
        scenario=scenario.name,
        seed=scenario.seed,
        trial=trial,
        planner=planner,
        object=scenario.object.name,
        lifted=lifted,
        failure=failure,
        detail="fake trial",
        scenario_digest=scenario_digest(scenario),
        completion=scenario.completion.method,
        oracle=scenario.completion.method == "oracle",
        closing_displacement_mm=float(rng.gamma(2.0, 1.0 if planner == "quickgrasp" else 3.0)),
        slip_total_mm=float(rng.gamma(1.5, 0.5)),
        lift_height_mm=100.0 + float(rng.uniform(0, 5)) if lifted else 2.0,
        plan_ms=float(rng.uniform(30, 80)),
        ik_ms=float(rng.uniform(2, 10)),
        perception_s=0.2,
        sim_wall_s=0.3,
        total_s=0.6,
        phases={"settled": [float(v) for v in pose] + [1.0, 0.0, 0.0, 0.0]},
        extra={"pid": os.getpid(), "video": str(video) if video else None, "picture_path": str(picture)},
    )


def raising_trial(
    scenario: Scenario, trial: int, *, planner: str = "quickgrasp", video=None, picture=None
) -> TrialResult:
    """Raises on pose 1 of the quickgrasp planner, else ``fake_trial``."""
    if trial == 1 and planner == "quickgrasp":
        raise ValueError("boom: a bug in the trial")
    return fake_trial(scenario, trial, planner=planner, video=video)


def hanging_trial(
    scenario: Scenario, trial: int, *, planner: str = "quickgrasp", video=None, picture=None
) -> TrialResult:
    """Hangs (an hour) on pose 1 of the quickgrasp planner, else ``fake_trial``."""
    if trial == 1 and planner == "quickgrasp":
        time.sleep(3600)
    return fake_trial(scenario, trial, planner=planner, video=video)


def exiting_trial(
    scenario: Scenario, trial: int, *, planner: str = "quickgrasp", video=None, picture=None
) -> TrialResult:
    """Ends its process with os._exit(3) on pose 1 / quickgrasp, SIGKILLs itself on pose 1 / sampler."""
    if trial == 1:
        if planner == "quickgrasp":
            os._exit(3)
        os.kill(os.getpid(), signal.SIGKILL)
    return fake_trial(scenario, trial, planner=planner, video=video)


def wrong_trial(
    scenario: Scenario, trial: int, *, planner: str = "quickgrasp", video=None, picture=None
) -> TrialResult:
    """Returns the result of another trial index (a bug the runner must catch)."""
    return fake_trial(scenario, trial + 100, planner=planner, video=video)


def env_trial(scenario: Scenario, trial: int, *, planner: str = "quickgrasp", video=None, picture=None) -> TrialResult:
    """``fake_trial`` that records the worker's thread caps in ``extra["threads"]``."""
    result = fake_trial(scenario, trial, planner=planner, video=video)
    return TrialResult.from_dict(
        {
            **result.to_dict(),
            "extra": {**result.extra, "threads": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "LP_NUM_THREADS")}},
        }
    )


def drawing_trial(
    scenario: Scenario, trial: int, *, planner: str = "quickgrasp", video=None, picture=None
) -> TrialResult:
    """``fake_trial`` that also writes a picture for the quickgrasp units, and raises after writing it on pose 1
    (a trial whose picture exists but whose result the runner records as an error)."""
    if picture is not None and planner == "quickgrasp":
        Path(picture).write_bytes(b"picture")
        if trial == 1:
            raise RuntimeError("drawn, then failed")
    return fake_trial(scenario, trial, planner=planner, video=video, picture=picture)
