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

import os
from typing import TYPE_CHECKING

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from quickgrasp._lazy import lazy_exports  # noqa: E402  (after the GL backend is chosen; imports no mujoco)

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


__getattr__, __dir__ = lazy_exports(__name__, _PUBLIC, globals())

if TYPE_CHECKING:  # the same names, eagerly, for type checkers and IDEs (tests keep both lists equal)
    from sim.errors import AssetError as AssetError
    from sim.errors import ConfigError as ConfigError
    from sim.errors import OutputError as OutputError
    from sim.errors import ScenarioError as ScenarioError
    from sim.errors import SceneError as SceneError
    from sim.errors import SimError as SimError
    from sim.errors import SimTypeError as SimTypeError
    from sim.errors import UnstableError as UnstableError
    from sim.execution.stepping import settle as settle
    from sim.perception.camera import CameraRenderer as CameraRenderer
    from sim.perception.camera import Frame as Frame
    from sim.perception.camera import Intrinsics as Intrinsics
    from sim.perception.camera import backproject as backproject
    from sim.perception.camera import d455_intrinsics as d455_intrinsics
    from sim.perception.camera import object_mask as object_mask
    from sim.perception.camera import render as render
    from sim.perception.completion import CompletedCloud as CompletedCloud
    from sim.perception.completion import CompletionConfig as CompletionConfig
    from sim.perception.completion import complete as complete
    from sim.scenario import Scenario as Scenario
    from sim.scenario import load_scenario as load_scenario
    from sim.scenario import streams as streams
    from sim.trials.snapshot import Snapshot as Snapshot
    from sim.trials.snapshot import take_snapshot as take_snapshot
    from sim.trials.snapshot import write_snapshot as write_snapshot
    from sim.world.objects import ObjectSpec as ObjectSpec
    from sim.world.objects import SimObject as SimObject
    from sim.world.objects import make_object as make_object
    from sim.world.scene import CameraMount as CameraMount
    from sim.world.scene import Scene as Scene
    from sim.world.scene import SceneSpec as SceneSpec
    from sim.world.scene import build_scene as build_scene
