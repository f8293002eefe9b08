"""Scene composition with MjSpec: table, UR5e + 2F-85 at home, one free object, fixed cameras."""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from sim import constants as C
from sim.errors import ConfigError, SceneError
from sim.transforms import look_at, quat_mul, quat_to_mat, yaw_quat
from sim.world.objects import SimObject
from sim.world.robots import robotiq_2f85_xml, ur5e_xml

__all__ = [
    "CameraMount",
    "Scene",
    "SceneSpec",
    "build_scene",
    "place_object",
    "resting_pose",
]

log = logging.getLogger(__name__)

# Tolerance when checking the object does not start inside the table [m] (scans dip up to ~0.4 mm below z=0).
PENETRATION_TOL = 3e-3


def _unit_quat(q: npt.ArrayLike, what: str) -> np.ndarray:
    quat = np.asarray(q, dtype=np.float64).reshape(-1)
    if quat.shape != (4,) or not np.all(np.isfinite(quat)):
        raise SceneError(f"{what} must be a finite quaternion (w, x, y, z), got {q!r}.")
    norm = np.linalg.norm(quat)
    if abs(norm - 1.0) > 1e-6:
        raise SceneError(f"{what} must be a unit quaternion (w, x, y, z); its norm is {norm:.6f}. Normalise it.")
    return quat / norm


@dataclass(frozen=True)
class CameraMount:
    """A fixed camera in the world.

    pos: world [m]; quat: world, wxyz, MuJoCo camera convention (looks along its -z, y up);
    fovy: vertical field of view [deg]; width, height: image size [px] (sets the offscreen buffer).
    """

    name: str
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    fovy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        if not self.name or self.name == C.OVERVIEW_CAMERA:
            raise ConfigError(
                f"CameraMount.name must be non-empty and not {C.OVERVIEW_CAMERA!r} (reserved), got {self.name!r}."
            )
        pos = tuple(float(v) for v in self.pos)
        if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
            raise ConfigError(f"CameraMount {self.name}: pos must be 3 finite numbers [m], got {self.pos!r}.")
        object.__setattr__(self, "pos", pos)
        object.__setattr__(self, "quat", tuple(_unit_quat(self.quat, f"CameraMount {self.name} quat").tolist()))
        if not 0.0 < self.fovy < 180.0:
            raise ConfigError(f"CameraMount {self.name}: fovy must be in (0, 180) degrees, got {self.fovy}.")
        if int(self.width) < 1 or int(self.height) < 1:
            raise ConfigError(
                f"CameraMount {self.name}: width and height must be >= 1 px, got {self.width}x{self.height}."
            )


@dataclass(frozen=True)
class SceneSpec:
    """The fixed parts of a scene. Lengths [m], angles [rad], time [s].

    table_size: (x, y) of the table top; table_thickness; table_height: world z of its top surface;
    table_center: (x, y) of the top's centre. The robot stands on a pedestal flush with the table top at
    robot_base_xy, turned by robot_yaw so that at `home` the gripper hangs over the table (+x).
    timestep: physics step; table_friction: sliding friction of the table; overview_eye/target: the video
    camera; overview_size: its image size [px] (the offscreen buffer is at least this big).
    """

    table_size: tuple[float, float] = (0.8, 1.0)
    table_thickness: float = 0.04
    table_height: float = 0.75
    table_center: tuple[float, float] = (0.55, 0.0)
    table_friction: float = 0.8
    robot_base_xy: tuple[float, float] = (0.0, 0.0)
    robot_yaw: float = -math.pi / 2
    timestep: float = 0.002
    overview_eye: tuple[float, float, float] = (1.55, -0.95, 1.45)
    overview_target: tuple[float, float, float] = (0.45, 0.0, 0.85)
    overview_fovy: float = 45.0
    overview_size: tuple[int, int] = (1280, 720)

    def __post_init__(self) -> None:
        if len(self.table_size) != 2 or min(self.table_size) <= 0:
            raise ConfigError(f"SceneSpec.table_size must be two positive lengths (x, y) [m], got {self.table_size}.")
        if self.table_thickness <= 0 or self.table_height <= self.table_thickness:
            raise ConfigError(
                f"SceneSpec needs 0 < table_thickness < table_height, got {self.table_thickness}, {self.table_height}."
            )
        # Pads use solref timeconst 0.004 s; MuJoCo needs timeconst >= 2 * timestep for it to act as set.
        if not 0.0 < self.timestep <= 0.002:
            raise ConfigError(
                f"SceneSpec.timestep must be in (0, 0.002] s for the stiff pad contacts, got {self.timestep}."
            )
        if not 0.0 < self.table_friction <= 5.0:
            raise ConfigError(f"SceneSpec.table_friction must be in (0, 5], got {self.table_friction}.")
        if min(self.overview_size) < 1:
            raise ConfigError(f"SceneSpec.overview_size must be positive pixels, got {self.overview_size}.")

    @property
    def table_top_z(self) -> float:
        """World z of the table's top surface [m]."""
        return float(self.table_height)


@dataclass
class Scene:
    """A compiled scene: model and data (reset to the `home` keyframe) plus the object's ids.

    object_geom_ids: (k,) int, every geom of the object body (visual and collision) for segmentation.
    table_top_z: world z of the table surface [m].
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    spec: SceneSpec
    object_geom_ids: np.ndarray
    object_body_id: int
    table_top_z: float
    obj: SimObject | None = None

    @property
    def home_key_id(self) -> int:
        """Index of the whole-scene `home` keyframe (arm home, gripper open, object at its build pose)."""
        return int(self.model.key(C.HOME_KEYFRAME).id)

    def reset(self) -> None:
        """Reset data to the `home` keyframe (qpos, ctrl) and run forward kinematics."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.home_key_id)
        mujoco.mj_forward(self.model, self.data)

    def object_pose(self) -> np.ndarray:
        """(7,) world position [m] + quaternion wxyz of the object frame, from the free joint."""
        adr = self.model.jnt_qposadr[self.model.joint(C.OBJECT_JOINT).id]
        return np.array(self.data.qpos[adr : adr + 7], dtype=np.float64)


def resting_pose(
    obj: SimObject,
    *,
    xy: tuple[float, float],
    quat: npt.ArrayLike = (1.0, 0.0, 0.0, 0.0),
    spec: SceneSpec = SceneSpec(),
    clearance: float = 0.0,
) -> np.ndarray:
    """(7,) world pose (pos [m], quat wxyz) that puts the object's lowest collision point on the table top.

    xy: world (x, y) of the object frame origin [m]; quat: object orientation; clearance: extra gap [m].
    """
    q = _unit_quat(quat, "resting_pose quat")
    rot = quat_to_mat(q)
    lowest = min(float((h.vertices @ rot.T)[:, 2].min()) for h in obj.hulls)
    return np.array([xy[0], xy[1], spec.table_top_z - lowest + clearance, *q], dtype=np.float64)


def _check_object_fits(obj: SimObject, pose: np.ndarray, spec: SceneSpec) -> None:
    """Raise SceneError if the object is larger than the table, hangs over its edge or starts inside it."""
    rot = quat_to_mat(pose[3:])
    points = np.vstack([h.vertices for h in obj.hulls]) @ rot.T + pose[:3]
    lo, hi = points.min(axis=0), points.max(axis=0)
    footprint = hi[:2] - lo[:2]
    size = np.asarray(spec.table_size, dtype=np.float64)
    if np.any(footprint > size):
        raise SceneError(
            f"Object {obj.name} ({footprint[0]:.3f} x {footprint[1]:.3f} m footprint in this pose) is larger than "
            f"the table ({size[0]:.3f} x {size[1]:.3f} m). Use a smaller object or a bigger SceneSpec.table_size."
        )
    center = np.asarray(spec.table_center, dtype=np.float64)
    t_lo, t_hi = center - size / 2, center + size / 2
    if np.any(lo[:2] < t_lo) or np.any(hi[:2] > t_hi):
        raise SceneError(
            f"Object {obj.name} at x, y = {pose[0]:.3f}, {pose[1]:.3f} hangs over the table edge (table spans "
            f"x {t_lo[0]:.3f}..{t_hi[0]:.3f}, y {t_lo[1]:.3f}..{t_hi[1]:.3f}). Move it onto the table."
        )
    if lo[2] < spec.table_top_z - PENETRATION_TOL:
        raise SceneError(
            f"Object {obj.name} starts {1000 * (spec.table_top_z - lo[2]):.1f} mm inside the table. Raise its z "
            f"(sim.world.scene.resting_pose computes the resting height)."
        )


def _add_world(spec: mujoco.MjSpec, scene: SceneSpec) -> None:
    """Floor, table, pedestal and lights."""
    world = spec.worldbody
    spec.add_texture(
        name="floor_checker", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=256, height=256, rgb1=[0.32, 0.34, 0.36], rgb2=[0.26, 0.28, 0.30],
    )  # fmt: skip
    floor_mat = spec.add_material(name="floor", texrepeat=[6, 6], reflectance=0.0)
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_checker"
    world.add_geom(name=C.FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05], material="floor")
    world.add_light(name="key_light", pos=[0.6, -0.4, 2.6], dir=[0, 0.2, -1], diffuse=[0.6, 0.6, 0.6],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=False)  # fmt: skip
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]

    sx, sy = scene.table_size
    cx, cy = scene.table_center
    top = scene.table_top_z
    half_t = scene.table_thickness / 2
    table = world.add_body(name=C.TABLE_BODY, pos=[cx, cy, top - half_t])
    spec.add_material(name="table_wood", rgba=[0.62, 0.48, 0.33, 1.0])
    # The table top collides (group 3 habit does not apply: a primitive box is visual and collision at once).
    table.add_geom(
        name=C.TABLE_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=[sx / 2, sy / 2, half_t], material="table_wood",
        friction=[scene.table_friction, 0.005, 0.0001],
    )  # fmt: skip
    leg_h = (top - scene.table_thickness) / 2
    for i, (lx, ly) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        table.add_geom(
            name=f"table_leg_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.025, 0.025, leg_h],
            pos=[lx * (sx / 2 - 0.04), ly * (sy / 2 - 0.04), -half_t - leg_h], material="table_wood",
            contype=0, conaffinity=0, group=C.VISUAL_GROUP,
        )  # fmt: skip
    bx, by = scene.robot_base_xy
    spec.add_material(name="pedestal", rgba=[0.2, 0.2, 0.22, 1.0])
    world.add_geom(
        name=C.PEDESTAL_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, top / 2], pos=[bx, by, top / 2],
        material="pedestal",
    )  # fmt: skip


def _add_robot(spec: mujoco.MjSpec, scene: SceneSpec) -> None:
    """Place the UR5e (already the root spec) and attach the 2F-85 at its flange."""
    base = spec.body(C.ARM_BASE_BODY)
    bx, by = scene.robot_base_xy
    base.pos = [bx, by, scene.table_top_z]
    base.quat = quat_mul(yaw_quat(scene.robot_yaw), np.asarray(base.quat, dtype=np.float64))
    for key in list(spec.keys):  # replaced by the whole-scene `home` key below
        spec.delete(key)
    gripper = mujoco.MjSpec.from_file(str(robotiq_2f85_xml()))
    spec.attach(gripper, site=spec.site(C.ARM_FLANGE_SITE), prefix=C.GRIPPER_PREFIX)
    # Gravity compensation on every robot body: the arm's position servos then track `home` without sag
    # (UR5e servos are soft: kp 2000 / 500) and the gripper's weight does not pull the TCP off target.
    arm_bodies = set(C.ARM_BODIES)
    for body in spec.bodies:
        if body.name in arm_bodies or body.name.startswith(C.GRIPPER_PREFIX):
            body.gravcomp = 1.0


def _set_contact_options(spec: mujoco.MjSpec, scene: SceneSpec) -> None:
    """Solver and contact settings chosen for stable pinch grasps (each says why)."""
    opt = spec.option
    opt.timestep = scene.timestep  # <= half the pads' solref timeconst (0.004 s), so their stiffness holds
    # Elliptic cones model the Coulomb cone exactly; pyramidal cones let a pinched object creep. The
    # gripper's own <option> sets this but is not inherited through attach, so the parent sets it.
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    # impratio 10 makes friction impedance 10x the normal one: static friction in the grasp holds instead of
    # slipping softly (Menagerie 2F-85 value; MuJoCo docs recommend > 1 with elliptic cones for grasping).
    opt.impratio = 10.0
    # implicitfast integrates the UR5e servos' damping implicitly (the UR5e model's own choice): stable at 2 ms.
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # Newton with a tight tolerance converges on the few stiff pad contacts; 100 iterations is MuJoCo's default cap.
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.iterations = 100
    opt.tolerance = 1e-8


def _add_object(spec: mujoco.MjSpec, obj: SimObject, pose: np.ndarray) -> None:
    body = spec.worldbody.add_body(name=C.OBJECT_BODY, pos=pose[:3].tolist(), quat=pose[3:].tolist())
    body.add_freejoint(name=C.OBJECT_JOINT)
    # Mass properties from the mesh (SimObject), not from the geoms: MuJoCo's mesh inertia of an open scan
    # would be wrong, and the hulls overlap.
    body.explicitinertial = True
    body.mass = float(obj.mass)
    body.ipos = obj.com.tolist()
    i = obj.inertia
    body.fullinertia = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]

    visual = spec.add_mesh(name=C.OBJECT_MESH_VISUAL)
    visual.uservert = np.asarray(obj.visual.vertices, dtype=np.float64).reshape(-1).tolist()
    visual.userface = np.asarray(obj.visual.faces, dtype=np.int32).reshape(-1).tolist()
    # Shell inertia: MuJoCo only uses it to frame the mesh; scans with small holes have no valid volume.
    visual.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    material = spec.add_material(name=C.OBJECT_MATERIAL, specular=0.2, shininess=0.2)
    if obj.texture is not None and obj.uv is not None:
        # MuJoCo flips v for OBJ files on load; user texcoords are taken as given, so flip here.
        uv = np.asarray(obj.uv, dtype=np.float64).copy()
        uv[:, 1] = 1.0 - uv[:, 1]
        visual.usertexcoord = uv.reshape(-1).tolist()
        spec.add_texture(name=C.OBJECT_TEXTURE, type=mujoco.mjtTexture.mjTEXTURE_2D, file=str(obj.texture))
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = C.OBJECT_TEXTURE
        material.rgba = [1.0, 1.0, 1.0, 1.0]
    else:
        material.rgba = [0.85, 0.35, 0.15, 1.0]
    body.add_geom(
        name=C.OBJECT_VISUAL_GEOM, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=C.OBJECT_MESH_VISUAL,
        material=C.OBJECT_MATERIAL, contype=0, conaffinity=0, group=C.VISUAL_GROUP, mass=0.0,
    )  # fmt: skip
    friction = float(obj.spec.friction) if obj.spec is not None else 1.0
    for k, hull in enumerate(obj.hulls):
        mesh = spec.add_mesh(name=f"{C.OBJECT_MESH_COLLISION_PREFIX}{k:02d}")
        mesh.uservert = np.asarray(hull.vertices, dtype=np.float64).reshape(-1).tolist()
        mesh.userface = np.asarray(hull.faces, dtype=np.int32).reshape(-1).tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        body.add_geom(
            name=f"{C.OBJECT_COLLISION_PREFIX}{k:02d}", type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh.name, group=C.COLLISION_GROUP, rgba=[0.5, 0.5, 0.9, 0.5], mass=0.0,
            # condim 4 adds torsional friction, resisting the object spinning about the pinch axis (a known
            # 2F-85 failure); 5 mm torsional ~ mu times the pad's contact patch radius.
            condim=4, friction=[friction, 0.005, 0.0001],
            # priority 2 beats the pads' 1 and the table's 0, so the object's friction and stiffness decide
            # every contact it makes; solref (0.004 s, critically damped) and solimp match the pads' stiff,
            # hard contact (<= 1 mm penetration before full stiffness).
            priority=2, solref=[0.004, 1.0], solimp=[0.95, 0.99, 0.001, 0.5, 2.0],
        )  # fmt: skip


def _add_cameras(spec: mujoco.MjSpec, scene: SceneSpec, cameras: Sequence[CameraMount]) -> None:
    names = [c.name for c in cameras]
    if len(set(names)) != len(names):
        raise SceneError(f"Camera names must be unique, got {names}.")
    world = spec.worldbody
    _, quat = look_at(scene.overview_eye, scene.overview_target)
    world.add_camera(name=C.OVERVIEW_CAMERA, pos=list(scene.overview_eye), quat=list(quat), fovy=scene.overview_fovy)
    for cam in cameras:
        world.add_camera(name=cam.name, pos=list(cam.pos), quat=list(cam.quat), fovy=float(cam.fovy))
    width = max([scene.overview_size[0], *(int(c.width) for c in cameras)])
    height = max([scene.overview_size[1], *(int(c.height) for c in cameras)])
    spec.visual.global_.offwidth = width
    spec.visual.global_.offheight = height


def _compose(obj: SimObject, pose: np.ndarray, cameras: Sequence[CameraMount], scene: SceneSpec) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(ur5e_xml()))
    spec.modelname = f"quickgrasp_{obj.name}"
    _set_contact_options(spec, scene)  # before attach, so the gripper's option does not conflict
    _add_robot(spec, scene)
    _add_world(spec, scene)
    _add_object(spec, obj, pose)
    _add_cameras(spec, scene, cameras)
    spec.add_key(name=C.HOME_KEYFRAME)
    return spec


def build_scene(
    obj: SimObject,
    *,
    object_pose: npt.ArrayLike,
    cameras: Sequence[CameraMount] = (),
    spec: SceneSpec = SceneSpec(),
) -> Scene:
    """Compose and compile the scene; data is reset to the `home` keyframe.

    object_pose: (7,) world position [m] + quaternion wxyz of the object frame (see ``resting_pose``).
    cameras: fixed cameras added to the world; an "overview" camera is always added.
    Raises SceneError if the object does not fit on the table or the model does not compile.
    """
    pose = np.asarray(object_pose, dtype=np.float64).reshape(-1)
    if pose.shape != (7,) or not np.all(np.isfinite(pose)):
        raise SceneError(f"object_pose must be 7 finite numbers (x, y, z, qw, qx, qy, qz), got shape {pose.shape}.")
    pose[3:] = _unit_quat(pose[3:], "object_pose quaternion")
    _check_object_fits(obj, pose, spec)
    mj_spec = _compose(obj, pose, cameras, spec)
    try:
        model = mj_spec.compile()
    except ValueError as exc:
        raise SceneError(f"The scene for {obj.name} does not compile: {exc}") from exc
    # The whole-scene home key: qpos0 already holds the object pose and the open gripper; add the arm.
    key = model.key(C.HOME_KEYFRAME).id
    for joint, actuator, value in zip(C.ARM_JOINTS, C.ARM_ACTUATORS, C.ARM_HOME_QPOS):
        model.key_qpos[key, model.jnt_qposadr[model.joint(joint).id]] = value
        model.key_ctrl[key, model.actuator(actuator).id] = value
    model.key_ctrl[key, model.actuator(C.GRIPPER_ACTUATOR).id] = C.GRIPPER_CTRL_OPEN
    data = mujoco.MjData(model)
    body_id = int(model.body(C.OBJECT_BODY).id)
    geom_ids = np.flatnonzero(model.geom_bodyid == body_id).astype(np.int64)
    scene = Scene(model, data, spec, geom_ids, body_id, spec.table_top_z, obj)
    scene.reset()
    log.debug("built scene %s: nq=%d ngeom=%d", mj_spec.modelname, model.nq, model.ngeom)
    return scene


def place_object(scene: Scene, object_pose: npt.ArrayLike) -> Scene:
    """The same compiled scene with the object moved to ``object_pose`` and fresh data at ``home``.

    Lets trials of one object reuse a model instead of compiling it again: for a body on a free joint
    the pose is only the joint's qpos, so the physics is the same as a scene built at that pose once
    ``mj_setConst`` has redone what compiling computes at qpos0 (a test checks that trials give identical
    results either way). ``scene.data`` is replaced.
    """
    if scene.obj is None:
        raise SceneError("place_object needs the scene's SimObject (scene.obj)")
    pose = np.asarray(object_pose, dtype=np.float64).reshape(-1)
    if pose.shape != (7,) or not np.all(np.isfinite(pose)):
        raise SceneError(f"object_pose must be 7 finite numbers (x, y, z, qw, qx, qy, qz), got shape {pose.shape}.")
    pose[3:] = _unit_quat(pose[3:], "object_pose quaternion")
    _check_object_fits(scene.obj, pose, scene.spec)
    model = scene.model
    adr = model.jnt_qposadr[model.joint(C.OBJECT_JOINT).id]
    model.qpos0[adr : adr + 7] = pose
    model.key_qpos[scene.home_key_id, adr : adr + 7] = pose
    body = scene.object_body_id
    model.body_pos[body] = pose[:3]
    model.body_quat[body] = pose[3:]
    scene.data = mujoco.MjData(model)
    mujoco.mj_setConst(model, scene.data)  # invweight0 etc. at the new qpos0, as a fresh compile would
    scene.reset()
    return scene
