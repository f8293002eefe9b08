"""The outcome of one grasp trial: a frozen ``TrialResult`` with a lossless JSON round trip.

Units are in the field names where they are not SI: ``_mm``, ``_deg``, ``_ms``; the rest are
metres, seconds and newtons. A metric that does not apply to a trial (no grasp was executed, the
object was never touched) is ``None``, never NaN, so every line is strict JSON.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from dataclasses import dataclass, field
from typing import Any

from sim.errors import SimError

__all__ = ["FailureReason", "TrialResult", "RESULT_VERSION"]

RESULT_VERSION = 1


class FailureReason(str, enum.Enum):
    """Why a trial did not lift and hold its object (``None`` on the result when it did)."""

    NO_GRASP = "no_grasp"  # the planner returned no grasp (its reason is in ``detail``)
    IK_UNREACHABLE = "ik_unreachable"  # no ranked grasp had a converged IK for pre-grasp, grasp and lift
    COLLISION = "collision"  # every reachable grasp's path hit the table (or the object before closing)
    MISSED = "missed"  # the fingers closed on nothing (or on one side only)
    DROPPED = "dropped"  # the object was held at first but fell, or was never lifted off the table
    SLIPPED = "slipped"  # still held, but it moved in the gripper more than the slip threshold
    SIM_UNSTABLE = "sim_unstable"  # MuJoCo warned or the state went non-finite
    ERROR = "error"  # the trial raised (batches record it and go on)
    TIMEOUT = "timeout"  # the trial ran past the batch's time limit
    CRASHED = "crashed"  # the worker process died while running the trial


@dataclass(frozen=True)
class TrialResult:
    """Everything one trial measured. See the module docstring for units and ``None``.

    Identity: ``scenario`` (name), ``scenario_digest`` (sha256 of the resolved scenario), ``seed``
    (the root seed), ``trial`` (the index selecting the random streams), ``planner``, ``completion``
    (the scenario's completion method; ``oracle`` is true when the planner saw ground truth),
    ``object``.

    Outcome: ``lifted`` (object >= ``lift_threshold_mm`` above its start *and* between both pads at the
    end of the hold and disturbance), ``failure`` (None when lifted and within the slip threshold),
    ``detail`` (one sentence), ``grasp_rank`` (which ranked grasp was executed), ``grasps_tried``
    (how many were checked for IK/collision), ``grasps_planned``.

    Physics: ``lift_height_mm`` (object rise at the end), ``pre_contact_displacement_mm`` (object
    motion before the pads touched it: the approach pushed it), ``closing_displacement_mm`` /
    ``closing_rotation_deg`` (object motion in the world from first pad contact to fully closed),
    ``slip_lift_*``, ``slip_hold_*``, ``slip_disturbance_*`` (object motion in the TCP frame during
    each phase) and ``slip_total_*`` (closed to end), ``contact_error_mm`` (mean distance between the
    planned contacts, carried with the object, and the pads' contact points at closure),
    ``pad_force_n`` (mean total normal force of the pads on the object during the hold),
    ``planned_width_mm``, ``preshape_width_mm`` (the pad-to-pad opening the fingers approached with:
    wider than planned where the planner doubted a contact), ``closed_width_mm``.

    Cost: ``plan_ms``, ``ik_ms``, ``perception_s`` (scene build, settle, render, completion),
    ``sim_wall_s`` (wall time of the rollout's physics), ``sim_time_s`` (simulated time),
    ``realtime_factor`` (sim_time_s / sim_wall_s), ``total_s``.

    ``phases`` maps each phase boundary ("settled", "pregrasp", "grasp", "contact", "closed",
    "lifted", "held", "disturbed") to the object's world pose (x, y, z, qw, qx, qy, qz) there;
    ``extra`` holds anything else a planner or a scenario wants recorded.
    """

    scenario: str
    seed: int
    trial: int
    planner: str
    object: str
    lifted: bool
    failure: FailureReason | None
    detail: str
    scenario_digest: str = ""
    completion: str = ""
    oracle: bool = False
    grasp_rank: int | None = None
    grasps_tried: int = 0
    grasps_planned: int = 0
    disturbance: str = "none"
    lift_threshold_mm: float = 100.0
    slip_threshold_mm: float = 10.0
    lift_height_mm: float | None = None
    pre_contact_displacement_mm: float | None = None
    closing_displacement_mm: float | None = None
    closing_rotation_deg: float | None = None
    slip_lift_mm: float | None = None
    slip_lift_deg: float | None = None
    slip_hold_mm: float | None = None
    slip_hold_deg: float | None = None
    slip_disturbance_mm: float | None = None
    slip_disturbance_deg: float | None = None
    slip_total_mm: float | None = None
    slip_total_deg: float | None = None
    contact_error_mm: float | None = None
    pad_force_n: float | None = None
    planned_width_mm: float | None = None
    preshape_width_mm: float | None = None
    closed_width_mm: float | None = None
    plan_ms: float | None = None
    ik_ms: float | None = None
    perception_s: float | None = None
    sim_wall_s: float | None = None
    sim_time_s: float | None = None
    realtime_factor: float | None = None
    total_s: float | None = None
    phases: dict[str, list[float]] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    version: int = RESULT_VERSION

    def __post_init__(self) -> None:
        if self.failure is not None and not isinstance(self.failure, FailureReason):
            object.__setattr__(self, "failure", FailureReason(self.failure))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise SimError(f"TrialResult.{f.name} is {value}; a metric that does not apply must be None")

    @property
    def ok(self) -> bool:
        """Lifted, held and within the slip threshold."""
        return self.lifted and self.failure is None

    @property
    def key(self) -> tuple[str, str, int, int]:
        """What identifies the trial in a results store: (scenario digest, planner, seed, trial)."""
        return (self.scenario_digest, self.planner, self.seed, self.trial)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (the failure as its string value)."""
        out = dataclasses.asdict(self)
        out["failure"] = self.failure.value if self.failure is not None else None
        return out

    def to_json(self) -> str:
        """One line of strict JSON (no NaN), keys in field order."""
        return json.dumps(self.to_dict(), allow_nan=False, separators=(",", ":"))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrialResult:
        """Inverse of ``to_dict``; unknown keys are an error naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise SimError(f"TrialResult has no field(s) {', '.join(unknown)}; was it written by a newer version?")
        return cls(**data)

    @classmethod
    def from_json(cls, line: str) -> TrialResult:
        """Inverse of ``to_json``."""
        return cls.from_dict(json.loads(line))
