"""Differential IK for the UR5e with mink (daqp): pinch-site frame task, posture, joint and collision limits.

Only the six arm joints move: the gripper's linkage and the object's free joint are frozen as equality
constraints, so the solution is the arm problem with those DOFs deleted. A target counts as reached when
the pinch site is within ``IKConfig.position_tol`` and ``IKConfig.rotation_tol_deg`` of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from sim import constants as C
from sim.errors import ConfigError
from sim.transforms import matrix_to_pose, rotation_angle

__all__ = ["IKConfig", "IKSolution", "ArmIK", "robot_geoms", "STALL_WINDOW"]

# Iterations over which the error must fall by at least 0.1 mm or 0.05 deg, else the solve stops.
STALL_WINDOW = 30


@dataclass(frozen=True)
class IKConfig:
    """IK settings. Lengths [m], angles [deg], rates [rad/s].

    position_tol, rotation_tol_deg: convergence tolerance on the pinch site.
    max_iterations: integration steps per target before it is declared unreachable.
    step: integration time step of the differential IK [s].
    posture_cost: weight pulling the arm toward ``home`` (resolves the redundancy around the approach).
    damping: Levenberg-Marquardt damping of the QP.
    velocity_limit: per-joint speed bound of the IK integration [rad/s] (UR5e: 180 deg/s).
    table_clearance: the arm and gripper keep at least this far from the table and pedestal [m].
    """

    position_tol: float = 1e-3
    rotation_tol_deg: float = 1.0
    max_iterations: int = 400
    step: float = 0.05
    posture_cost: float = 1e-3
    damping: float = 1e-4
    velocity_limit: float = math.pi
    table_clearance: float = 0.005

    def __post_init__(self) -> None:
        for name in ("position_tol", "rotation_tol_deg", "step", "velocity_limit"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"IKConfig.{name} must be a positive number, got {value!r}")
        if not 1 <= int(self.max_iterations) <= 100_000:
            raise ConfigError(f"IKConfig.max_iterations must be in [1, 100000], got {self.max_iterations!r}")


@dataclass(frozen=True)
class IKSolution:
    """q: (6,) arm joint angles [rad]; converged: within tolerance; errors at the end; iterations used."""

    q: np.ndarray
    converged: bool
    position_error: float
    rotation_error_deg: float
    iterations: int


def robot_geoms(model: mujoco.MjModel, *, include_base: bool = False) -> list[int]:
    """Colliding geoms of the arm and gripper (the arm's base, bolted to the pedestal, left out)."""
    bodies = set(C.ARM_BODIES) - (set() if include_base else {C.ARM_BASE_BODY, "shoulder_link"})
    out = []
    for g in range(model.ngeom):
        if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            continue
        name = model.body(model.geom_bodyid[g]).name
        if name in bodies or name.startswith(C.GRIPPER_PREFIX):
            out.append(g)
    return out


class ArmIK:
    """mink IK on a scene model. Reuse one per model: building the limits is the expensive part."""

    def __init__(self, model: mujoco.MjModel, config: IKConfig = IKConfig()) -> None:
        self.model = model
        self.config = config
        self.configuration = mink.Configuration(model)
        self.arm_qpos = np.array([model.jnt_qposadr[model.joint(j).id] for j in C.ARM_JOINTS])
        arm_dofs = {int(model.jnt_dofadr[model.joint(j).id]) for j in C.ARM_JOINTS}
        frozen = [d for d in range(model.nv) if d not in arm_dofs]
        # Frozen limited joints (the gripper linkage) are clipped into their ranges for the IK's copy of the
        # state: a linkage resting a hair past a limit would make the frozen-DOF QP infeasible.
        limited = [
            j
            for j in range(model.njnt)
            if model.jnt_limited[j] and model.jnt_type[j] in (2, 3) and int(model.jnt_dofadr[j]) not in arm_dofs
        ]
        self._clip_adr = np.array([model.jnt_qposadr[j] for j in limited], dtype=int)
        self._clip_lo = np.array([model.jnt_range[j][0] for j in limited])
        self._clip_hi = np.array([model.jnt_range[j][1] for j in limited])
        self.frame = mink.FrameTask(C.PINCH_SITE, "site", position_cost=1.0, orientation_cost=0.5, lm_damping=1e-3)
        self.posture = mink.PostureTask(model, cost=config.posture_cost)
        self.constraints = [mink.DofFreezingTask(model, dof_indices=frozen)]
        table = [model.geom(C.TABLE_GEOM).id, model.geom(C.PEDESTAL_GEOM).id, model.geom(C.FLOOR_GEOM).id]
        self.limits = [
            mink.ConfigurationLimit(model),
            mink.VelocityLimit(model, {j: config.velocity_limit for j in C.ARM_JOINTS}),
            mink.CollisionAvoidanceLimit(
                model,
                geom_pairs=[(robot_geoms(model), table)],
                minimum_distance_from_collisions=config.table_clearance,
                collision_detection_distance=0.03,
            ),
        ]

    def error(self, T_target: np.ndarray) -> tuple[float, float]:
        """(position [m], rotation [deg]) error of the pinch site from ``T_target`` at the current q."""
        data = self.configuration.data
        site = self.model.site(C.PINCH_SITE).id
        R = data.site_xmat[site].reshape(3, 3)
        dp = float(np.linalg.norm(data.site_xpos[site] - T_target[:3, 3]))
        return dp, math.degrees(rotation_angle(R.T @ T_target[:3, :3]))

    def solve(self, T_target: np.ndarray, q_full: np.ndarray, *, posture: np.ndarray | None = None) -> IKSolution:
        """Drive the pinch site to ``T_target`` ((4, 4) world) starting from the full-model ``q_full``.

        posture: (nq,) the posture task's target (default: ``q_full``, i.e. stay near the start).
        """
        cfg = self.config
        T = np.asarray(T_target, dtype=np.float64).reshape(4, 4)
        q0 = np.array(q_full, dtype=np.float64)
        q0[self._clip_adr] = np.clip(q0[self._clip_adr], self._clip_lo, self._clip_hi)
        self.configuration.update(q0)
        pose = matrix_to_pose(T)
        self.frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(pose[3:]), pose[:3]))
        self.posture.set_target(np.array(posture if posture is not None else q_full, dtype=np.float64))
        dp, dr = self.error(T)
        it = 0
        history: list[tuple[float, float]] = []
        while it < cfg.max_iterations and not (dp <= cfg.position_tol and dr <= cfg.rotation_tol_deg):
            vel = mink.solve_ik(
                self.configuration,
                [self.frame, self.posture],
                cfg.step,
                "daqp",
                damping=cfg.damping,
                limits=self.limits,
                constraints=self.constraints,
            )
            self.configuration.integrate_inplace(vel, cfg.step)
            dp, dr = self.error(T)
            it += 1
            history.append((dp, dr))
            # Stalled: no real progress over the last STALL_WINDOW iterations (a target beyond reach, or one
            # the limits fence off). Stop early instead of spending the whole iteration budget.
            if len(history) > STALL_WINDOW:
                p0, r0 = history[-STALL_WINDOW - 1]
                if p0 - dp < 1e-4 and r0 - dr < 0.05:
                    break
        q = self.configuration.q[self.arm_qpos].copy()
        return IKSolution(q, bool(dp <= cfg.position_tol and dr <= cfg.rotation_tol_deg), dp, dr, it)

    def full_q(self, q_full: np.ndarray, q_arm: np.ndarray) -> np.ndarray:
        """``q_full`` with the arm joints replaced by ``q_arm``."""
        out = np.array(q_full, dtype=np.float64)
        out[self.arm_qpos] = q_arm
        return out
