"""QuickGrasp testbed: MuJoCo scenes, a virtual D455, and grasp trials."""

from sim.camera import CameraRenderer, Frame, Intrinsics, backproject, d455_intrinsics, object_mask, render
from sim.completion import CompletedCloud, CompletionConfig, complete
from sim.errors import AssetError, SceneError, SimError
from sim.objects import ObjectSpec, SimObject, make_object
from sim.scenario import Scenario, load_scenario, streams
from sim.scene import CameraMount, Scene, SceneSpec, build_scene, settle
from sim.snapshot import Snapshot, take_snapshot, write_snapshot

__all__ = [
    "AssetError",
    "CameraMount",
    "CameraRenderer",
    "CompletedCloud",
    "CompletionConfig",
    "Frame",
    "Intrinsics",
    "ObjectSpec",
    "Scenario",
    "Scene",
    "SceneError",
    "SceneSpec",
    "SimError",
    "SimObject",
    "Snapshot",
    "backproject",
    "build_scene",
    "complete",
    "d455_intrinsics",
    "load_scenario",
    "make_object",
    "object_mask",
    "render",
    "settle",
    "streams",
    "take_snapshot",
    "write_snapshot",
]
