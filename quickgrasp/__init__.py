"""QuickGrasp: deterministic antipodal grasp planning on point clouds."""

from quickgrasp.cloud import Cloud, prepare_cloud
from quickgrasp.config import PlannerConfig, load_config
from quickgrasp.errors import ConfigError, InputError, QuickGraspError
from quickgrasp.gripper import GRIPPERS, ROBOTIQ_2F85, ROBOTIQ_3F_PINCH, GripperSpec, get_gripper
from quickgrasp.io import CloudFile, load_cloud, save_ply
from quickgrasp.planner import PlanDetails, plan, plan_with_details
from quickgrasp.result import Cause, GraspPlan, Grasps, Status
from quickgrasp.segment import Patches, soft_region_growing

__version__ = "0.1.0"

__all__ = [
    "Cloud",
    "CloudFile",
    "ConfigError",
    "GRIPPERS",
    "GraspPlan",
    "Grasps",
    "GripperSpec",
    "InputError",
    "Patches",
    "PlanDetails",
    "PlannerConfig",
    "QuickGraspError",
    "ROBOTIQ_2F85",
    "ROBOTIQ_3F_PINCH",
    "Status",
    "Cause",
    "get_gripper",
    "load_cloud",
    "load_config",
    "plan",
    "plan_with_details",
    "prepare_cloud",
    "save_ply",
    "soft_region_growing",
]
