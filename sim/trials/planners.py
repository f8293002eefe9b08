"""Planner adapters: every planner a trial can use, behind one small interface.

A planner takes the cloud the scenario's completion produced (world frame, with per-point confidence)
and returns ranked grasps in the world: TCP pose (x closing, z approach), width and contacts. Add a
planner by writing a class with ``name`` and ``plan`` and registering it in ``PLANNERS``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.errors import ScenarioError
from sim.perception.completion import CompletedCloud

__all__ = ["PlannedGrasp", "PlannerOutput", "Planner", "QuickGraspPlanner", "SamplerPlanner", "PLANNERS", "get_planner"]

GRIPPER = "2f85"  # the testbed's gripper is the Robotiq 2F-85


@dataclass(frozen=True)
class PlannedGrasp:
    """One ranked grasp, world frame: pose (4, 4) T_world_tcp, width [m], contacts and inward normals (k, 3),
    its score, and the pad-to-pad opening [m] the fingers approach with: QuickGrasp's ``Grasps.openings``,
    or the sampler's width + 12 mm (it checks its hands fully open); fully open in the planners' model is
    the testbed's 85.16 mm (:func:`_fully_open`)."""

    pose: np.ndarray
    width: float
    contacts: np.ndarray
    normals: np.ndarray
    score: float
    opening: float


@dataclass(frozen=True)
class PlannerOutput:
    """Ranked grasps (best first), the planner's one-sentence reason, its wall time [ms] and counts."""

    grasps: tuple[PlannedGrasp, ...]
    reason: str
    plan_ms: float
    stats: dict


def _fully_open(opening: float, max_opening: float) -> float:
    """``opening`` [m] as the testbed drives it: the planners' 2F-85 opens at most ``max_opening`` (85 mm,
    the datasheet's stroke), the Menagerie model fully open measures 85.16 mm
    (``sim.execution.gripper.MAX_OPENING``); a grasp that approaches fully open does so here too."""
    from sim.execution.gripper import MAX_OPENING

    return MAX_OPENING if opening >= max_opening else opening


class Planner(Protocol):
    """What a trial needs from a planner."""

    name: str

    def plan(
        self, cloud: CompletedCloud, rng: np.random.Generator, *, approach_from: np.ndarray | None = None
    ) -> PlannerOutput:
        """Ranked grasps on ``cloud``; ``rng`` is the trial's planner stream (deterministic planners ignore it).

        approach_from: (3,) unit direction from the robot toward the object, world: a reachability hint
        (grasps approached along it are the ones an arm standing there can reach); a planner may rank by it.
        """
        ...


class QuickGraspPlanner:
    """QuickGrasp (``quickgrasp.plan``): deterministic, the table as the support plane, confidence-aware."""

    name = "quickgrasp"

    def plan(
        self, cloud: CompletedCloud, rng: np.random.Generator, *, approach_from: np.ndarray | None = None
    ) -> PlannerOutput:
        import quickgrasp
        from quickgrasp.gripper import get_gripper

        config = quickgrasp.PlannerConfig(approach_from=None if approach_from is None else tuple(approach_from))
        t0 = time.perf_counter()
        result = quickgrasp.plan(cloud.points, gripper=GRIPPER, confidence=cloud.confidence, config=config)
        ms = 1000 * (time.perf_counter() - t0)
        g = result.grasps
        top = get_gripper(GRIPPER).max_opening
        grasps = tuple(
            PlannedGrasp(
                g.poses[i], float(g.widths[i]), g.contacts[i], g.normals[i], float(g.scores[i]),
                _fully_open(float(g.openings[i]), top),
            )
            for i in range(len(g))
        )  # fmt: skip
        return PlannerOutput(grasps, result.reason, ms, {"rejections": dict(result.rejections)})


class SamplerPlanner:
    """The GPD-style geometric sampler (``quickgrasp.baselines.sample_grasps``), seeded from the trial."""

    name = "sampler"

    def plan(
        self, cloud: CompletedCloud, rng: np.random.Generator, *, approach_from: np.ndarray | None = None
    ) -> PlannerOutput:
        from quickgrasp.baselines import sample_grasps
        from quickgrasp.gripper import get_gripper

        t0 = time.perf_counter()
        result = sample_grasps(cloud.points, rng=rng, gripper=GRIPPER)
        ms = 1000 * (time.perf_counter() - t0)
        g = result.grasps
        order = np.arange(len(g))  # already ranked: antipodal hands first, then by antipodal score
        if approach_from is not None and len(g):
            # GPD's approach-direction filter, as a ranking: hands whose approach has a component along the
            # robot's direction go first, the sampler's own order kept within each group.
            toward = g.poses[:, :3, 2] @ np.asarray(approach_from, dtype=float) > 0
            order = np.concatenate([order[toward], order[~toward]])
        # The sampler checks its hands fully open; they approach pre-closed as QuickGrasp's do on observed
        # surface (narrower than what it checked).
        spec = get_gripper(GRIPPER)
        grasps = tuple(
            PlannedGrasp(
                g.poses[i], float(g.widths[i]), g.contacts[i], g.normals[i], float(g.scores[i]),
                _fully_open(spec.approach_opening(float(g.widths[i])), spec.max_opening),
            )
            for i in order
        )  # fmt: skip
        reason = (
            f"{len(g)} sampled hands, {int(np.sum(g.antipodal))} antipodal"
            if len(g)
            else "no sampled hand survived the collision and closing-region tests"
        )
        return PlannerOutput(grasps, reason, ms, dict(result.stats))


PLANNERS: dict[str, type] = {"quickgrasp": QuickGraspPlanner, "sampler": SamplerPlanner}


def get_planner(name: str) -> Planner:
    """The planner registered as ``name``; ScenarioError naming the choices otherwise."""
    try:
        return PLANNERS[name]()
    except KeyError:
        raise ScenarioError(f"planner {name!r} is unknown; choose one of {', '.join(PLANNERS)}") from None
