"""One scenario snapshot: build and settle the scene, take a D455 frame, complete the object cloud, write the files."""

from __future__ import annotations

import atexit
import json
import logging
import re
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.errors import SimError
from sim.execution.stepping import settle
from sim.perception.camera import CameraRenderer, Frame, object_mask
from sim.perception.completion import CompletedCloud, complete, partial_cloud
from sim.scenario import Scenario, camera_mount, sample_object_pose, streams
from sim.world.objects import SimObject, make_object
from sim.world.scene import CameraMount, Scene, build_scene, place_object

__all__ = [
    "Snapshot",
    "take_snapshot",
    "clear_scene_cache",
    "write_snapshot",
    "viewpoint",
    "plan_commands",
    "depth_colormap",
    "seg_colormap",
    "SNAPSHOT_FILES",
]

log = logging.getLogger(__name__)

SNAPSHOT_FILES: tuple[str, ...] = (
    "rgb.png",
    "depth.png",
    "depth.npy",
    "seg.png",
    "cloud.ply",
    "observed.ply",
    "camera.json",
)


@dataclass(frozen=True)
class Snapshot:
    """Everything ``take_snapshot`` made.

    Attributes:
        scenario: the scenario; trial: its trial index.
        obj: the object; scene: the settled scene; camera: the D455 mount.
        frame: the D455 frame; cloud: the completed object cloud (world frame).
        timings: seconds per step ("object", "scene", "settle", "render", "completion").
    """

    scenario: Scenario
    trial: int
    obj: SimObject
    scene: Scene
    camera: CameraMount
    frame: Frame
    cloud: CompletedCloud
    timings: dict[str, float]


def take_snapshot(scenario: Scenario, *, trial: int = 0, status: Callable[[str], None] | None = None) -> Snapshot:
    """Build the scenario's scene for ``trial``, settle it, render the D455 and complete the cloud.

    Args:
        scenario: the validated scenario.
        trial: trial index (selects the random streams, see ``sim.scenario.streams``).
        status: called with a short message before each step (a CLI prints it).

    Raises:
        SimError: an asset is missing, the scene does not build, or the object is not visible.
    """
    say = status or (lambda msg: None)
    timings: dict[str, float] = {}
    rng = streams(scenario.seed, trial)

    def step(name: str, msg: str, fn):
        say(msg)
        t0 = time.perf_counter()
        out = fn()
        timings[name] = time.perf_counter() - t0
        return out

    cached = _cache_get(scenario)
    if cached is not None:
        obj, scene, renderer = cached
        pose = sample_object_pose(scenario, obj, rng.pose)
        mount = camera_mount(scenario)
        step("scene", "placing the object in the cached scene", lambda: place_object(scene, pose))
    else:
        obj = step("object", f"object {scenario.object.name}", lambda: make_object(scenario.object))
        pose = sample_object_pose(scenario, obj, rng.pose)
        mount = camera_mount(scenario)
        scene = step(
            "scene",
            "composing the scene",
            lambda: build_scene(obj, object_pose=pose, cameras=[mount], spec=scenario.scene),
        )
        renderer = CameraRenderer(scene.model, mount.width, mount.height)
        _cache_put(scenario, obj, scene, renderer)
    step("settle", "settling the object", lambda: settle(scene))
    noise = scenario.camera.noise
    cam_rng = rng.camera if noise.enabled else None
    frame = step(
        "render",
        f"rendering the D455 ({mount.width}x{mount.height})",
        lambda: renderer.render(scene.data, mount, rng=cam_rng, noise=noise),
    )
    cloud = step(
        "completion",
        f"completing the cloud ({scenario.completion.method})",
        lambda: complete(
            scenario.completion,
            scene=scene,
            frame=frame,
            camera=mount,
            obj=obj,
            rng=rng.completion,
            camera_rng=cam_rng,
            noise=noise,
        ),
    )
    log.info(
        "snapshot %s trial %d: %d cloud points (%d observed)", scenario.name, trial, len(cloud.points), cloud.n_observed
    )
    return Snapshot(scenario, trial, obj, scene, mount, frame, cloud, timings)


# Scenes kept per process, keyed by what the model depends on (object, scene, camera): trials of one
# object reuse the compiled model and its GL context instead of building both again (compile 60-130 ms,
# a renderer 100-300 ms on the CPU). Two entries: a batch alternating two objects still hits.
_CACHE_SIZE = 2
_CACHE: OrderedDict[str, tuple[SimObject, Scene, CameraRenderer]] = OrderedDict()


def _cache_key(scenario: Scenario) -> str:
    return repr((scenario.object, scenario.scene, scenario.camera))


def _cache_get(scenario: Scenario) -> tuple[SimObject, Scene, CameraRenderer] | None:
    key = _cache_key(scenario)
    entry = _CACHE.get(key)
    if entry is not None:
        _CACHE.move_to_end(key)
    return entry


def _cache_put(scenario: Scenario, obj: SimObject, scene: Scene, renderer: CameraRenderer) -> None:
    _CACHE[_cache_key(scenario)] = (obj, scene, renderer)
    while len(_CACHE) > _CACHE_SIZE:
        _, (_, _, old) = _CACHE.popitem(last=False)
        old.close()


@atexit.register
def clear_scene_cache() -> None:
    """Drop the cached scenes and free their GL contexts (tests use it to compare cold and warm runs)."""
    while _CACHE:
        _, (_, _, renderer) = _CACHE.popitem()
        renderer.close()


def depth_colormap(depth: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(H, W, 3) uint8 turbo colour map of ``depth`` [m] over [lo, hi]; invalid (0) pixels black."""
    from matplotlib import colormaps

    t = np.clip((depth.astype(np.float64) - lo) / max(hi - lo, 1e-9), 0.0, 1.0)
    rgb = (colormaps["turbo"](t)[..., :3] * 255).round().astype(np.uint8)
    rgb[depth <= 0] = 0
    return rgb


def _depth_figure(depth: np.ndarray, lo: float, hi: float, path: Path) -> None:
    """depth.png: the colour-mapped image at native resolution above a labelled colour bar [m]."""
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    h, w = depth.shape
    bar_px = 80
    fig = Figure(figsize=(w / 100, (h + bar_px) / 100), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, bar_px / (h + bar_px), 1, h / (h + bar_px)))
    ax.imshow(depth_colormap(depth, lo, hi), interpolation="nearest")
    ax.set_axis_off()
    cax = fig.add_axes((0.08, 46 / (h + bar_px), 0.84, 14 / (h + bar_px)))
    fig.colorbar(
        ScalarMappable(norm=Normalize(lo, hi), cmap=colormaps["turbo"]),
        cax=cax,
        orientation="horizontal",
        label="depth along the optical axis [m]  (black: invalid)",
    )
    fig.savefig(path, dpi=100)


def seg_colormap(seg: np.ndarray, object_geom_ids: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: object geoms white, every other geom a fixed muted colour by id, background black."""
    from matplotlib import colormaps

    n = int(seg.max(initial=0)) + 2
    ids = np.arange(n - 1)
    hues = (ids * 0.618033988749895) % 1.0  # golden-ratio hues: neighbouring ids differ, stable per id
    lut = np.zeros((n, 3), dtype=np.uint8)
    lut[1:] = (40 + 150 * colormaps["hsv"](hues)[:, :3]).astype(np.uint8)
    obj = np.asarray(object_geom_ids, dtype=np.int64)
    lut[obj[obj < n - 1] + 1] = 255
    return lut[seg + 1]


def viewpoint(snap: Snapshot) -> np.ndarray:
    """(3,) world position [m] of the D455's optical centre (the planner's ``viewpoint``)."""
    return np.asarray(snap.frame.T_world_cam[:3, 3], dtype=np.float64).copy()


def plan_commands(snap: Snapshot, out: str | Path) -> list[str]:
    """The ``quickgrasp plan`` command lines for the files ``write_snapshot`` wrote into ``out``: the
    completed cloud, and the observed-only cloud with the camera as its viewpoint."""
    import shlex

    out = Path(out)
    eye = " ".join(f"{v:.6f}" for v in viewpoint(snap))
    return [
        f"quickgrasp plan {shlex.quote(str(out / 'cloud.ply'))}",
        f"quickgrasp plan {shlex.quote(str(out / 'observed.ply'))} --viewpoint {eye}",
    ]


def write_snapshot(snap: Snapshot, out: str | Path) -> dict[str, Path]:
    """Write ``SNAPSHOT_FILES`` into ``out`` (created); returns name -> path.

    ``cloud.ply`` is the completed cloud with per-point confidence, ``observed.ply`` the object pixels of the
    D455 frame alone; ``camera.json`` holds the camera position as ``viewpoint_world``.
    """
    import imageio.v3 as iio

    from quickgrasp.fileio import atomic_path, atomic_write_text
    from quickgrasp.io import save_ply

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    frame = snap.frame
    paths = {name: out / name for name in SNAPSHOT_FILES}
    with atomic_path(paths["rgb.png"]) as tmp:
        iio.imwrite(tmp, frame.rgb)
    valid = frame.depth[frame.depth > 0]
    if len(valid) == 0:
        raise SimError("the depth image has no valid pixel; move the camera beyond the minimum range")
    mask = object_mask(frame, snap.scene.object_geom_ids)
    lo, hi = (float(v) for v in np.percentile(valid, [1, 99]))
    obj_depth = frame.depth[mask & (frame.depth > 0)]
    if len(obj_depth):  # spend the colours on the workspace: up to 0.5 m behind the object
        hi = min(hi, float(obj_depth.max()) + 0.5)
    with atomic_path(paths["depth.png"]) as tmp:
        _depth_figure(frame.depth, lo, hi, tmp)
    with atomic_path(paths["depth.npy"]) as tmp:
        np.save(tmp, frame.depth)
    with atomic_path(paths["seg.png"]) as tmp:
        iio.imwrite(tmp, seg_colormap(frame.seg, snap.scene.object_geom_ids))
    comment = "QuickGrasp object cloud, world frame [m]"
    save_ply(
        paths["cloud.ply"], snap.cloud.points, confidence=snap.cloud.confidence, precision="float", comment=comment
    )
    observed = partial_cloud(frame, snap.scene.object_geom_ids)
    save_ply(paths["observed.ply"], observed, precision="float", comment=comment)
    info = {
        "scenario": snap.scenario.name,
        "trial": snap.trial,
        "seed": snap.scenario.seed,
        "camera": snap.camera.name,
        "intrinsics": frame.intrinsics.to_dict(),
        "K": frame.intrinsics.K.tolist(),
        "T_world_cam": frame.T_world_cam.tolist(),
        "T_world_cam_convention": "optical frame (OpenCV): x right, y down, z forward; world [m]",
        "viewpoint_world": viewpoint(snap).tolist(),
        "viewpoint": "camera position, world [m]: quickgrasp plan observed.ply --viewpoint X Y Z",
        "depth": "along the optical axis [m], 0 = invalid; depth.npy holds the float32 image",
        "depth_png_range_m": [lo, hi],
        "mujoco_camera": {
            "pos": list(snap.camera.pos),
            "quat_wxyz": list(snap.camera.quat),
            "fovy_deg": snap.camera.fovy,
        },
        "object": {
            "name": snap.obj.name,
            "pose_world": snap.scene.object_pose().tolist(),
            "geom_ids": snap.scene.object_geom_ids.tolist(),
            "mask_pixels": int(mask.sum()),
            "valid_mask_pixels": int((mask & (frame.depth > 0)).sum()),
        },
        "cloud": {"method": snap.cloud.method, "points": len(snap.cloud.points), "observed": snap.cloud.n_observed},
        "observed_cloud": {
            "file": "observed.ply",
            "points": len(observed),
            "what": "the D455's object pixels only (no completion), world frame [m]",
        },
        "timings_s": snap.timings,
    }
    text = json.dumps(info, indent=2)
    # One line per innermost list of numbers (matrix rows, vectors) keeps the file readable.
    text = re.sub(
        r"\[\s+([-+0-9.eE,\s]+?)\s+\]",
        lambda mt: "[" + ", ".join(x.strip() for x in mt.group(1).split(",")) + "]",
        text,
    )
    atomic_write_text(paths["camera.json"], text + "\n")
    return paths
