"""One grasp trial end to end: scene + D455 + completion -> planner -> IK -> rollout -> metrics -> TrialResult.

``run_trial`` is a pure function of (scenario, trial index, planner): the same arguments give the same
``TrialResult`` (timings aside), bit for bit. It never raises for a physical outcome (no grasp, out of
reach, dropped, unstable: each is a ``FailureReason``); only bad input raises.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.errors import SimError
from sim.execution.ik import ArmIK
from sim.execution.rollout import (
    GraspTarget,
    MotionPlan,
    RolloutOutcome,
    check_grasp,
    execute,
    slip,
    world_motion,
)
from sim.scenario import Scenario, scenario_digest, streams
from sim.transforms import invert, pose_to_matrix, transform_points
from sim.trials.planners import PlannerOutput, get_planner
from sim.trials.result import FailureReason, TrialResult
from sim.trials.snapshot import Snapshot, take_snapshot

__all__ = ["PICTURE_WHEN", "TrialRun", "run_batch_trial", "run_trial", "run_trial_detailed"]

#: When ``run_trial`` draws its grasp picture.
PICTURE_WHEN = ("always", "failed")

log = logging.getLogger(__name__)


@dataclass
class TrialRun:
    """A trial's result plus what a video or a picture needs: the snapshot, the plan, the rollout and the
    object's settled pose ((7,) world position + quaternion wxyz, before the arm moved)."""

    result: TrialResult
    snapshot: Snapshot | None
    planned: PlannerOutput | None
    motion: MotionPlan | None
    outcome: RolloutOutcome | None
    object_pose: np.ndarray | None = None


def _r(value: float | None, digits: int = 4) -> float | None:
    """Round a metric for the record (None stays None): results compare exactly across runs."""
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), digits)


def _approach_hint(scenario: Scenario, points: np.ndarray) -> np.ndarray | None:
    """Unit horizontal direction from the robot's base toward the cloud's centroid (the planners' reachability
    hint: an arm reaches an object most easily along this line), or None when the object sits over the base."""
    base = np.asarray(scenario.scene.robot_base_xy, dtype=np.float64)
    d = np.asarray(points, dtype=np.float64).mean(axis=0)[:2] - base
    n = float(np.linalg.norm(d))
    return None if n < 1e-6 else np.array([d[0] / n, d[1] / n, 0.0])


def _contact_error(outcome: RolloutOutcome, planned: np.ndarray) -> float | None:
    """Mean distance [mm] between the planned contacts (carried with the object from its settled pose to its
    pose at closure) and where the pads hold the object, pads matched to contacts optimally.

    Where a pad holds the object: the centre line of its inner face, over the span its contact points cover
    along the approach (``RolloutOutcome.pad_points_at_close``): a point on a curved object, the overlap on
    a flat face, where any planned point inside the patch is met exactly.
    """
    right, left = outcome.pad_points_at_close
    if "closed" not in outcome.phases or right is None or left is None or len(planned) != 2:
        return None
    motion = pose_to_matrix(outcome.phases["closed"]) @ invert(pose_to_matrix(outcome.phases["settled"]))
    carried = transform_points(planned, motion)

    def distance(c: np.ndarray, pad: np.ndarray) -> float:
        face, axis, (lo, hi, _) = pad
        along = float(np.clip((c - face) @ axis, lo, hi))
        return float(np.linalg.norm(c - (face + along * axis)))

    a = distance(carried[0], right) + distance(carried[1], left)
    b = distance(carried[0], left) + distance(carried[1], right)
    return 1000 * 0.5 * min(a, b)


def _classify(outcome: RolloutOutcome, scenario: Scenario) -> tuple[bool, FailureReason | None, str, float | None]:
    """(lifted, failure, detail, lift height [mm]) of a finished rollout."""
    cfg = scenario.rollout
    if outcome.unstable:
        return False, FailureReason.SIM_UNSTABLE, f"the simulation became unstable: {outcome.unstable}", None
    last = next(p for p in ("disturbed", "held", "lifted", "closed", "grasp", "settled") if p in outcome.phases)
    rise = 1000 * float(outcome.phases[last][2] - outcome.phases["settled"][2])
    if not all(outcome.pads_touching_at_close):
        which = {(False, False): "neither pad", (True, False): "only the right pad",
                 (False, True): "only the left pad"}[outcome.pads_touching_at_close]  # fmt: skip
        return False, FailureReason.MISSED, f"the fingers closed with {which} on the object", rise
    held = all(outcome.pads_touching_at_end)
    if rise < 1000 * cfg.lift_threshold or not held:
        where = "between both pads" if held else "out of the pads"
        height = f"{rise:.0f} mm above" if rise >= 0 else f"{-rise:.0f} mm below"
        return (
            False,
            FailureReason.DROPPED,
            (
                f"the object ended {height} its start, {where} "
                f"(a lift needs >= {1000 * cfg.lift_threshold:.0f} mm between both pads)"
            ),
            rise,
        )
    total = slip(outcome, "closed", last)
    if total is not None and total[0] > 1000 * cfg.slip_threshold:
        return (
            True,
            FailureReason.SLIPPED,
            (f"lifted, but it slipped {total[0]:.1f} mm in the gripper (threshold {1000 * cfg.slip_threshold:.0f} mm)"),
            rise,
        )
    return True, None, f"lifted {rise:.0f} mm and held", rise


def run_trial_detailed(
    scenario: Scenario, trial: int, *, planner: str = "quickgrasp", status: Callable[[str], None] | None = None
) -> TrialRun:
    """``run_trial`` that also returns the snapshot, the plan, the motion and the rollout (for videos)."""
    say = status or (lambda msg: None)
    t_start = time.perf_counter()
    adapter = get_planner(planner)
    digest = scenario_digest(scenario)
    rng = streams(scenario.seed, trial)
    base: dict[str, Any] = dict(scenario=scenario.name, seed=scenario.seed, trial=trial, planner=adapter.name,
                object=scenario.object.name, scenario_digest=digest, completion=scenario.completion.method,
                oracle=scenario.completion.method == "oracle", disturbance=scenario.rollout.disturbance.kind,
                lift_threshold_mm=1000 * scenario.rollout.lift_threshold,
                slip_threshold_mm=1000 * scenario.rollout.slip_threshold)  # fmt: skip

    snap = take_snapshot(scenario, trial=trial, status=say)
    settled = snap.scene.object_pose()
    perception_s = float(sum(snap.timings.values()))
    say(f"planning with {adapter.name} on {len(snap.cloud.points)} points ({snap.cloud.method})")
    planned = adapter.plan(snap.cloud, rng.planner, approach_from=_approach_hint(scenario, snap.cloud.points))
    common: dict[str, Any] = dict(base, grasps_planned=len(planned.grasps), plan_ms=_r(planned.plan_ms, 2),
                  perception_s=_r(perception_s, 3))  # fmt: skip
    if not planned.grasps:
        result = TrialResult(
            **common,
            lifted=False,
            failure=FailureReason.NO_GRASP,
            detail=planned.reason,
            total_s=_r(time.perf_counter() - t_start, 3),
        )
        return TrialRun(result, snap, planned, None, None, settled)

    say("solving IK and checking paths")
    ik = ArmIK(snap.scene.model, scenario.rollout.ik)
    ik_ms = 0.0
    motion = None
    tried = 0
    failures: list[tuple[str, str]] = []
    for rank, g in enumerate(planned.grasps[: scenario.rollout.max_grasps]):
        tried += 1
        check = check_grasp(
            snap.scene, GraspTarget(g.pose, g.width, g.contacts, g.normals, rank, g.opening), scenario.rollout, ik
        )
        ik_ms += check.ik_ms
        if check.plan is not None:
            motion = check.plan
            break
        failures.append((check.failure or "ik", check.detail))
    if motion is None:
        kind = FailureReason.COLLISION if any(k == "collision" for k, _ in failures) else FailureReason.IK_UNREACHABLE
        detail = next(d for k, d in failures if (k == "collision") == (kind is FailureReason.COLLISION))
        result = TrialResult(
            **common,
            lifted=False,
            failure=kind,
            grasps_tried=tried,
            ik_ms=_r(ik_ms, 2),
            detail=f"none of the {tried} best grasps is executable; first: {detail}",
            total_s=_r(time.perf_counter() - t_start, 3),
        )
        return TrialRun(result, snap, planned, None, None, settled)

    preshape = motion.target.preshape(scenario.rollout)
    say(
        f"executing grasp {motion.target.rank} (width {1000 * motion.target.width:.1f} mm, "
        f"approaching {1000 * preshape:.1f} mm open)"
    )
    outcome = execute(snap.scene, motion, scenario.rollout)
    lifted, failure, detail, rise = _classify(outcome, scenario)
    closing = world_motion(outcome, "contact", "closed")
    pre = world_motion(outcome, "settled", "contact" if "contact" in outcome.phases else "closed")
    metrics: dict[str, Any] = {}
    for name, (a, b) in {"lift": ("closed", "lifted"), "hold": ("lifted", "held"),
                         "disturbance": ("held", "disturbed")}.items():  # fmt: skip
        s = slip(outcome, a, b)
        metrics[f"slip_{name}_mm"], metrics[f"slip_{name}_deg"] = (_r(s[0]), _r(s[1])) if s else (None, None)
    last = next((p for p in ("disturbed", "held", "lifted") if p in outcome.tcp), None)
    total = slip(outcome, "closed", last) if last else None
    rtf = outcome.sim_time / outcome.wall_time if outcome.wall_time > 0 else None
    result = TrialResult(
        **common,
        lifted=lifted,
        failure=failure,
        detail=detail,
        grasp_rank=motion.target.rank,
        grasps_tried=tried,
        lift_height_mm=_r(rise),
        pre_contact_displacement_mm=_r(pre[0]) if pre else None,
        closing_displacement_mm=_r(closing[0]) if closing else None,
        closing_rotation_deg=_r(closing[1]) if closing else None,
        slip_total_mm=_r(total[0]) if total else None,
        slip_total_deg=_r(total[1]) if total else None,
        contact_error_mm=_r(_contact_error(outcome, np.asarray(motion.target.contacts))),
        pad_force_n=_r(outcome.hold_force, 3),
        planned_width_mm=_r(1000 * motion.target.width, 3),
        preshape_width_mm=_r(1000 * preshape, 3),
        closed_width_mm=_r(1000 * outcome.closed_width, 3),
        ik_ms=_r(ik_ms, 2),
        sim_wall_s=_r(outcome.wall_time, 4),
        sim_time_s=_r(outcome.sim_time, 4),
        realtime_factor=_r(rtf, 2),
        total_s=_r(time.perf_counter() - t_start, 3),
        phases={k: [round(float(x), 6) for x in v] for k, v in outcome.phases.items()},
        **metrics,
    )
    return TrialRun(result, snap, planned, motion, outcome, settled)


def run_trial(
    scenario: Scenario,
    trial: int,
    *,
    planner: str = "quickgrasp",
    video: Path | None = None,
    picture: Path | None = None,
    picture_when: str = "always",
    status: Callable[[str], None] | None = None,
) -> TrialResult:
    """Run trial ``trial`` of ``scenario`` with ``planner``; with ``video``, also write an mp4 there, with
    ``picture`` a PNG of the grasp against the true surface (``sim.trials.grasp_figure``): for every trial
    (``picture_when="always"``) or only for one that does not lift and hold (``"failed"``).

    Raises:
        SimError: bad input (unknown planner, an unbuildable scene, an invisible object, an unknown
            ``picture_when``).
    """
    if picture_when not in PICTURE_WHEN:
        raise SimError(f"picture_when must be one of {', '.join(PICTURE_WHEN)}, got {picture_when!r}")
    run = run_trial_detailed(scenario, trial, planner=planner, status=status)
    if picture is not None and (picture_when == "always" or not run.result.ok):
        from sim.trials.grasp_figure import write_grasp_figure

        try:  # a picture that cannot be drawn or written must not cost the trial its result
            write_grasp_figure(run, Path(picture), streams(scenario.seed, trial).truth)
        except Exception as exc:  # noqa: BLE001 - disk, permissions, a plotting library's failure
            log.warning("trial %d: no grasp picture at %s: %s", trial, picture, exc)
    if video is not None:
        if run.snapshot is None:
            raise SimError("no scene to render")
        from sim.trials.video import write_trial_video

        write_trial_video(run, Path(video))
    return run.result


def run_batch_trial(
    scenario: Scenario,
    trial: int,
    *,
    planner: str = "quickgrasp",
    video: Path | None = None,
    picture: Path | None = None,
) -> TrialResult:
    """``run_trial`` as a batch runs it (``sim.trials.runner``'s default): the grasp picture only for a trial
    that does not lift and hold, so a batch of hundreds of trials draws the ones its report asks about."""
    return run_trial(scenario, trial, planner=planner, video=video, picture=picture, picture_when="failed")
