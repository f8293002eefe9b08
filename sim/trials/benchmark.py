"""Testbed timings: scene compile, physics per step (object resting; gripper closed on a box), render per frame."""

from __future__ import annotations

import functools
import logging
import os
import platform
import statistics
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from quickgrasp.jsonrecord import JsonReader, JsonRecord, renamed
from sim import constants as C
from sim.errors import SimError
from sim.execution.stepping import check_warnings
from sim.transforms import look_at
from sim.world.objects import ObjectSpec, make_object
from sim.world.scene import CameraMount, Scene, build_scene, resting_pose

__all__ = ["BenchConfig", "BenchMachine", "ClosedGrasp", "BenchResult", "run_benchmark"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BenchConfig(JsonRecord):
    """steps: physics steps per timing; repeats: timings per number (the median is reported);
    width, height: render size [px]; frames: renders per timing; ycb_id: YCB object for the compile timing."""

    steps: int = 2000
    repeats: int = 3
    width: int = 848
    height: int = 480
    frames: int = 20
    ycb_id: str | None = "006_mustard_bottle"

    def __post_init__(self) -> None:
        if self.steps < 1 or self.repeats < 1 or self.frames < 1:
            raise SimError("BenchConfig: steps, repeats and frames must be >= 1.")
        if self.width < 1 or self.height < 1:
            raise SimError("BenchConfig: width and height must be >= 1 px.")


@dataclass(frozen=True, slots=True, kw_only=True)
class BenchMachine(JsonRecord):
    """Where the benchmark ran: CPU model and core count, Python and MuJoCo versions, the GL backend."""

    cpu: str
    cores: str
    python: str
    mujoco: str
    mujoco_gl: str = renamed("MUJOCO_GL")
    platform: str


@dataclass(frozen=True, slots=True, kw_only=True)
class ClosedGrasp(JsonRecord):
    """The gripper closed on a 0.2 kg cube: slip while held [mm/s], total pad normal force [N], contacts,
    and the real-time factor of stepping that scene."""

    slip_mm_per_s_held: float
    pad_normal_force_n: float = renamed("pad_normal_force_N")
    contacts: float
    realtime_factor_closed: float


@dataclass(frozen=True, slots=True, kw_only=True)
class BenchResult(JsonRecord):
    """Medians. Times: compile [s] per scene, physics [us/step] per scene, render [ms/frame] per mode
    (label -> value, printed as a table); the closed grasp; where it ran; what was run."""

    compile_s: dict[str, float]
    physics_us_per_step: dict[str, float]
    render_ms_per_frame: dict[str, float]
    grasp: ClosedGrasp
    machine: BenchMachine
    config: BenchConfig

    @classmethod
    def from_json(cls, data: object) -> BenchResult:
        """Read the dict ``to_json()`` wrote (``bench_sim.json``).

        Raises:
            quickgrasp.errors.InputError: a key missing or a value of the wrong type, naming its path.
        """
        return cls.from_reader(JsonReader(data, "bench_sim.json"))


def _machine() -> BenchMachine:
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return BenchMachine(
        cpu=cpu,
        cores=str(os.cpu_count()),
        python=platform.python_version(),
        mujoco=mujoco.__version__,
        mujoco_gl=os.environ.get("MUJOCO_GL", ""),
        platform=platform.platform(),
    )


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _step_time(scene: Scene, steps: int, repeats: int) -> float:
    model, data = scene.model, scene.data

    def run() -> None:
        for _ in range(steps):
            mujoco.mj_step(model, data)

    per_step = _median_time(run, repeats) / steps
    check_warnings(scene)
    return per_step * 1e6


def _closed_grasp_scene() -> tuple[Scene, float, float, float]:
    """A 0.2 kg, 4 cm cube at the pinch site of the home pose, gripper closed on it (closed with gravity off)."""
    cube = make_object(ObjectSpec("box", (0.04, 0.04, 0.04), mass=0.2))
    probe = build_scene(cube, object_pose=resting_pose(cube, xy=(0.55, 0.0)))
    pinch = probe.data.site(C.PINCH_SITE).xpos.copy()
    scene = build_scene(cube, object_pose=[pinch[0], pinch[1], pinch[2] - 0.02, 1.0, 0.0, 0.0, 0.0])
    model, data = scene.model, scene.data
    gravity = model.opt.gravity.copy()
    model.opt.gravity[:] = 0.0
    data.ctrl[model.actuator(C.GRIPPER_ACTUATOR).id] = C.GRIPPER_CTRL_CLOSED
    for _ in range(int(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    model.opt.gravity[:] = gravity
    rel0 = scene.object_pose()[:3] - data.site(C.PINCH_SITE).xpos
    for _ in range(int(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    rel1 = scene.object_pose()[:3] - data.site(C.PINCH_SITE).xpos
    pads = {model.geom(n).id for n in C.GRIPPER_PAD_GEOMS}
    force = np.zeros(6)
    normal = 0.0
    for i in range(data.ncon):
        contact = data.contact[i]
        if contact.geom1 in pads or contact.geom2 in pads:
            mujoco.mj_contactForce(model, data, i, force)
            normal += abs(force[0])
    return scene, float(1000 * np.linalg.norm(rel1 - rel0)), float(normal), float(data.ncon)


def _d455(config: BenchConfig) -> CameraMount:
    eye = (0.55, -0.55, 1.3)
    return CameraMount(C.D455_CAMERA, eye, look_at(eye, (0.55, 0.0, 0.78))[1], 58.0, config.width, config.height)


def _render_frame(renderer: mujoco.Renderer, data: mujoco.MjData, shadows: bool) -> None:
    renderer.update_scene(data, camera=C.D455_CAMERA)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
    renderer.render()


def _render_times(scene: Scene, config: BenchConfig) -> dict[str, float]:
    """RGB / depth / seg each with mujoco.Renderer (shadows, MSAA off; RGB also with both on), and a full
    sim.perception.camera D455 frame (RGB + depth + seg + noise) when that module is present."""
    mount = _d455(config)
    out: dict[str, float] = {}
    model, data = scene.model, scene.data
    mujoco.mj_forward(model, data)
    samples = model.vis.quality.offsamples
    for label, shadows, msaa in (("", False, False), ("_shadows_msaa4", True, True)):
        model.vis.quality.offsamples = 4 if msaa else 0
        try:
            renderer = mujoco.Renderer(model, height=config.height, width=config.width)
        finally:
            model.vis.quality.offsamples = samples
        with renderer:
            modes = (
                (("rgb", False, False), ("depth", True, False), ("seg", False, True))
                if not label
                else (("rgb", False, False),)
            )
            for mode, depth, seg in modes:
                renderer.enable_depth_rendering() if depth else renderer.disable_depth_rendering()
                renderer.enable_segmentation_rendering() if seg else renderer.disable_segmentation_rendering()

                frame = functools.partial(_render_frame, renderer, data, shadows)
                frame()  # warm-up: first render compiles shaders and uploads textures
                out[mode + label] = (
                    _median_time(lambda f=frame: [f() for _ in range(config.frames)], config.repeats)
                    / config.frames
                    * 1e3
                )
    from sim.perception.camera import CameraRenderer

    rng = np.random.default_rng(0)
    with CameraRenderer(model, config.width, config.height) as cam:
        cam.render(data, mount, rng=rng)
        out["d455_frame_rgb_depth_seg_noise"] = (
            _median_time(lambda: [cam.render(data, mount, rng=rng) for _ in range(config.frames)], config.repeats)
            / config.frames * 1e3
        )  # fmt: skip
    return out


def run_benchmark(config: BenchConfig = BenchConfig()) -> BenchResult:
    """Measure compile time, physics us/step and render ms/frame on this machine (see BenchResult)."""
    compile_s: dict[str, float] = {}
    box = make_object(ObjectSpec("box", (0.05, 0.07, 0.1)))
    pose = resting_pose(box, xy=(0.55, 0.0))
    t0 = time.perf_counter()
    scene = build_scene(box, object_pose=pose)
    compile_s["box_first_in_process"] = time.perf_counter() - t0
    compile_s["box"] = _median_time(lambda: build_scene(box, object_pose=pose), config.repeats)
    if config.ycb_id:
        ycb = make_object(ObjectSpec("ycb", ycb_id=config.ycb_id))
        ypose = resting_pose(ycb, xy=(0.55, 0.0))
        compile_s[config.ycb_id] = _median_time(lambda: build_scene(ycb, object_pose=ypose), config.repeats)
    physics = {"box_resting_gripper_open": _step_time(scene, config.steps, config.repeats)}
    grasp_scene, slip, force, contacts = _closed_grasp_scene()
    physics["gripper_closed_on_box"] = _step_time(grasp_scene, config.steps, config.repeats)
    grasp = ClosedGrasp(
        slip_mm_per_s_held=slip,
        pad_normal_force_n=force,
        contacts=contacts,
        realtime_factor_closed=grasp_scene.model.opt.timestep / (physics["gripper_closed_on_box"] * 1e-6),
    )
    textured = make_object(ObjectSpec("ycb", ycb_id=config.ycb_id)) if config.ycb_id else box
    render_scene = build_scene(textured, object_pose=resting_pose(textured, xy=(0.55, 0.0)), cameras=[_d455(config)])
    render = _render_times(render_scene, config)
    return BenchResult(
        compile_s=compile_s,
        physics_us_per_step=physics,
        render_ms_per_frame=render,
        grasp=grasp,
        machine=_machine(),
        config=config,
    )
