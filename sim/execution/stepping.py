"""Stepping the physics: settle an object at rest, detect a blown-up simulation, read the object's motion."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from sim import constants as C
from sim.errors import SceneError, UnstableError
from sim.world.scene import Scene

__all__ = [
    "REST_ANGULAR_SPEED",
    "REST_LINEAR_SPEED",
    "REST_WINDOW",
    "check_warnings",
    "object_speed",
    "settle",
    "unstable_reason",
]

# Rest test used by `settle`: object speed below these for REST_WINDOW seconds.
REST_LINEAR_SPEED = 2e-3  # m/s
REST_ANGULAR_SPEED = 2e-2  # rad/s
REST_WINDOW = 0.1  # s


def unstable_reason(model: mujoco.MjModel, data: mujoco.MjData) -> str | None:
    """Why the simulation is not trustworthy any more (a MuJoCo warning, non-finite state), or None."""
    raised = {
        name: int(data.warning[int(value)].number)
        for name, value in mujoco.mjtWarning.__members__.items()
        if name != "mjNWARNING" and data.warning[int(value)].number > 0
    }
    if raised:
        return f"MuJoCo raised warnings {raised} at t = {data.time:.3f} s"
    if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
        return f"the state became non-finite at t = {data.time:.3f} s"
    return None


def check_warnings(scene: Scene) -> None:
    """Raise UnstableError (a SceneError) naming any MuJoCo warning raised since the data was made."""
    reason = unstable_reason(scene.model, scene.data)
    if reason:
        raise UnstableError(
            f"{reason}. The simulation is unstable: check the object's size and mass, or lower SceneSpec.timestep."
        )


def object_speed(scene: Scene) -> tuple[float, float]:
    """(linear [m/s], angular [rad/s]) speed of the object's free joint."""
    dof = scene.model.jnt_dofadr[scene.model.joint(C.OBJECT_JOINT).id]
    qvel = scene.data.qvel[dof : dof + 6]
    return float(np.linalg.norm(qvel[:3])), float(np.linalg.norm(qvel[3:]))


def settle(scene: Scene, *, duration: float = 1.0) -> None:
    """Step the physics until the object has rested for 0.1 s, at most ``duration`` seconds.

    Rest: linear speed < 2 mm/s and angular speed < 0.02 rad/s. Raises UnstableError on a MuJoCo warning.
    """
    if duration <= 0:
        raise SceneError(f"settle duration must be positive [s], got {duration}.")
    model, data = scene.model, scene.data
    steps = int(math.ceil(duration / model.opt.timestep))
    window = int(math.ceil(REST_WINDOW / model.opt.timestep))
    quiet = 0
    for _ in range(steps):
        mujoco.mj_step(model, data)
        lin, ang = object_speed(scene)
        quiet = quiet + 1 if (lin < REST_LINEAR_SPEED and ang < REST_ANGULAR_SPEED) else 0
        if quiet >= window:
            break
    check_warnings(scene)
