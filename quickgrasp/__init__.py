"""QuickGrasp: deterministic antipodal grasp planning on point clouds.

The public names below are imported on first use, so ``import quickgrasp`` (and a CLI call such as
``quickgrasp --version``) does not pay for NumPy and SciPy until a command needs them.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_PUBLIC = {
    "Cloud": "quickgrasp.cloud",
    "prepare_cloud": "quickgrasp.cloud",
    "PlannerConfig": "quickgrasp.config",
    "load_config": "quickgrasp.config",
    "ConfigError": "quickgrasp.errors",
    "InputError": "quickgrasp.errors",
    "QuickGraspError": "quickgrasp.errors",
    "GRIPPERS": "quickgrasp.gripper",
    "ROBOTIQ_2F85": "quickgrasp.gripper",
    "ROBOTIQ_3F_PINCH": "quickgrasp.gripper",
    "GripperSpec": "quickgrasp.gripper",
    "get_gripper": "quickgrasp.gripper",
    "CloudFile": "quickgrasp.io",
    "load_cloud": "quickgrasp.io",
    "save_ply": "quickgrasp.io",
    "PlanDetails": "quickgrasp.planner",
    "plan": "quickgrasp.planner",
    "plan_with_details": "quickgrasp.planner",
    "Cause": "quickgrasp.result",
    "Grasp": "quickgrasp.result",
    "GraspPlan": "quickgrasp.result",
    "Grasps": "quickgrasp.result",
    "Status": "quickgrasp.result",
    "Patches": "quickgrasp.segment",
    "soft_region_growing": "quickgrasp.segment",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'quickgrasp' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
