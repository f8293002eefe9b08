"""Scenario files: TOML -> frozen dataclasses (scene, object, pose sampling, camera, completion, seed) and RNG streams.

A scenario is a TOML file with a required top-level ``seed`` and optional tables; every
table maps onto a frozen dataclass whose field defaults live in code:

=================  ==========================================================
key / table        dataclass
=================  ==========================================================
``seed``           int >= 0, required: the root of every random stream
``name``           str, defaults to the file's stem
``description``    str
``[scene]``        ``sim.world.scene.SceneSpec`` (table, robot base, timestep, ...)
``[object]``       ``sim.world.objects.ObjectSpec`` (``kind`` required); ``[object.coacd]``
``[pose]``         ``PoseSampling`` (x, y offsets from the table centre, yaw)
``[camera]``       ``CameraConfig`` (preset, eye, target); ``[camera.noise]`` ``DepthNoise``
``[completion]``   ``sim.perception.completion.CompletionConfig``
=================  ==========================================================

Unknown keys and badly typed or out-of-range values raise ``ScenarioError`` naming the
file, the key and the allowed keys or values. Later trial/batch settings get their own
frozen dataclass and one more field on ``Scenario`` (e.g. ``trial: TrialConfig``); the
parser picks up any dataclass field without further code.
"""

from __future__ import annotations

import logging
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sim.config_parse import build_dataclass
from sim.constants import D455_CAMERA
from sim.errors import ScenarioError, check_generator
from sim.execution.rollout import RolloutConfig
from sim.perception.camera import D455_FOVY, D455_PRESETS, d455_intrinsics, look_at
from sim.perception.completion import CompletionConfig
from sim.perception.depth_noise import DepthNoise
from sim.transforms import yaw_quat
from sim.world.objects import ObjectSpec
from sim.world.scene import CameraMount, SceneSpec

if TYPE_CHECKING:
    from sim.world.objects import SimObject

__all__ = [
    "ScenarioError",
    "PoseSampling",
    "CameraConfig",
    "Scenario",
    "Streams",
    "STREAM_NAMES",
    "load_scenario",
    "parse_scenario",
    "scenario_digest",
    "streams",
    "sample_object_pose",
    "camera_mount",
]

log = logging.getLogger(__name__)

# Default D455 mount: 0.65 m from the aim point, 45 deg round from the far table edge toward -y
# and 40 deg above the table: beyond the 0.51 m minimum range of the 1280x720 preset, the top
# and two sides of an upright object in view, the robot (at -x) behind the object, not before it.
DEFAULT_EYE_OFFSET: tuple[float, float, float] = (0.35, -0.35, 0.42)
# The default aim point is this far above the table top at the centre of the pose ranges [m].
DEFAULT_TARGET_HEIGHT = 0.05


def _check_range(name: str, lo_hi: tuple[float, float]) -> None:
    lo, hi = lo_hi
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ScenarioError(f"[pose].{name} = [{lo}, {hi}] must be two finite numbers with low <= high")


@dataclass(frozen=True)
class PoseSampling:
    """Where the object starts: drawn once per trial from the pose stream.

    Attributes:
        x, y: ranges [m] of the offset of the object's bounding-box centre from the table
            centre (uniform); a range with low == high fixes the value.
        yaw_deg: range [deg] of the rotation about the world z axis (uniform).
        clearance: gap [m] between the object's lowest point and the table at the start (it then settles).
    """

    x: tuple[float, float] = (-0.05, 0.05)
    y: tuple[float, float] = (-0.05, 0.05)
    yaw_deg: tuple[float, float] = (-180.0, 180.0)
    clearance: float = 0.001

    def __post_init__(self) -> None:
        for name in ("x", "y", "yaw_deg"):
            _check_range(name, getattr(self, name))
        if self.yaw_deg[1] - self.yaw_deg[0] > 360.0:
            raise ScenarioError(f"[pose].yaw_deg = {list(self.yaw_deg)} spans more than 360 deg")
        if not 0.0 <= self.clearance <= 0.05:
            raise ScenarioError(f"[pose].clearance must be in [0, 0.05] m, got {self.clearance}")


@dataclass(frozen=True)
class CameraConfig:
    """The D455 of a scenario.

    Attributes:
        preset: depth resolution, "848x480" or "1280x720" (fovy 58 deg either way).
        eye: camera position, world [m]; None: the default mount (``DEFAULT_EYE_OFFSET`` from the target).
        target: aim point, world [m]; None: 5 cm above the table at the centre of the pose ranges.
        noise: the stereo depth model (``enabled = false`` renders ideal depth).
        name: MJCF camera name.
    """

    preset: str = "848x480"
    eye: tuple[float, float, float] | None = None
    target: tuple[float, float, float] | None = None
    noise: DepthNoise = field(default_factory=DepthNoise)
    name: str = D455_CAMERA

    def __post_init__(self) -> None:
        if self.preset not in D455_PRESETS:
            raise ScenarioError(f"[camera].preset = {self.preset!r} is unknown; allowed: {', '.join(D455_PRESETS)}")
        if self.eye is not None and self.target is not None and np.allclose(self.eye, self.target):
            raise ScenarioError("[camera].eye and [camera].target coincide; the camera needs a direction")


@dataclass(frozen=True)
class Scenario:
    """One scenario file, validated. See the module docstring for the tables."""

    seed: int
    object: ObjectSpec
    name: str = ""
    description: str = ""
    scene: SceneSpec = field(default_factory=SceneSpec)
    pose: PoseSampling = field(default_factory=PoseSampling)
    camera: CameraConfig = field(default_factory=CameraConfig)
    completion: CompletionConfig = field(default_factory=CompletionConfig)
    rollout: RolloutConfig = field(default_factory=RolloutConfig)

    def __post_init__(self) -> None:
        if not 0 <= self.seed < 2**63:
            raise ScenarioError(f"seed must be an integer in [0, 2**63), got {self.seed}")
        half = np.asarray(self.scene.table_size, dtype=np.float64) / 2
        for axis, name in enumerate(("x", "y")):
            lo, hi = getattr(self.pose, name)
            if lo < -half[axis] or hi > half[axis]:
                raise ScenarioError(
                    f"[pose].{name} = [{lo}, {hi}] leaves the table (offsets from its centre must lie in "
                    f"[{-half[axis]:g}, {half[axis]:g}] m for [scene].table_size = {list(self.scene.table_size)})"
                )


def parse_scenario(data: dict[str, Any], *, label: str = "<string>") -> Scenario:
    """A ``Scenario`` from a parsed TOML document; ``label`` names the source in messages."""
    try:
        if "seed" not in data:
            raise ScenarioError("missing key seed (required: an integer >= 0, the root of all random streams)")
        scenario = build_dataclass(Scenario, data)
    except ScenarioError as exc:
        raise ScenarioError(f"scenario {label}: {exc}") from None
    if not scenario.name:
        scenario = replace(scenario, name=Path(label).stem)
    return scenario


def scenario_digest(scenario: Scenario) -> str:
    """sha256 (hex, 16 characters) of the resolved scenario: every field, defaults included.

    Two files that resolve to the same scenario (comments, key order, defaults written out or not)
    have the same digest; any change of a value changes it. Results carry it so a store never mixes
    trials of different scenarios.
    """
    import dataclasses
    import hashlib
    import json

    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        if isinstance(value, Path):
            return str(value)
        return value

    text = json.dumps(plain(scenario), sort_keys=True, allow_nan=False, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises:
        ScenarioError: the file is missing or not TOML, or a key or value is bad (the message
            names the file, the key and what is allowed).
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"scenario file {path} not found (see the scenarios/ folder for examples)")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario {path.name}: not valid TOML: {exc}") from None
    return parse_scenario(data, label=path.name)


STREAM_NAMES: tuple[str, ...] = ("pose", "camera", "completion", "planner", "rollout", "truth")


@dataclass(frozen=True)
class Streams:
    """Independent random streams of one trial (``STREAM_NAMES`` order is fixed forever). ``truth`` samples the
    true surface for the testbed's own pictures and measurements; nothing the planner sees comes from it."""

    pose: np.random.Generator
    camera: np.random.Generator
    completion: np.random.Generator
    planner: np.random.Generator
    rollout: np.random.Generator
    truth: np.random.Generator


def streams(seed: int, trial: int = 0) -> Streams:
    """The random streams of trial ``trial`` of a scenario with root ``seed``.

    The trial's sequence is ``SeedSequence(seed).spawn(trial + 1)[trial]`` (built directly
    from its spawn key), and that is spawned into one child per stream, so adding a stream at
    the end never changes the others and every trial is independent of the others.
    """
    if trial < 0:
        raise ScenarioError(f"trial index must be >= 0, got {trial}")
    trial_seq = np.random.SeedSequence(seed, spawn_key=(trial,))
    children = trial_seq.spawn(len(STREAM_NAMES))
    return Streams(*(np.random.default_rng(c) for c in children))


def sample_object_pose(scenario: Scenario, obj: SimObject, rng: np.random.Generator) -> np.ndarray:
    """(7,) world pose (pos [m], quat wxyz) of the object frame: sampled offset and yaw, resting on the table.

    Draws exactly three uniforms from ``rng`` (x, y, yaw) in that order.
    """
    from sim.world.scene import resting_pose

    check_generator(rng, "sample_object_pose")
    p = scenario.pose
    dx, dy, yaw_deg = rng.uniform((p.x[0], p.y[0], p.yaw_deg[0]), (p.x[1], p.y[1], p.yaw_deg[1]))
    yaw = math.radians(yaw_deg)
    quat = yaw_quat(yaw)
    # Place the bounding-box centre (not the mesh origin, which YCB puts off-centre) at the sample.
    lo, hi = obj.visual.bounds
    centre = 0.5 * (lo[:2] + hi[:2])
    c, s = math.cos(yaw), math.sin(yaw)
    rotated = np.array([c * centre[0] - s * centre[1], s * centre[0] + c * centre[1]])
    cx, cy = scenario.scene.table_center
    xy = (cx + dx - rotated[0], cy + dy - rotated[1])
    return resting_pose(obj, xy=xy, quat=quat, spec=scenario.scene, clearance=p.clearance)


def camera_mount(scenario: Scenario) -> CameraMount:
    """The scenario's D455 as a ``CameraMount`` (explicit eye/target or the default mount)."""
    cfg = scenario.camera
    if cfg.target is not None:
        target = np.asarray(cfg.target, dtype=np.float64)
    else:
        cx, cy = scenario.scene.table_center
        p = scenario.pose
        target = np.array(
            [
                cx + 0.5 * (p.x[0] + p.x[1]),
                cy + 0.5 * (p.y[0] + p.y[1]),
                scenario.scene.table_top_z + DEFAULT_TARGET_HEIGHT,
            ]
        )
    eye = np.asarray(cfg.eye, dtype=np.float64) if cfg.eye is not None else target + DEFAULT_EYE_OFFSET
    pos, quat = look_at(eye, target)
    intr = d455_intrinsics(cfg.preset)
    return CameraMount(name=cfg.name, pos=pos, quat=quat, fovy=D455_FOVY, width=intr.width, height=intr.height)
