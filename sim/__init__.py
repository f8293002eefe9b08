"""QuickGrasp testbed: MuJoCo scenes, a virtual D455, and grasp trials executed in physics.

The package is laid out by stage (each imports only the ones above it):

* ``sim.world``      builds the MjModel: table, UR5e + 2F-85, objects, CoACD hulls, YCB;
* ``sim.perception`` the D455 camera model and renderer, depth noise, cloud completion;
* ``sim.execution``  the planner-gripper contract, IK, motion, rollout and metrics (never renders);
* ``sim.trials``     one trial end to end (the only code that calls a planner), results, video.

Rendering is headless by default: unless ``MUJOCO_GL`` is already set, importing ``sim`` selects
OSMesa (CPU, no display) before MuJoCo is imported anywhere. Export ``MUJOCO_GL=egl`` or ``glfw`` to
choose another backend. The public names below are imported lazily, on first use.
"""

from __future__ import annotations

import importlib
import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

_PUBLIC = {
    "AssetError": "sim.errors",
    "ConfigError": "sim.errors",
    "OutputError": "sim.errors",
    "SceneError": "sim.errors",
    "ScenarioError": "sim.errors",
    "SimError": "sim.errors",
    "SimTypeError": "sim.errors",
    "UnstableError": "sim.errors",
    "CameraMount": "sim.world.scene",
    "Scene": "sim.world.scene",
    "SceneSpec": "sim.world.scene",
    "build_scene": "sim.world.scene",
    "ObjectSpec": "sim.world.objects",
    "SimObject": "sim.world.objects",
    "make_object": "sim.world.objects",
    "CameraRenderer": "sim.perception.camera",
    "Frame": "sim.perception.camera",
    "Intrinsics": "sim.perception.camera",
    "backproject": "sim.perception.camera",
    "d455_intrinsics": "sim.perception.camera",
    "object_mask": "sim.perception.camera",
    "render": "sim.perception.camera",
    "CompletedCloud": "sim.perception.completion",
    "CompletionConfig": "sim.perception.completion",
    "complete": "sim.perception.completion",
    "settle": "sim.execution.stepping",
    "Scenario": "sim.scenario",
    "load_scenario": "sim.scenario",
    "streams": "sim.scenario",
    "Snapshot": "sim.trials.snapshot",
    "take_snapshot": "sim.trials.snapshot",
    "write_snapshot": "sim.trials.snapshot",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'sim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
