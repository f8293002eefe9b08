"""Execute one planned grasp in physics: approach open, reach, close until the fingers stall, lift, hold, disturb.

Physics decides everything: the arm follows its position servos along smooth joint paths, the 2F-85's
own actuator closes the fingers, and only friction at the pads holds the object (no weld, no
attachment, no state written after the start). The rollout records states for the metrics and the
video and never renders.

Phases (``Recording.phases``): ``approach`` (home -> hover above the pre-grasp, joint space),
``descend`` (hover -> pre-grasp, Cartesian), ``reach`` (pre-grasp -> grasp along the approach axis,
Cartesian, slow), ``settle`` (the servos catch up), ``close``, ``lift`` (+``lift_height``, Cartesian),
``hold``, ``disturb`` (optional: a shake or tugs along five directions).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from quickgrasp.gripper import PRESHAPE_CLEARANCE
from sim import constants as C
from sim.errors import ConfigError
from sim.execution.gripper import MAX_OPENING, T_pinch_tcp, ctrl_for_width, pad_frames, pinch_target
from sim.execution.ik import ArmIK, IKConfig, robot_geoms
from sim.execution.motion import JointPath, MotionLimits
from sim.execution.recording import RECORD_RATE_HZ, Recording
from sim.execution.stepping import unstable_reason
from sim.transforms import invert, pose_to_matrix, rotation_angle
from sim.world.scene import Scene

__all__ = [
    "DISTURBANCES",
    "Disturbance",
    "RolloutConfig",
    "GraspTarget",
    "MotionPlan",
    "PlanCheck",
    "RolloutOutcome",
    "check_grasp",
    "execute",
    "relative_motion",
    "slip",
    "world_motion",
]

DISTURBANCES: tuple[str, ...] = ("none", "shake", "tugs")
# GraspDataGen-style tug directions (world): sideways both ways along x and y, and straight down.
TUG_DIRECTIONS = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, -1.0]])
GRAVITY = 9.81
PAD_HALF_HEIGHT = 0.01875  # half the 2F-85 pad's 37.5 mm along the approach [m]


def _check_bounds(config: object, bounds: dict[str, tuple[float, float]], table: str) -> None:
    """ConfigError naming ``table.field`` for the first field of ``config`` that is not a finite number in its
    closed interval ``bounds[field]``."""
    for name, (lo, hi) in bounds.items():
        value = getattr(config, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
            raise ConfigError(f"{table}.{name} must be in [{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class Disturbance:
    """What happens after the hold.

    kind: "none", "shake" (the TCP oscillates along world y: ``shake_amplitude`` [m] at
    ``shake_frequency`` [Hz] for ``shake_duration`` [s]) or "tugs" (a force of ``tug_multiple`` x the
    object's weight at its centre of mass along +x, -x, +y, -y and -z in turn, each ramped up over 0.1 s and
    held for ``tug_duration`` [s], with 0.2 s of rest between).
    """

    kind: str = "none"
    shake_amplitude: float = 0.03
    shake_frequency: float = 2.0
    shake_duration: float = 2.0
    tug_multiple: float = 1.0
    tug_duration: float = 0.5

    def __post_init__(self) -> None:
        if self.kind not in DISTURBANCES:
            raise ConfigError(f"disturbance kind {self.kind!r} is unknown; allowed: {', '.join(DISTURBANCES)}")
        bounds = {
            "shake_amplitude": (0.0, 0.1),
            "shake_frequency": (0.1, 5.0),
            "shake_duration": (0.0, 10.0),
            "tug_multiple": (0.0, 10.0),
            "tug_duration": (0.05, 5.0),
        }
        _check_bounds(self, bounds, "[rollout.disturbance]")


@dataclass(frozen=True)
class RolloutConfig:
    """The motion and the success criteria of a grasp trial. Lengths [m], speeds [m/s], times [s].

    pregrasp_distance: the pre-grasp is the grasp backed off this far along its approach axis.
    hover_clearance: the hover pose is the pre-grasp raised until it is this far above the object's top.
    reach_speed: Cartesian speed of the last, slow move onto the grasp (and of the descent).
    lift_height, lift_speed: the lift (straight up in the world).
    settle_time: the arm holds still this long before the fingers close.
    close_timeout: the fingers get this long to stall; stall = driver speed < 0.05 rad/s for 0.1 s.
    close_ramp: the closing command ramps from the pre-shape to fully closed over this long, so the pads
        meet the object slowly instead of at the actuator's full speed.
    hold_time: how long the lifted object is held before the disturbance.
    lift_threshold: a lift counts when the object ends at least this far above its start.
    slip_threshold: more object motion than this in the gripper, from closed to the end, is "slipped".
    tip_offset: the grasp pose is backed off along its approach so the planned contacts meet the pads this
        far toward their fingertips [m] (less when a contact already sits near the tip; see ``_toward_tips``).
    preshape_clearance: None (the default): during the approach the fingers pre-close to the opening the
        plan states (``GraspTarget.opening``; for QuickGrasp the width plus 12 mm, more where a contact
        lies on surface the camera did not see, ``quickgrasp.gripper.GripperSpec.approach_opening``), so
        the last closing stroke is short: the 2F-85 linkage swings the pads forward along the approach
        while it closes (13 mm over the full stroke), and a long stroke on contact drags the object along.
        A number [m]: pre-close to the planned width plus this instead (half on each side), whatever the
        plan states (an experiment, not a plan).
    max_grasps: how many ranked grasps are checked for IK and collisions before giving up (10, what
        QuickGrasp returns: on ycb_camera_batch's mustard bottle, pose 7, side grasps approached from the
        far side, the first 8 are out of reach or their paths hit the object; with 5 the trial ended
        ik_unreachable, the 9th lifts it).
    cartesian_step: spacing of the IK waypoints along Cartesian moves.
    """

    pregrasp_distance: float = 0.08
    hover_clearance: float = 0.06
    reach_speed: float = 0.05
    lift_height: float = 0.15
    lift_speed: float = 0.08
    settle_time: float = 0.4
    close_timeout: float = 2.5
    close_ramp: float = 0.4
    hold_time: float = 2.0
    lift_threshold: float = 0.10
    slip_threshold: float = 0.01
    preshape_clearance: float | None = None
    tip_offset: float = 0.008
    max_grasps: int = 10
    cartesian_step: float = 0.01
    motion: MotionLimits = field(default_factory=MotionLimits)
    ik: IKConfig = field(default_factory=IKConfig)
    disturbance: Disturbance = field(default_factory=Disturbance)

    def __post_init__(self) -> None:
        bounds = {
            "pregrasp_distance": (0.0, 0.3),
            "hover_clearance": (0.0, 0.5),
            "reach_speed": (0.005, 0.5),
            "lift_height": (0.0, 0.4),
            "lift_speed": (0.005, 0.5),
            "settle_time": (0.0, 5.0),
            "close_timeout": (0.2, 10.0),
            "close_ramp": (0.0, 5.0),
            "hold_time": (0.0, 30.0),
            "lift_threshold": (0.0, 0.4),
            "slip_threshold": (0.0, 0.2),
            "cartesian_step": (0.001, 0.05),
            "tip_offset": (0.0, 0.015),
        }
        if self.preshape_clearance is not None:
            bounds["preshape_clearance"] = (0.0, MAX_OPENING)
        _check_bounds(self, bounds, "[rollout]")
        if not 1 <= int(self.max_grasps) <= 100:
            raise ConfigError(f"[rollout].max_grasps must be in [1, 100], got {self.max_grasps!r}")
        if self.lift_threshold > self.lift_height:
            raise ConfigError(
                f"[rollout].lift_threshold ({self.lift_threshold}) must not exceed lift_height "
                f"({self.lift_height}): the object could never count as lifted"
            )


@dataclass(frozen=True)
class GraspTarget:
    """One planned grasp in the world: TCP pose (4, 4) (x closing, z approach), width [m], contacts (k, 3),
    and the pad-to-pad opening [m] the plan approaches with (``sim.trials.planners.PlannedGrasp.opening``;
    None: the width plus ``quickgrasp.gripper.PRESHAPE_CLEARANCE``)."""

    pose: np.ndarray
    width: float
    contacts: np.ndarray
    normals: np.ndarray | None = None
    rank: int = 0
    opening: float | None = None

    def preshape(self, config: RolloutConfig) -> float:
        """The opening the fingers approach with [m]: ``config.preshape_clearance`` beyond the width when it
        is set, else the planned opening; at most the 2F-85's stroke."""
        if config.preshape_clearance is not None:
            opening = self.width + config.preshape_clearance
        elif self.opening is not None:
            opening = self.opening
        else:
            opening = self.width + PRESHAPE_CLEARANCE
        return min(float(opening), MAX_OPENING)


@dataclass
class MotionPlan:
    """Joint paths of a feasible grasp (arm joints, rad) and the world poses they reach."""

    target: GraspTarget
    T_grasp: np.ndarray  # planner TCP pose actually used (the plan's, or turned 180 deg about z)
    approach: JointPath
    descend: JointPath | None
    reach: JointPath
    lift: JointPath
    shake: tuple[np.ndarray, np.ndarray] | None  # (times, (S, 6) q) of the shake, or None


@dataclass(frozen=True)
class PlanCheck:
    """Result of ``check_grasp``: a motion plan, or why none (``ik`` or ``collision``) with a sentence."""

    plan: MotionPlan | None
    failure: str | None
    detail: str
    ik_ms: float


@dataclass
class RolloutOutcome:
    """What ``execute`` measured. Poses are (7,) world (x, y, z, qw, qx, qy, qz)."""

    recording: Recording
    phases: dict[str, np.ndarray]  # object pose at each phase boundary
    tcp: dict[str, np.ndarray]  # planner TCP pose (4, 4) at each phase boundary after closing
    contact_time: float | None
    closed_time: float | None
    pads_touching_at_close: tuple[bool, bool]
    pads_touching_at_end: tuple[bool, bool]
    pad_points_at_close: list[np.ndarray | None]  # per pad: (face centre, approach, contact span), see pad_points
    closed_width: float
    hold_force: float | None  # mean total pad normal force during the hold [N]
    unstable: str | None  # why the physics became untrustworthy, or None
    sim_time: float
    wall_time: float
    steps: int


# ---------------------------------------------------------------------------------------------- planning


def _translate(T: np.ndarray, d: np.ndarray) -> np.ndarray:
    out = T.copy()
    out[:3, 3] = out[:3, 3] + d
    return out


def _flip(T: np.ndarray) -> np.ndarray:
    """The same parallel-jaw grasp with the fingers swapped: turned 180 deg about the approach axis."""
    out = T.copy()
    out[:3, 0] *= -1
    out[:3, 1] *= -1
    return out


def _toward_tips(T: np.ndarray, contacts: np.ndarray, config: RolloutConfig) -> np.ndarray:
    """The grasp pose backed off along its approach so the planned contacts meet the pads
    ``config.tip_offset`` toward their fingertips (never closer than 5 mm to the tip).

    Closing on an object, the 2F-85's pads tilt on their linkage with the fingertip leading; a pad centred
    on a contact meets a convex object with its tip below the contact, on the part of the surface that
    curves inward, and squeezes it along the approach (an ellipsoid grasped from above rose 5-12 mm).
    """
    if config.tip_offset <= 0:
        return T
    depth = (np.asarray(contacts, dtype=np.float64) - T[:3, 3]) @ T[:3, 2]  # along the approach, + toward tip
    room = PAD_HALF_HEIGHT - 0.005 - float(depth.max())
    shift = min(config.tip_offset, max(room, 0.0))
    return _translate(T, -shift * T[:3, 2])


def _line(T0: np.ndarray, T1: np.ndarray, step: float) -> list[np.ndarray]:
    """Poses from T0 to T1 (same orientation as T1) every ``step`` metres, T1 included, T0 excluded."""
    d = T1[:3, 3] - T0[:3, 3]
    n = max(1, int(math.ceil(np.linalg.norm(d) / step)))
    return [_translate(T1, -d * (1.0 - k / n)) for k in range(1, n + 1)]


class _Checker:
    """Collision checks of arm configurations by forward kinematics on a scratch MjData (no stepping)."""

    def __init__(self, scene: Scene) -> None:
        self.model = scene.model
        self.data = mujoco.MjData(scene.model)
        self.robot = set(robot_geoms(scene.model))
        self.world = {scene.model.geom(C.TABLE_GEOM).id, scene.model.geom(C.PEDESTAL_GEOM).id,
                      scene.model.geom(C.FLOOR_GEOM).id}  # fmt: skip
        self.object = set(int(g) for g in scene.object_geom_ids)

    def hits(self, q_full: np.ndarray, *, with_object: bool) -> str | None:
        """What the robot penetrates at ``q_full`` ("table", "object") or None."""
        self.data.qpos[:] = q_full
        mujoco.mj_forward(self.model, self.data)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            if c.dist >= 0:
                continue
            pair = {int(c.geom1), int(c.geom2)}
            if pair & self.robot and pair & self.world:
                return "table"
            if with_object and pair & self.robot and pair & self.object:
                return "object"
        return None

    def path_hits(
        self,
        q_full: np.ndarray,
        arm_adr: np.ndarray,
        waypoints: np.ndarray,
        *,
        with_object: bool,
        max_joint_step: float = 0.02,
    ) -> str | None:
        """First collision along the joint polyline ``waypoints`` (arm only), sampled every ``max_joint_step`` rad."""
        q = np.array(q_full, dtype=np.float64)
        for a, b in zip(waypoints[:-1], waypoints[1:]):
            n = max(1, int(math.ceil(np.abs(b - a).max() / max_joint_step)))
            for k in range(1, n + 1):
                q[arm_adr] = a + (b - a) * (k / n)
                hit = self.hits(q, with_object=with_object)
                if hit:
                    return hit
        return None


def _object_top(scene: Scene) -> float:
    """World z of the object's highest collision point at the current state [m]."""
    body = scene.object_body_id
    R = scene.data.xmat[body].reshape(3, 3)
    p = scene.data.xpos[body]
    assert scene.obj is not None
    return float(max((h.vertices @ R.T + p)[:, 2].max() for h in scene.obj.hulls))


def _solve_line(
    ik: ArmIK, q_full: np.ndarray, poses: list[np.ndarray], width: float, posture: np.ndarray
) -> tuple[np.ndarray | None, str]:
    """IK for each pose in turn, warm-started; (K+1, 6) waypoints including the start, or None and why."""
    q = np.array(q_full, dtype=np.float64)
    out = [q[ik.arm_qpos].copy()]
    for T in poses:
        sol = ik.solve(pinch_target(T, width), q, posture=posture)
        if not sol.converged:
            return None, (
                f"IK did not converge ({1000 * sol.position_error:.1f} mm, {sol.rotation_error_deg:.1f} deg "
                f"off after {sol.iterations} iterations)"
            )
        q = ik.full_q(q, sol.q)
        out.append(sol.q)
    return np.array(out), ""


def _cartesian_duration(T0: np.ndarray, T1: np.ndarray, speed: float) -> float:
    # A min-jerk move of length L at average speed v takes L / v; its peak speed is 1.875 v.
    return float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]) / speed)


def check_grasp(scene: Scene, target: GraspTarget, config: RolloutConfig, ik: ArmIK | None = None) -> PlanCheck:
    """Solve IK for hover, pre-grasp, grasp, lift (and the shake) and check the paths for collisions.

    Both finger assignments are tried (the 2F-85 is symmetric about its approach axis); the one whose grasp
    configuration is closer to the current arm configuration goes first. The scene's data is not changed.
    """
    t0 = time.perf_counter()
    ik = ik or ArmIK(scene.model, config.ik)
    checker = _Checker(scene)
    q_start = scene.data.qpos.copy()
    home = q_start.copy()
    home[ik.arm_qpos] = C.ARM_HOME_QPOS
    # Every target places the pinch site where the pads' centres land on the planner TCP once they have
    # closed to the planned width (the linkage swings them forward while closing; see gripper.T_pinch_tcp).
    width = open_width = float(target.width)
    top = _object_top(scene)
    reasons: list[tuple[str, str]] = []

    def finish(T, T_lift, q_hover, descend, reach, lift) -> MotionPlan | None:
        """Collision-check the paths of one finger assignment and time them; None (with a reason) if they hit."""
        arm = ik.arm_qpos
        hit = checker.path_hits(q_start, arm, np.array([q_start[arm], q_hover[arm]]), with_object=True)
        if not hit and descend is not None:
            hit = checker.path_hits(q_start, arm, descend, with_object=True)
        if not hit:
            hit = checker.path_hits(q_start, arm, reach, with_object=False)
        if not hit:
            hit = checker.path_hits(q_start, arm, lift, with_object=False)
        if hit:
            reasons.append(("collision", f"the path to the grasp hits the {hit}"))
            return None
        m = config.motion
        T_pre = _translate(T, -config.pregrasp_distance * T[:3, 2])
        approach_path = JointPath.through(np.array([q_start[arm], q_hover[arm]]), m)
        descend_path = None
        if descend is not None:
            T_hover = _translate(T_pre, np.array([0.0, 0.0, max(0.0, top + config.hover_clearance - T_pre[2, 3])]))
            descend_path = JointPath.through(descend, m, _cartesian_duration(T_hover, T_pre, 2 * config.reach_speed))
        reach_path = JointPath.through(reach, m, _cartesian_duration(T_pre, T, config.reach_speed))
        lift_path = JointPath.through(lift, m, _cartesian_duration(T, T_lift, config.lift_speed))
        shake = None
        if config.disturbance.kind == "shake":
            shake = _shake_path(ik, ik.full_q(q_start, lift[-1]), T_lift, width, config.disturbance, home)
            if shake is None:
                reasons.append(("ik", "the shake around the lifted pose is out of reach"))
                return None
        return MotionPlan(target, T, approach_path, descend_path, reach_path, lift_path, shake)

    # Try the finger assignment whose grasp configuration is nearer the current arm first; the other only
    # if the first fails (each full check is ~30 IK solves).
    grasp_pose = _toward_tips(np.asarray(target.pose, dtype=np.float64), np.asarray(target.contacts), config)
    flips = [grasp_pose, _flip(grasp_pose)]
    nearness = []
    for T in flips:
        sol = ik.solve(pinch_target(T, width), q_start, posture=home)
        nearness.append(float(np.abs(sol.q - q_start[ik.arm_qpos]).sum()) + (0.0 if sol.converged else 1e3))
    plan = None
    for T in [flips[i] for i in np.argsort(nearness, kind="stable")]:
        if plan is not None:
            break
        approach = T[:3, 2]
        T_pre = _translate(T, -config.pregrasp_distance * approach)
        rise = max(0.0, top + config.hover_clearance - T_pre[2, 3])
        T_hover = _translate(T_pre, np.array([0.0, 0.0, rise]))
        sol = ik.solve(pinch_target(T_hover, open_width), q_start, posture=home)
        if not sol.converged:
            reasons.append(
                (
                    "ik",
                    f"the hover pose is out of reach: IK {1000 * sol.position_error:.1f} mm / "
                    f"{sol.rotation_error_deg:.1f} deg off",
                )
            )
            continue
        q_hover = ik.full_q(q_start, sol.q)
        descend = None
        q = q_hover
        if rise > 1e-4:
            descend, why = _solve_line(ik, q, _line(T_hover, T_pre, config.cartesian_step), open_width, home)
            if descend is None:
                reasons.append(("ik", f"the descent to the pre-grasp is out of reach: {why}"))
                continue
            q = ik.full_q(q, descend[-1])
        reach, why = _solve_line(ik, q, _line(T_pre, T, config.cartesian_step), open_width, home)
        if reach is None:
            reasons.append(("ik", f"the grasp is out of reach: {why}"))
            continue
        q_grasp = ik.full_q(q, reach[-1])
        T_lift = _translate(T, np.array([0.0, 0.0, config.lift_height]))
        lift, why = _solve_line(ik, q_grasp, _line(T, T_lift, config.cartesian_step), width, home)
        if lift is None:
            reasons.append(("ik", f"the lift is out of reach: {why}"))
            continue
        plan = finish(T, T_lift, q_hover, descend, reach, lift)
    ik_ms = 1000 * (time.perf_counter() - t0)
    if plan is not None:
        return PlanCheck(plan, None, "reachable and collision-free", ik_ms)
    kinds = [k for k, _ in reasons]
    failure = "collision" if "collision" in kinds else "ik"
    detail = next((r for k, r in reasons if k == failure), "no feasible motion")
    return PlanCheck(None, failure, detail, ik_ms)


def _shake_path(
    ik: ArmIK, q_full: np.ndarray, T_lift: np.ndarray, width: float, dist: Disturbance, posture: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """Timed IK samples of the TCP oscillating along world y: (times (S,), q (S, 6)), or None if unreachable."""
    rate = 50.0
    times = np.arange(0.0, dist.shake_duration + 1e-9, 1.0 / rate)
    # A raised-cosine envelope keeps the start and end still, so the oscillation adds no step.
    env = np.sin(np.pi * times / max(dist.shake_duration, 1e-9)) ** 2
    offsets = dist.shake_amplitude * env * np.sin(2 * np.pi * dist.shake_frequency * times)
    q = np.array(q_full, dtype=np.float64)
    out = []
    for dy in offsets:
        sol = ik.solve(pinch_target(_translate(T_lift, np.array([0.0, dy, 0.0])), width), q, posture=posture)
        if not sol.converged:
            return None
        q = ik.full_q(q, sol.q)
        out.append(sol.q)
    return times, np.array(out)


# --------------------------------------------------------------------------------------------- execution


class _Run:
    """The stepping loop: servo targets in, samples and contact events out."""

    def __init__(self, scene: Scene, ik_arm_qpos: np.ndarray) -> None:
        m = scene.model
        self.scene = scene
        self.m, self.d = m, scene.data
        self.arm_act = np.array([m.actuator(a).id for a in C.ARM_ACTUATORS])
        self.grip_act = m.actuator(C.GRIPPER_ACTUATOR).id
        self.driver_dof = m.jnt_dofadr[m.joint(C.GRIPPER_DRIVER_JOINTS[0]).id]
        self.right = {m.geom(n).id for n in C.GRIPPER_PAD_GEOMS[:2]}
        self.left = {m.geom(n).id for n in C.GRIPPER_PAD_GEOMS[2:]}
        self.obj = set(int(g) for g in scene.object_geom_ids)
        self._role = np.zeros(m.ngeom, dtype=np.int8)  # 1 object, 2 right pad, 3 left pad
        self._role[sorted(self.obj)] = 1
        self._role[sorted(self.right)] = 2
        self._role[sorted(self.left)] = 3
        self.every = max(1, int(round(1.0 / (RECORD_RATE_HZ * m.opt.timestep))))
        self.rec = Recording()
        self.steps = 0
        self.wall = 0.0
        self.unstable: str | None = None
        self.contact_time: float | None = None
        self.contact_pose: np.ndarray | None = None
        self.force_samples: list[float] = []
        self.rec.add(self.d.time, self.d.qpos)

    def object_pose(self) -> np.ndarray:
        return self.scene.object_pose()

    def _pad_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """(right, left): boolean masks over the active contacts between that pad and the object.

        A lookup table from geom id to its role (object, right pad, left pad) over ``data.contact.geom``:
        this runs every physics step until first contact, and a Python loop over the contact structs (or
        ``np.isin``) cost more than the physics itself.
        """
        role = self._role[self.d.contact.geom[: self.d.ncon]]
        a, b = role[:, 0], role[:, 1]
        r = ((a == 1) & (b == 2)) | ((a == 2) & (b == 1))
        l_ = ((a == 1) & (b == 3)) | ((a == 3) & (b == 1))
        return r, l_

    def pads_touching(self) -> tuple[bool, bool]:
        if self.d.ncon == 0:
            return False, False
        r, l_ = self._pad_contacts()
        return bool(r.any()), bool(l_.any())

    def pad_force(self) -> float:
        """Total normal force of both pads on the object [N]."""
        if self.d.ncon == 0:
            return 0.0
        r, l_ = self._pad_contacts()
        total = 0.0
        f = np.zeros(6)
        for i in np.flatnonzero(r | l_):
            mujoco.mj_contactForce(self.m, self.d, int(i), f)
            total += abs(f[0])
        return total

    def pad_points(self) -> list[np.ndarray | None]:
        """Where each touching pad (right, left) holds the object: (3, 3) rows = the centre of its inner face,
        the approach axis, and (lo, hi, 0): the span of its contact points along that axis from the face
        centre [m]; None for a pad off the object.

        Across the pad only the face centre is meaningful: MuJoCo places a flat pair's contact points on
        whichever edge of the 22 mm wide pad leads (a sub-degree misalignment decides which). Along the
        approach the points do say where the object sits: a single height on a curved object, the whole
        overlap on a flat face.
        """
        centres, inward = pad_frames(self.m, self.d)
        half = self.m.geom_size[self.m.geom(C.GRIPPER_PAD_GEOMS[0]).id][1]
        site = self.m.site(C.PINCH_SITE).id
        approach = self.d.site_xmat[site].reshape(3, 3)[:, 2].copy()
        right, left = self._pad_contacts() if self.d.ncon else (np.zeros(0, bool), np.zeros(0, bool))
        out: list[np.ndarray | None] = []
        for k, mask in enumerate((right, left)):
            if not mask.any():
                out.append(None)
                continue
            face = centres[k] + half * inward[k]
            along = (np.asarray(self.d.contact.pos[: self.d.ncon][mask]) - face) @ approach
            out.append(np.array([face, approach, [float(along.min()), float(along.max()), 0.0]]))
        return out

    def step(self, arm_q: np.ndarray | None, *, force: np.ndarray | None = None, measure_force: bool = False) -> bool:
        """One physics step with the arm servos at ``arm_q``; False once the simulation is unstable."""
        if self.unstable:
            return False
        if arm_q is not None:
            self.d.ctrl[self.arm_act] = arm_q
        if force is not None:
            self.d.xfrc_applied[self.scene.object_body_id, :3] = force
        t0 = time.perf_counter()
        mujoco.mj_step(self.m, self.d)
        self.wall += time.perf_counter() - t0
        self.steps += 1
        if self.contact_time is None and any(self.pads_touching()):
            self.contact_time = float(self.d.time)
            self.contact_pose = self.object_pose()
        if self.steps % self.every == 0:
            self.rec.add(self.d.time, self.d.qpos)
            if measure_force:
                self.force_samples.append(self.pad_force())
            reason = unstable_reason(self.m, self.d)
            if reason:
                self.unstable = reason
                return False
        return True

    def follow(self, path: JointPath, phase: str, *, hold: float = 0.0) -> bool:
        self.rec.mark(phase, self.d.time)
        dt = self.m.opt.timestep
        n = int(math.ceil((path.duration + hold) / dt))
        return all(self.step(path.at((k + 1) * dt)) for k in range(n))

    def timed(self, times: np.ndarray, q: np.ndarray, phase: str) -> bool:
        self.rec.mark(phase, self.d.time)
        dt = self.m.opt.timestep
        for k in range(int(math.ceil(times[-1] / dt))):
            t = (k + 1) * dt
            target = np.array([np.interp(t, times, q[:, j]) for j in range(q.shape[1])])
            if not self.step(target):
                return False
        return True

    def wait(self, duration: float, phase: str | None = None, *, measure_force: bool = False) -> bool:
        if phase:
            self.rec.mark(phase, self.d.time)
        for _ in range(int(math.ceil(duration / self.m.opt.timestep))):
            if not self.step(None, measure_force=measure_force):
                return False
        return True

    def close(self, timeout: float, ramp: float = 0.0) -> float | None:
        """Command the fingers closed (ctrl ramped to fully closed over ``ramp`` seconds); step until they stall
        (driver speed < 0.05 rad/s for 0.1 s, after the ramp). Returns the stall time, or None on timeout."""
        self.rec.mark("close", self.d.time)
        start_ctrl = float(self.d.ctrl[self.grip_act])
        dt = self.m.opt.timestep
        quiet, start = 0, self.d.time
        while self.d.time - start < timeout:
            elapsed = self.d.time - start
            u = 1.0 if ramp <= 0 else min(1.0, (elapsed + dt) / ramp)
            self.d.ctrl[self.grip_act] = start_ctrl + u * (C.GRIPPER_CTRL_CLOSED - start_ctrl)
            if not self.step(None):
                return None
            moving = abs(self.d.qvel[self.driver_dof]) >= 0.05
            quiet = 0 if moving else quiet + 1
            if elapsed > max(0.15, ramp) and quiet * dt >= 0.1:
                return float(self.d.time)
        return None


def _tcp(scene: Scene, width: float) -> np.ndarray:
    site = scene.model.site(C.PINCH_SITE).id
    T = np.eye(4)
    T[:3, :3] = scene.data.site_xmat[site].reshape(3, 3)
    T[:3, 3] = scene.data.site_xpos[site]
    return T @ T_pinch_tcp(width)


def _pad_gap(scene: Scene) -> float:
    centres, _ = pad_frames(scene.model, scene.data)
    half = scene.model.geom_size[scene.model.geom(C.GRIPPER_PAD_GEOMS[0]).id][1]
    return float(np.linalg.norm(centres[1] - centres[0]) - 2 * half)


def execute(scene: Scene, plan: MotionPlan, config: RolloutConfig) -> RolloutOutcome:
    """Run the rollout of a checked grasp from the scene's current state (the object settled on the table)."""
    arm_adr = np.array([scene.model.jnt_qposadr[scene.model.joint(j).id] for j in C.ARM_JOINTS])
    run = _Run(scene, arm_adr)
    t_begin = float(scene.data.time)
    phases: dict[str, np.ndarray] = {"settled": run.object_pose()}
    tcp: dict[str, np.ndarray] = {}
    closed_time = None
    preshape = plan.target.preshape(config)
    scene.data.ctrl[run.grip_act] = ctrl_for_width(preshape)
    ok = run.follow(plan.approach, "approach")
    if ok and plan.descend is not None:
        ok = run.follow(plan.descend, "descend")
    if ok:
        phases["pregrasp"] = run.object_pose()
        ok = run.follow(plan.reach, "reach")
    if ok:
        ok = run.wait(config.settle_time, "settle")
        phases["grasp"] = run.object_pose()
    if ok:
        closed_time = run.close(config.close_timeout, config.close_ramp)
        ok = run.unstable is None
    if run.contact_pose is not None:
        phases["contact"] = run.contact_pose
    pads_close = run.pads_touching()
    pad_points = run.pad_points()
    closed_width = _pad_gap(scene)
    if ok:
        phases["closed"] = run.object_pose()
        tcp["closed"] = _tcp(scene, closed_width)
        ok = run.follow(plan.lift, "lift")
    if ok:
        phases["lifted"] = run.object_pose()
        tcp["lifted"] = _tcp(scene, closed_width)
        ok = run.wait(config.hold_time, "hold", measure_force=True)
    if ok:
        phases["held"] = run.object_pose()
        tcp["held"] = _tcp(scene, closed_width)
        ok = _disturb(run, plan, config, scene)
        if ok and config.disturbance.kind != "none":
            phases["disturbed"] = run.object_pose()
            tcp["disturbed"] = _tcp(scene, closed_width)
    scene.data.xfrc_applied[scene.object_body_id] = 0.0
    run.rec.mark("end", scene.data.time)
    run.rec.add(scene.data.time, scene.data.qpos)
    hold_force = float(np.mean(run.force_samples)) if run.force_samples else None
    return RolloutOutcome(run.rec, phases, tcp, run.contact_time, closed_time, pads_close, run.pads_touching(),
                          pad_points, closed_width, hold_force, run.unstable, float(scene.data.time) - t_begin,
                          run.wall, run.steps)  # fmt: skip


def _disturb(run: _Run, plan: MotionPlan, config: RolloutConfig, scene: Scene) -> bool:
    dist = config.disturbance
    if dist.kind == "none":
        return True
    if dist.kind == "shake":
        assert plan.shake is not None
        return run.timed(*plan.shake, "disturb")
    run.rec.mark("disturb", run.d.time)
    weight = GRAVITY * float(scene.model.body_mass[scene.object_body_id])
    dt = scene.model.opt.timestep
    for direction in TUG_DIRECTIONS:
        for k in range(int(math.ceil((0.1 + dist.tug_duration) / dt))):
            ramp = min(1.0, (k + 1) * dt / 0.1)
            if not run.step(None, force=direction * dist.tug_multiple * weight * ramp):
                return False
        run.d.xfrc_applied[scene.object_body_id] = 0.0
        if not run.wait(0.2):
            return False
    return True


def relative_motion(T_a_obj0: np.ndarray, T_a_obj1: np.ndarray) -> tuple[float, float]:
    """(translation [mm], rotation [deg]) between two object poses expressed in the same frame."""
    d = 1000 * float(np.linalg.norm(T_a_obj1[:3, 3] - T_a_obj0[:3, 3]))
    r = math.degrees(rotation_angle(T_a_obj0[:3, :3].T @ T_a_obj1[:3, :3]))
    return d, r


def slip(outcome: RolloutOutcome, start: str, end: str) -> tuple[float, float] | None:
    """Object motion in the TCP frame from phase ``start`` to ``end`` (mm, deg), or None if either is missing."""
    if start not in outcome.tcp or end not in outcome.tcp:
        return None
    a = invert(outcome.tcp[start]) @ pose_to_matrix(outcome.phases[start])
    b = invert(outcome.tcp[end]) @ pose_to_matrix(outcome.phases[end])
    return relative_motion(a, b)


def world_motion(outcome: RolloutOutcome, start: str, end: str) -> tuple[float, float] | None:
    """Object motion in the world from phase ``start`` to ``end`` (mm, deg), or None if either is missing."""
    if start not in outcome.phases or end not in outcome.phases:
        return None
    return relative_motion(pose_to_matrix(outcome.phases[start]), pose_to_matrix(outcome.phases[end]))
