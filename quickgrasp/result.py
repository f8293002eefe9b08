"""Planner results: a ranked set of grasps as arrays, with a status, reasons and timings."""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Status", "Cause", "Grasp", "Grasps", "GraspPlan"]


class Status(str, enum.Enum):
    """Outcome of :func:`quickgrasp.plan`."""

    OK = "ok"
    NO_GRASP = "no_grasp"


class Cause(str, enum.Enum):
    """Machine-readable reason for ``Status.NO_GRASP`` (``GraspPlan.cause``; JSON ``cause``).

    ``one_sided``: only one side of the object was observed (complete the cloud or add a view);
    ``too_few_patches``: segmentation found fewer than two planar patches;
    ``too_wide``: the object is wider than the opening everywhere;
    ``no_patch_pair``: no anti-parallel, facing, overlapping patch pair fits the gripper;
    ``friction_cone``: candidate contact lines all leave a friction cone;
    ``collision``: the gripper hits the cloud at every approach of every candidate;
    ``support_plane``: every approach dips below the support plane.
    """

    ONE_SIDED = "one_sided"
    TOO_FEW_PATCHES = "too_few_patches"
    TOO_WIDE = "too_wide"
    NO_PATCH_PAIR = "no_patch_pair"
    FRICTION_CONE = "friction_cone"
    COLLISION = "collision"
    SUPPORT_PLANE = "support_plane"


@dataclass(frozen=True)
class Grasps:
    """M ranked grasps (best first), all in the cloud's frame.

    Attributes:
        contacts: (M, k, 3) float64 contact points [m]; k = 2 (finger 1, finger 2) or
            3 for the pinch (finger A, then B and C side by side).
        normals: (M, k, 3) float64 unit surface normals pointing INTO the object.
        widths: (M,) float64 distance between the two contact surfaces along the closing axis [m].
        poses: (M, 4, 4) float64 ``T_cloud_tcp``: TCP midway between the fingertips,
            x = closing axis (finger 1 -> finger 2), z = approach (palm -> object).
        costs: (M,) float64 stability cost (lower is better; see ``PlannerConfig.cost``).
        scores: (M,) float64 the ranking key: the cost plus the confidence, friction-cone
            alignment and predicted-loss penalties, the latter with the input points' fine
            relief (:func:`quickgrasp.planner.fine_loss`), on a support plane the lift term
            (``PlannerConfig.gravity_weight``), and the cost of a width near the widest the
            gripper takes (:func:`quickgrasp.planner.opening_cost`); non-decreasing with rank up to
            ``stats["rank_tolerance"]``, within which a geometric tie-break orders them; a
            pinch whose three contacts are not force closure is moved after those that are.
        residuals: (M, 6) float64 per-axis residuals (+x, -x, +y, -y, +z, -z) in [0, 1].
        closure: force-closure flags per test, each (M,) bool: ``nguyen``, ``hull``, ``svd``.
        confidence: (M,) float64 mean reconstruction confidence at the contacts, in [0, 1].
        patches: (M, 2) int64 indices of the patch pair each grasp came from (-1: a level
            pair's far contact on a fragment smaller than a patch).
        openings: (M,) float64 pad-to-pad opening the fingers approach with [m]
            (``GripperSpec.approach_opening`` of ``widths``: the width plus the pre-shape clearance,
            wider where the contacts' confidence is below 1; the gripper's ``max_opening`` when it
            approaches fully open). The pose search checked the fingers at that clearance from the
            contacts it found; on a wall thinner than a voxel the returned contacts then move out to
            its outer face (up to a few mm), and the opening and the TCP move with them.
    """

    contacts: np.ndarray
    normals: np.ndarray
    widths: np.ndarray
    poses: np.ndarray
    costs: np.ndarray
    scores: np.ndarray
    residuals: np.ndarray
    closure: dict[str, np.ndarray]
    confidence: np.ndarray
    patches: np.ndarray
    openings: np.ndarray

    def __len__(self) -> int:
        return int(self.widths.shape[0])

    @staticmethod
    def empty(k: int = 2) -> Grasps:
        """No grasps (shapes kept, M = 0)."""
        return Grasps(
            contacts=np.zeros((0, k, 3)),
            normals=np.zeros((0, k, 3)),
            widths=np.zeros(0),
            poses=np.zeros((0, 4, 4)),
            costs=np.zeros(0),
            scores=np.zeros(0),
            residuals=np.zeros((0, 6)),
            closure={"nguyen": np.zeros(0, bool), "hull": np.zeros(0, bool), "svd": np.zeros(0, bool)},
            confidence=np.zeros(0),
            patches=np.zeros((0, 2), dtype=np.int64),
            openings=np.zeros(0),
        )


@dataclass(frozen=True)
class Grasp:
    """One ranked grasp (a row of :class:`Grasps`), cloud frame.

    Attributes:
        contacts: (k, 3) float64 contact points [m], k = 2 (3 for the pinch).
        normals: (k, 3) float64 inward unit surface normals at the contacts.
        width: opening between the first two contacts [m].
        pose: (4, 4) float64 TCP pose (x closing axis, z approach).
        cost: the stability cost; score: the ranking key (cost plus penalties).
        residuals: (6,) float64 per-axis residuals of the cost.
        force_closure: test name -> passed.
        confidence: belief in the surface around the contacts (1 = observed).
        patches: (2,) int64 the two patches the contacts lie on.
        opening: pad-to-pad opening the fingers approach with [m] (see ``Grasps.openings``).
    """

    contacts: np.ndarray
    normals: np.ndarray
    width: float
    pose: np.ndarray
    cost: float
    score: float
    residuals: np.ndarray
    force_closure: dict[str, bool]
    confidence: float
    patches: np.ndarray
    opening: float

    def to_dict(self, rank: int) -> dict[str, Any]:
        """JSON-ready dict (plain lists and floats), as ``GraspPlan.to_json`` writes it."""
        return {
            "rank": rank,
            "contacts": self.contacts.tolist(),
            "normals": self.normals.tolist(),
            "width": self.width,
            "pose": self.pose.tolist(),
            "cost": self.cost,
            "score": self.score,
            "residuals": self.residuals.tolist(),
            "force_closure": self.force_closure,
            "confidence": self.confidence,
            "patches": [int(x) for x in self.patches],
            "opening": self.opening,
        }


@dataclass(frozen=True)
class GraspPlan:
    """What :func:`quickgrasp.plan` returns.

    Attributes:
        status: ``Status.OK`` with at least one grasp, else ``Status.NO_GRASP``.
        reason: one sentence: why there is no grasp, or a summary of the best one.
        grasps: the ranked grasps (empty when no grasp).
        rejections: how many candidates each filter removed (name -> count).
        timing_ms: per-stage wall times and ``total`` (the whole call) [ms].
        stats: counts (points in / after downsampling, patches, pairs, candidates),
            the voxel size used, the centre of mass and the contact model and cost used.
        gripper: the gripper preset's name.
        cause: why there is no grasp, as a :class:`Cause` (None when ``status`` is OK).
    """

    status: Status
    reason: str
    grasps: Grasps
    rejections: dict[str, int] = field(default_factory=dict)
    timing_ms: dict[str, float] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)
    gripper: str = ""
    cause: Cause | None = None

    @property
    def ok(self) -> bool:
        return self.status is Status.OK

    @property
    def best(self) -> Grasp | None:
        """The top grasp, or None."""
        return self.grasp(0) if len(self.grasps) else None

    def grasp(self, i: int) -> Grasp:
        """Grasp ``i`` of the ranking (0 = best)."""
        g = self.grasps
        return Grasp(
            contacts=g.contacts[i],
            normals=g.normals[i],
            width=float(g.widths[i]),
            pose=g.poses[i],
            cost=float(g.costs[i]),
            score=float(g.scores[i]),
            residuals=g.residuals[i],
            force_closure={k: bool(v[i]) for k, v in g.closure.items()},
            confidence=float(g.confidence[i]),
            patches=g.patches[i],
            opening=float(g.openings[i]),
        )

    def to_dict(self, *, timings: bool = True) -> dict[str, Any]:
        """JSON-ready dict. Floats keep full precision, so identical plans give identical JSON."""
        grasps = [self.grasp(i).to_dict(i) for i in range(len(self.grasps))]
        out: dict[str, Any] = {
            "status": self.status.value,
            "reason": self.reason,
            "cause": None if self.cause is None else self.cause.value,
            "gripper": self.gripper,
            "grasps": grasps,
            "rejections": dict(self.rejections),
            "stats": _jsonable(self.stats),
        }
        if timings:
            out["timing_ms"] = dict(self.timing_ms)
        return out

    def to_json(self, *, timings: bool = True, indent: int | None = 2) -> str:
        """The plan as JSON text (``timings=False`` for byte-identical comparisons across runs)."""
        # Standard JSON only: a NaN or infinity would be written as the non-standard
        # tokens NaN/Infinity, which strict parsers reject; it is a bug, so it raises.
        return json.dumps(self.to_dict(timings=timings), indent=indent, allow_nan=False)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
