"""QuickGrasp: deterministic antipodal grasp planning on point clouds.

The public names below are imported on first use, so ``import quickgrasp`` (and a CLI call such as
``quickgrasp --version``) does not pay for NumPy and SciPy until a command needs them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from quickgrasp._lazy import lazy_exports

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
    "load_gripper": "quickgrasp.gripper",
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
    "SceneObject": "quickgrasp.scene",
    "extract_object": "quickgrasp.scene",
    "Patches": "quickgrasp.segment",
    "soft_region_growing": "quickgrasp.segment",
}

__all__ = sorted(_PUBLIC)


__getattr__, __dir__ = lazy_exports(__name__, _PUBLIC, globals())

if TYPE_CHECKING:  # the same names, eagerly, for type checkers and IDEs (tests keep both lists equal)
    from quickgrasp.cloud import Cloud as Cloud
    from quickgrasp.cloud import prepare_cloud as prepare_cloud
    from quickgrasp.config import PlannerConfig as PlannerConfig
    from quickgrasp.config import load_config as load_config
    from quickgrasp.errors import ConfigError as ConfigError
    from quickgrasp.errors import InputError as InputError
    from quickgrasp.errors import QuickGraspError as QuickGraspError
    from quickgrasp.gripper import GRIPPERS as GRIPPERS
    from quickgrasp.gripper import ROBOTIQ_2F85 as ROBOTIQ_2F85
    from quickgrasp.gripper import ROBOTIQ_3F_PINCH as ROBOTIQ_3F_PINCH
    from quickgrasp.gripper import GripperSpec as GripperSpec
    from quickgrasp.gripper import get_gripper as get_gripper
    from quickgrasp.gripper import load_gripper as load_gripper
    from quickgrasp.io import CloudFile as CloudFile
    from quickgrasp.io import load_cloud as load_cloud
    from quickgrasp.io import save_ply as save_ply
    from quickgrasp.planner import PlanDetails as PlanDetails
    from quickgrasp.planner import plan as plan
    from quickgrasp.planner import plan_with_details as plan_with_details
    from quickgrasp.result import Cause as Cause
    from quickgrasp.result import Grasp as Grasp
    from quickgrasp.result import GraspPlan as GraspPlan
    from quickgrasp.result import Grasps as Grasps
    from quickgrasp.result import Status as Status
    from quickgrasp.scene import SceneObject as SceneObject
    from quickgrasp.scene import extract_object as extract_object
    from quickgrasp.segment import Patches as Patches
    from quickgrasp.segment import soft_region_growing as soft_region_growing
