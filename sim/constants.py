"""Every MJCF name string of the testbed scene (bodies, sites, joints, actuators, cameras, keyframes)."""

from __future__ import annotations

# --- Robot: Menagerie UR5e (names unprefixed) ---------------------------------------------------
ARM_BASE_BODY = "base"
ARM_JOINTS: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
ARM_ACTUATORS: tuple[str, ...] = (
    "shoulder_pan",
    "shoulder_lift",
    "elbow",
    "wrist_1",
    "wrist_2",
    "wrist_3",
)
ARM_BODIES: tuple[str, ...] = (
    "base",
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
ARM_FLANGE_SITE = "attachment_site"
# The Menagerie UR5e `home` keyframe [rad] (ur5e.xml, commit feadf76d).
ARM_HOME_QPOS: tuple[float, ...] = (-1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)

# --- Gripper: Menagerie Robotiq 2F-85, attached at the flange with this prefix ---------------------
GRIPPER_PREFIX = "gripper/"
GRIPPER_ACTUATOR = GRIPPER_PREFIX + "fingers_actuator"
# ctrl 0 = fully open, 255 = fully closed (2f85.xml maps 0..255 onto the driver range 0..0.8 rad).
GRIPPER_CTRL_OPEN = 0.0
GRIPPER_CTRL_CLOSED = 255.0
GRIPPER_CTRL_RANGE: tuple[float, float] = (GRIPPER_CTRL_OPEN, GRIPPER_CTRL_CLOSED)
# Tool centre point: the site between the fingertips, +z pointing out of the gripper (approach axis).
PINCH_SITE = GRIPPER_PREFIX + "pinch"
TCP_SITE = PINCH_SITE
GRIPPER_DRIVER_JOINTS: tuple[str, str] = (
    GRIPPER_PREFIX + "right_driver_joint",
    GRIPPER_PREFIX + "left_driver_joint",
)
GRIPPER_PAD_BODIES: tuple[str, str] = (GRIPPER_PREFIX + "right_pad", GRIPPER_PREFIX + "left_pad")
GRIPPER_PAD_GEOMS: tuple[str, ...] = (
    GRIPPER_PREFIX + "right_pad1",
    GRIPPER_PREFIX + "right_pad2",
    GRIPPER_PREFIX + "left_pad1",
    GRIPPER_PREFIX + "left_pad2",
)

# --- World -----------------------------------------------------------------------------------------
FLOOR_GEOM = "floor"
TABLE_BODY = "table"
TABLE_GEOM = "table_top"
PEDESTAL_GEOM = "robot_pedestal"
OBJECT_BODY = "object"
OBJECT_JOINT = "object_free"
OBJECT_VISUAL_GEOM = "object_visual"
OBJECT_COLLISION_PREFIX = "object_collision_"  # + two-digit index
OBJECT_MESH_VISUAL = "object_visual_mesh"
OBJECT_MESH_COLLISION_PREFIX = "object_hull_"  # + two-digit index
OBJECT_TEXTURE = "object_texture"
OBJECT_MATERIAL = "object_material"

# --- Cameras and keyframes -------------------------------------------------------------------------
D455_CAMERA = "d455"
OVERVIEW_CAMERA = "overview"
HOME_KEYFRAME = "home"  # arm at ARM_HOME_QPOS, gripper open, object at its build pose

# --- Geom groups (Menagerie convention) ------------------------------------------------------------
VISUAL_GROUP = 2
COLLISION_GROUP = 3
