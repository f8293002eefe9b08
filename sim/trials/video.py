"""Trial videos, key-frame sheets and single frames, rendered after the rollout from its recorded states.

Every frame sets ``qpos`` on a private ``MjData`` and runs ``mj_forward``: physics is never stepped here,
and the scene's own data is left untouched. The overview camera (``sim.constants.OVERVIEW_CAMERA``)
fills the frame; the D455 view is an inset in the lower right; the planned grasp is drawn into both 3-D
scenes as user geoms (contact spheres, inward-normal arrows ending at the contacts, the closing axis,
and a ghost gripper: pad outlines on a U-shaped finger/palm frame), and a text strip on top
names the trial, the phase and the simulated time above a phase timeline.

Rendering is CPU-bound under OSMesa: shadows and MSAA are off (3-7x slower; ``scripts/bench_sim.py``). Videos are H.264
(libx264, yuv420p) through the ffmpeg binary that ``imageio-ffmpeg`` ships.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import imageio.v3 as iio
import imageio_ffmpeg
import mujoco
import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

from quickgrasp.gripper import ROBOTIQ_2F85, GripperSpec
from quickgrasp.result import Grasp
from sim import constants as C
from sim.errors import SimError
from sim.execution.recording import Recording
from sim.world.scene import CameraMount, Scene

__all__ = [
    "PlannedGraspOverlay",
    "VideoInfo",
    "render_trial_video",
    "contact_sheet",
    "render_frame",
    "key_frame_times",
    "OVERLAY_COLORS",
]

log = logging.getLogger(__name__)

# RGBA of the overlay parts (float32 for MuJoCo). Contacts are a saturated green found nowhere else in
# the scene (table brown, object orange, robot grey), so a viewer (and the test) can pick them out.
OVERLAY_COLORS: dict[str, tuple[float, float, float, float]] = {
    "contact": (0.10, 1.00, 0.20, 1.0),
    "normal": (1.00, 0.90, 0.10, 1.0),
    "axis": (0.10, 0.85, 1.00, 1.0),
    "ghost_frame": (0.10, 0.85, 1.00, 0.85),
}
CONTACT_RADIUS = 0.007  # [m]: visible at the overview distance (~1.6 m), smaller than a 22 mm pad
NORMAL_LENGTH = 0.05  # [m]: arrows start this far outside the surface and end at the contact
NORMAL_WIDTH = 0.0025  # [m]
FRAME_WIDTH = 0.002  # [m]: the ghost gripper's capsules and the closing axis
PAD_THICKNESS = 0.006  # [m]: ghost pad extent along the closing axis (the 2F-85 silicone pad is ~ 5 mm)
INSET_FRACTION = 1.0 / 3.0  # inset width / frame width
PHASE_COLORS: tuple[tuple[int, int, int], ...] = (
    (90, 160, 230),
    (120, 200, 120),
    (240, 170, 60),
    (220, 90, 90),
    (170, 120, 220),
    (90, 200, 200),
)


@dataclass(frozen=True)
class PlannedGraspOverlay:
    """The planned grasp to draw into the scene, all in the world frame.

    Attributes:
        contacts: (k, 3) float64 planned contact points, world [m].
        normals: (k, 3) float64 unit inward surface normals at the contacts (into the object), world.
        transform_tcp_to_world: (4, 4) float64 planned TCP pose: origin at the pad centre between the
            contacts, x along the closing axis (finger 1 -> finger 2), z along the approach, world [m].
        width: planned opening, contact to contact [m].
        gripper: pad and finger sizes of the ghost gripper (``quickgrasp.gripper.GripperSpec``).
    """

    contacts: np.ndarray
    normals: np.ndarray
    transform_tcp_to_world: np.ndarray
    width: float
    gripper: GripperSpec = ROBOTIQ_2F85

    def __post_init__(self) -> None:
        contacts = np.array(self.contacts, dtype=np.float64)
        normals = np.array(self.normals, dtype=np.float64)
        if contacts.ndim != 2 or contacts.shape[1] != 3 or len(contacts) == 0 or not np.all(np.isfinite(contacts)):
            raise SimError(
                f"PlannedGraspOverlay.contacts must be a finite (k, 3) array [m], got shape {contacts.shape}."
            )
        if normals.shape != contacts.shape or not np.all(np.isfinite(normals)):
            raise SimError(
                f"PlannedGraspOverlay.normals must be finite and shaped like contacts {contacts.shape}, "
                f"got {normals.shape}."
            )
        norms = np.linalg.norm(normals, axis=1)
        if np.any(norms < 1e-9):
            raise SimError("PlannedGraspOverlay.normals must be non-zero (inward unit normals).")
        T = np.array(self.transform_tcp_to_world, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise SimError(f"PlannedGraspOverlay.transform_tcp_to_world must be a finite (4, 4) pose, got {T.shape}.")
        R = T[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise SimError("PlannedGraspOverlay.transform_tcp_to_world must hold a rotation (orthonormal, det +1).")
        width = float(self.width)
        if not (np.isfinite(width) and width >= 0.0):
            raise SimError(f"PlannedGraspOverlay.width must be a finite opening >= 0 [m], got {self.width!r}.")
        for name, value in (
            ("contacts", contacts),
            ("normals", normals / norms[:, None]),
            ("transform_tcp_to_world", T),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "width", width)

    def transformed(self, T: npt.ArrayLike) -> PlannedGraspOverlay:
        """The overlay moved by the rigid transform ``T`` (4, 4), world -> world."""
        T = np.asarray(T, dtype=np.float64)
        R = T[:3, :3]
        return PlannedGraspOverlay(
            contacts=self.contacts @ R.T + T[:3, 3],
            normals=self.normals @ R.T,
            transform_tcp_to_world=T @ self.transform_tcp_to_world,
            width=self.width,
            gripper=self.gripper,
        )

    @classmethod
    def from_grasp(cls, grasp: Grasp, *, gripper: GripperSpec = ROBOTIQ_2F85) -> PlannedGraspOverlay:
        """From one ranked grasp of a plan (``plan.best``, a :class:`quickgrasp.result.Grasp`).

        The plan must have been made on a world-frame cloud (as ``sim.trials.snapshot`` makes it).
        """
        return cls(
            contacts=grasp.contacts,
            normals=grasp.normals,
            transform_tcp_to_world=grasp.pose,
            width=grasp.width,
            gripper=gripper,
        )


@dataclass(frozen=True)
class VideoInfo:
    """What ``render_trial_video`` wrote.

    Attributes:
        path: the mp4; frames: frame count; fps: frames per video second; size: (width, height) [px];
        speed: simulated seconds per video second; sim_span: (first, last) simulated time shown [s];
        render_s: wall time of rendering and encoding [s].
    """

    path: Path
    frames: int
    fps: float
    size: tuple[int, int]
    speed: float
    sim_span: tuple[float, float]
    render_s: float

    @property
    def duration_s(self) -> float:
        """Video length [s]."""
        return self.frames / self.fps

    @property
    def ms_per_frame(self) -> float:
        """Mean wall time per frame, rendering and encoding [ms]."""
        return 1000.0 * self.render_s / max(self.frames, 1)


# --- Overlay geoms ---------------------------------------------------------------------------------


def _add_geom(scn: mujoco.MjvScene, rgba: Sequence[float]) -> mujoco.MjvGeom | None:
    if scn.ngeom >= scn.maxgeom:
        log.warning("mjvScene is full (%d geoms): overlay truncated", scn.maxgeom)
        return None
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(
        g,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.zeros(3),
        np.zeros(3),
        np.eye(3).reshape(-1),
        np.asarray(rgba, dtype=np.float32),
    )
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    g.emission = 0.5  # lit or not, the overlay keeps its colour
    g.transparent = int(rgba[3] < 1.0)
    scn.ngeom += 1
    return g


def _connector(
    scn: mujoco.MjvScene, kind: int, width: float, a: np.ndarray, b: np.ndarray, rgba: Sequence[float]
) -> None:
    g = _add_geom(scn, rgba)
    if g is not None:
        mujoco.mjv_connector(g, kind, width, np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))


def _ghost_pads(overlay: PlannedGraspOverlay) -> list[np.ndarray]:
    """Pad centres in the TCP frame, (3,) each [m]: finger 1 on -x, finger 2 (or B and C of a pinch) on +x."""
    grip = overlay.gripper
    x = overlay.width / 2 + PAD_THICKNESS / 2
    if grip.contact_model == "pinch3":
        s = grip.pinch_spacing / 2
        return [np.array([-x, 0.0, 0.0]), np.array([x, -s, 0.0]), np.array([x, s, 0.0])]
    return [np.array([-x, 0.0, 0.0]), np.array([x, 0.0, 0.0])]


def add_overlay(scn: mujoco.MjvScene, overlay: PlannedGraspOverlay) -> None:
    """Append the planned grasp to ``scn`` as user geoms (call after ``update_scene``)."""
    col = OVERLAY_COLORS
    T = overlay.transform_tcp_to_world
    R, o = T[:3, :3], T[:3, 3]
    grip = overlay.gripper
    # Ghost gripper: pad outlines at the planned opening, fingers running back from them along -z
    # (toward the palm) and the palm bar joining them.
    back = grip.finger_length
    hy, hz = grip.pad_width / 2, grip.pad_height / 2
    for p in _ghost_pads(overlay):
        # Each pad as the outline of its back face: a filled box would hide the contact sphere inside it.
        xb = p[0] + np.sign(p[0]) * PAD_THICKNESS / 2
        rim = [
            o + R @ np.array([xb, p[1] + sy * hy, p[2] + sz * hz]) for sy, sz in ((-1, -1), (1, -1), (1, 1), (-1, 1))
        ]
        for a, b in zip(rim, rim[1:] + rim[:1]):
            _connector(scn, mujoco.mjtGeom.mjGEOM_CAPSULE, FRAME_WIDTH / 2, a, b, col["ghost_frame"])
    xf = overlay.width / 2 + PAD_THICKNESS
    corners = [o + R @ np.array([sx * xf, 0.0, -back]) for sx in (-1.0, 1.0)]
    for sx, corner in zip((-1.0, 1.0), corners):
        _connector(
            scn,
            mujoco.mjtGeom.mjGEOM_CAPSULE,
            FRAME_WIDTH,
            o + R @ np.array([sx * xf, 0.0, 0.0]),
            corner,
            col["ghost_frame"],
        )
    _connector(scn, mujoco.mjtGeom.mjGEOM_CAPSULE, FRAME_WIDTH, corners[0], corners[1], col["ghost_frame"])
    # Approach: from the palm bar's middle to the TCP; closing axis: through the TCP between the pads.
    _connector(scn, mujoco.mjtGeom.mjGEOM_ARROW, FRAME_WIDTH, o + R @ np.array([0.0, 0.0, -back]), o, col["axis"])
    _connector(scn, mujoco.mjtGeom.mjGEOM_CAPSULE, FRAME_WIDTH / 2, o - R[:, 0] * xf, o + R[:, 0] * xf, col["axis"])
    # Contacts and their inward normals: each arrow starts outside the surface and ends at its contact.
    for c, n in zip(overlay.contacts, overlay.normals):
        _connector(
            scn, mujoco.mjtGeom.mjGEOM_ARROW, NORMAL_WIDTH, c - NORMAL_LENGTH * n, c - CONTACT_RADIUS * n, col["normal"]
        )
        g = _add_geom(scn, col["contact"])
        if g is not None:
            mujoco.mjv_initGeom(
                g,
                mujoco.mjtGeom.mjGEOM_SPHERE,
                np.array([CONTACT_RADIUS, 0.0, 0.0]),
                c,
                np.eye(3).reshape(-1),
                np.asarray(col["contact"], dtype=np.float32),
            )
            g.category, g.emission = mujoco.mjtCatBit.mjCAT_DECOR, 0.5


# --- Views and frames ------------------------------------------------------------------------------


def _even(n: float) -> int:
    return max(2, int(round(n / 2.0)) * 2)


def _check_size(size: Sequence[int], what: str) -> tuple[int, int]:
    w, h = (int(v) for v in size)
    if w < 16 or h < 16 or w % 2 or h % 2:
        raise SimError(
            f"{what} must be even and at least 16 x 16 px (H.264 yuv420p halves the chroma), "
            f"got {size!r}; e.g. (960, 540)."
        )
    return w, h


def _camera_id(model: mujoco.MjModel, camera: str | CameraMount) -> int:
    name = camera.name if isinstance(camera, CameraMount) else str(camera)
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cam < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise SimError(f"camera {name!r} is not in the scene; it has {names}. Pass the mount given to build_scene.")
    return int(cam)


def _object_pose(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(4, 4) world pose of the object body (after ``mj_forward``)."""
    body = model.body(C.OBJECT_BODY).id
    T = np.eye(4)
    T[:3, :3] = data.xmat[body].reshape(3, 3)
    T[:3, 3] = data.xpos[body]
    return T


def _main_camera(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: str | CameraMount,
    zoom: float,
    target: np.ndarray | None = None,
) -> int | mujoco.MjvCamera:
    """The fixed camera itself (zoom 1), or a free camera on its line of sight to ``target`` (default:
    the object's centre of mass, ``data`` at the first frame), ``zoom`` times closer."""
    cam = _camera_id(model, camera)
    if zoom == 1.0:
        return cam
    eye = data.cam_xpos[cam]
    if target is None:
        target = data.xipos[model.body(C.OBJECT_BODY).id]
    forward = target - eye
    dist = float(np.linalg.norm(forward))
    forward = forward / dist
    free = mujoco.MjvCamera()
    free.type = mujoco.mjtCamera.mjCAMERA_FREE
    free.lookat[:] = target
    free.distance = dist / zoom
    free.azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
    free.elevation = float(np.degrees(np.arcsin(np.clip(forward[2], -1.0, 1.0))))
    return free


class _View:
    """One off-screen renderer of one camera at one size (shadows and MSAA off)."""

    def __init__(self, model: mujoco.MjModel, camera: int | mujoco.MjvCamera, width: int, height: int) -> None:
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise SimError(
                f"frame {width}x{height} exceeds the model's offscreen buffer {model.vis.global_.offwidth}x"
                f"{model.vis.global_.offheight}; build the scene with a larger SceneSpec.overview_size"
            )
        self.camera = camera
        samples = model.vis.quality.offsamples
        model.vis.quality.offsamples = 0  # MSAA off: read once when the GL context is made
        try:
            self.renderer = mujoco.Renderer(model, height=height, width=width)
        except mujoco.FatalError as exc:
            raise SimError(
                f"no off-screen OpenGL context ({exc}); set MUJOCO_GL=osmesa (CPU) or egl before Python imports mujoco"
            ) from exc
        finally:
            model.vis.quality.offsamples = samples
        self.option = mujoco.MjvOption()
        self.option.sitegroup[:] = 0  # sites are bookkeeping, not matter
        self.option.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = False

    def render(self, data: mujoco.MjData, overlay: PlannedGraspOverlay | None) -> np.ndarray:
        r = self.renderer
        r.update_scene(data, camera=self.camera, scene_option=self.option)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        if overlay is not None:
            add_overlay(r.scene, overlay)
        return r.render()

    def close(self) -> None:
        self.renderer.close()


def _font(px: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=px)  # Pillow's bundled FreeType font
    except (TypeError, OSError):  # Pillow without FreeType: its fixed bitmap font
        return ImageFont.load_default()


class _Compositor:
    """Overview + D455 inset + text strip for one frame size; closes its renderers on exit.

    ``carry``: the overlay moves with the object from the recording's first sample on (the planned
    contacts stay on the object's surface if it is pushed or lifted); otherwise it stays where planned.
    """

    def __init__(
        self,
        scene: Scene,
        recording: Recording,
        size: tuple[int, int],
        *,
        d455: CameraMount | None,
        grasp: PlannedGraspOverlay | None,
        title: str,
        zoom: float,
        carry: bool,
    ) -> None:
        if not (np.isfinite(zoom) and zoom > 0):
            raise SimError(f"zoom must be a positive factor (1 = the overview camera itself), got {zoom!r}.")
        times, qpos = _samples(recording)
        self.model = scene.model
        self.data = mujoco.MjData(scene.model)  # private: the scene's own data is not disturbed
        self.data.qpos[:] = qpos[0]
        mujoco.mj_forward(self.model, self.data)
        self.T_obj0_inv = np.linalg.inv(_object_pose(self.model, self.data)) if carry else None
        self.width, self.height = size
        self.grasp, self.title = grasp, title
        self.phases = list(recording.phases)
        self.span = (float(times[0]), float(times[-1]))
        self.views: list[_View] = []
        self.main = self._open(_main_camera(self.model, self.data, C.OVERVIEW_CAMERA, zoom), self.width, self.height)
        self.inset: _View | None = None
        if d455 is not None:
            iw = _even(self.width * INSET_FRACTION)
            ih = _even(iw * d455.height / d455.width)
            self.inset = self._open(_camera_id(self.model, d455), iw, ih)
            self.inset_size = (iw, ih)
        self.font_px = max(10, self.height // 28)
        self.font = _font(self.font_px)
        self.small = _font(max(9, int(self.font_px * 0.8)))  # the inset's label

    def _open(self, camera: int | mujoco.MjvCamera, w: int, h: int) -> _View:
        view = _View(self.model, camera, w, h)
        self.views.append(view)
        return view

    def __enter__(self) -> _Compositor:
        return self

    def __exit__(self, *exc: object) -> None:
        for view in self.views:
            view.close()
        self.views.clear()

    def frame(self, qpos: np.ndarray, t: float | None) -> np.ndarray:
        """(H, W, 3) uint8 composed frame at state ``qpos``; ``t`` [s] labels the strip (None: no strip)."""
        self.data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self.data)
        grasp = self.grasp
        if grasp is not None and self.T_obj0_inv is not None:
            grasp = grasp.transformed(_object_pose(self.model, self.data) @ self.T_obj0_inv)
        img = self.main.render(self.data, grasp).copy()
        pil = Image.fromarray(img)
        draw = ImageDraw.Draw(pil, "RGBA")
        if self.inset is not None:
            sub = self.inset.render(self.data, grasp)
            iw, ih = self.inset_size
            m = max(4, self.width // 120)
            x0, y0 = self.width - iw - m, self.height - ih - m
            draw.rectangle([x0 - 2, y0 - 2, x0 + iw + 1, y0 + ih + 1], fill=(255, 255, 255, 255))
            pil.paste(Image.fromarray(sub), (x0, y0))
            lx0, ly0, lx1, ly1 = draw.textbbox((x0 + 3, y0 + 2), "D455", font=self.small)
            draw.rectangle([x0, y0, lx1 + 3, ly1 + 3], fill=(0, 0, 0, 160))
            draw.text((x0 + 3, y0 + 2), "D455", font=self.small, fill=(255, 255, 255, 255))
        if t is not None:
            self._strip(draw, t)
        return np.asarray(pil)

    def _strip(self, draw: ImageDraw.ImageDraw, t: float) -> None:
        """Title, phase and time on a dark band at the top, a phase timeline under them."""
        px = self.font_px
        pad = max(3, px // 3)
        bar_h = max(3, px // 3)
        band = pad + px + pad + bar_h + pad
        draw.rectangle([0, 0, self.width, band], fill=(0, 0, 0, 150))
        phase = _phase_at(self.phases, t) or "-"
        right = f"{phase}   t = {t:5.2f} s"
        rw = draw.textlength(right, font=self.font)
        draw.text((self.width - rw - 2 * pad, pad - 1), right, font=self.font, fill=(255, 255, 255, 255))
        if self.title:
            draw.text((2 * pad, pad - 1), self.title, font=self.font, fill=(255, 255, 255, 255))
        t0, t1 = self.span
        if t1 <= t0:
            return
        x_lo, x_hi = 2 * pad, self.width - 2 * pad
        y = pad + px + pad

        def x_of(s: float) -> float:
            return x_lo + (x_hi - x_lo) * (min(max(s, t0), t1) - t0) / (t1 - t0)

        draw.rectangle([x_lo, y, x_hi, y + bar_h], fill=(80, 80, 80, 255))
        for i, (_name, start) in enumerate(self.phases):
            end = self.phases[i + 1][1] if i + 1 < len(self.phases) else t1
            color = PHASE_COLORS[i % len(PHASE_COLORS)]
            draw.rectangle([x_of(start), y, x_of(end), y + bar_h], fill=(*color, 255))
        xc = x_of(t)
        draw.rectangle([xc - 1, y - 2, xc + 1, y + bar_h + 2], fill=(255, 255, 255, 255))


def _phase_at(phases: Sequence[tuple[str, float]], t: float) -> str:
    name = ""
    for phase, start in phases:
        if start <= t + 1e-12:
            name = phase
    return name


def render_frame(
    scene: Scene,
    qpos: npt.ArrayLike,
    camera: str | CameraMount = C.OVERVIEW_CAMERA,
    size: tuple[int, int] = (960, 540),
    overlay: PlannedGraspOverlay | None = None,
    *,
    zoom: float = 1.0,
    target: npt.ArrayLike | None = None,
) -> np.ndarray:
    """One plain view of state ``qpos`` (no inset, no text), e.g. for a paper's picture grid.

    Args:
        scene: the compiled scene (its data is not changed).
        qpos: (nq,) generalised positions, e.g. a ``Recording`` sample.
        camera: a camera of the scene, by name or by its mount (default: the overview camera).
        size: (width, height) [px], at most the scene's offscreen buffer.
        overlay: the planned grasp to draw in (where it is given, world frame), or None.
        zoom: 1 renders the camera itself; > 1 moves a free camera along its line of sight to the
            object's centre of mass, that many times closer (same viewing direction).
        target: (3,) world point [m] the zoomed camera looks at instead of the object's centre of mass
            in this state: frames of one trial zoomed on one point show the object move (a lift).

    Returns:
        (H, W, 3) uint8 RGB image.
    """
    q = np.asarray(qpos, dtype=np.float64).reshape(-1)
    if q.shape != (scene.model.nq,) or not np.all(np.isfinite(q)):
        raise SimError(f"qpos must be {scene.model.nq} finite numbers (the model's nq), got shape {q.shape}.")
    w, h = int(size[0]), int(size[1])
    if w < 1 or h < 1:
        raise SimError(f"size must be positive pixels (width, height), got {size!r}.")
    if not (np.isfinite(zoom) and zoom > 0):
        raise SimError(f"zoom must be a positive factor (1 = the camera itself), got {zoom!r}.")
    aim = None
    if target is not None:
        aim = np.asarray(target, dtype=np.float64).reshape(-1)
        if aim.shape != (3,) or not np.all(np.isfinite(aim)):
            raise SimError(f"target must be a finite world point (x, y, z) [m], got {target!r}.")
    data = mujoco.MjData(scene.model)
    data.qpos[:] = q
    mujoco.mj_forward(scene.model, data)
    view = _View(scene.model, _main_camera(scene.model, data, camera, zoom, aim), w, h)
    try:
        return view.render(data, overlay).copy()
    finally:
        view.close()


# --- Video and contact sheet -----------------------------------------------------------------------


def _samples(recording: Recording) -> tuple[np.ndarray, np.ndarray]:
    times, qpos = recording.arrays()
    if len(times) == 0:
        raise SimError("the recording has no samples; record qpos during the rollout (Recording.add).")
    return times, qpos


def render_trial_video(
    scene: Scene,
    recording: Recording,
    path: str | Path,
    *,
    d455: CameraMount | None,
    grasp: PlannedGraspOverlay | None,
    fps: float = 30.0,
    size: tuple[int, int] = (960, 540),
    speed: float = 1.0,
    title: str = "",
    zoom: float = 2.0,
    carry: bool = True,
    crf: int = 23,
) -> VideoInfo:
    """Render ``recording`` to an H.264 mp4: overview camera, D455 inset, planned grasp, phase strip.

    Args:
        scene: the scene the rollout ran in (its data is not changed).
        recording: the rollout's states; frames show the latest sample at or before each frame time.
        path: the .mp4 to write (parent folders are made; written to a ``.part`` file, then renamed).
        d455: the D455 mount (a camera of the scene) for the inset, or None for no inset.
        grasp: the planned grasp drawn into the scene, or None.
        fps: frames per video second.
        size: (width, height) [px], even, at most the scene's offscreen buffer (SceneSpec.overview_size).
        speed: simulated seconds per video second (2.0 plays a 10 s trial in 5 s).
        title: text on the left of the strip (e.g. "box - quickgrasp - trial 3").
        zoom: 1 is the overview camera itself; > 1 a free camera on its line of sight to the object,
            that many times closer (the default 2 frames the gripper over the object and a 15 cm lift).
        carry: move the overlay with the object from the first sample on (True), or keep it where planned.
        crf: libx264 constant rate factor (lower is better and larger; 18-28 is sensible).

    Returns:
        What was written (frame count, size, wall time).

    Raises:
        SimError: empty recording, bad size, unknown camera, or ffmpeg failed.
    """
    if not (np.isfinite(fps) and fps > 0) or not (np.isfinite(speed) and speed > 0):
        raise SimError(f"fps and speed must be positive, got fps={fps!r}, speed={speed!r}.")
    w, h = _check_size(size, "video size")
    _samples(recording)
    frame_times, frame_qpos = recording.resample(fps / speed)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    part = out.with_name(out.name + ".part.mp4")
    t_start = time.perf_counter()
    writer = imageio_ffmpeg.write_frames(
        str(part),
        (w, h),
        fps=float(fps),
        codec="libx264",
        pix_fmt_out="yuv420p",
        quality=None,
        macro_block_size=2,
        ffmpeg_log_level="error",
        output_params=["-crf", str(int(crf)), "-preset", "veryfast", "-movflags", "+faststart"],
    )
    try:
        writer.send(None)
        with _Compositor(scene, recording, (w, h), d455=d455, grasp=grasp, title=title, zoom=zoom, carry=carry) as comp:
            for t, q in zip(frame_times, frame_qpos):
                writer.send(np.ascontiguousarray(comp.frame(q, float(t))))
        writer.close()
    except Exception:
        writer.close()
        part.unlink(missing_ok=True)
        raise
    part.replace(out)
    info = VideoInfo(
        path=out,
        frames=len(frame_times),
        fps=float(fps),
        size=(w, h),
        speed=float(speed),
        sim_span=(float(frame_times[0]), float(frame_times[-1])),
        render_s=time.perf_counter() - t_start,
    )
    log.info("video %s: %d frames %dx%d, %.1f ms/frame", out, info.frames, w, h, info.ms_per_frame)
    return info


def key_frame_times(recording: Recording, phases: Sequence[str] = ("close", "lift", "hold")) -> list[tuple[str, float]]:
    """(label, simulated time [s]) of the key frames: the start of each named phase the recording has,
    in recording order, then its last sample ("end")."""
    times, _ = _samples(recording)
    wanted = set(phases)
    keys = [(name, float(start)) for name, start in recording.phases if name in wanted]
    keys.append(("end", float(times[-1])))
    return keys


def contact_sheet(
    scene: Scene,
    recording: Recording,
    path: str | Path,
    *,
    d455: CameraMount | None,
    grasp: PlannedGraspOverlay | None,
    phases: Sequence[str] = ("close", "lift", "hold"),
    tile_size: tuple[int, int] = (640, 360),
    columns: int = 2,
    title: str = "",
    zoom: float = 2.0,
    carry: bool = True,
) -> np.ndarray:
    """Write a PNG grid of key frames (see ``key_frame_times``), each a full video frame with its strip.

    Args:
        scene, recording, d455, grasp, title, zoom, carry: as for ``render_trial_video``.
        path: the .png to write (parent folders are made).
        phases: phases whose first frame is shown (absent ones are skipped); the last sample is always shown.
        tile_size: (width, height) of one tile [px]; columns: tiles per row.

    Returns:
        (H, W, 3) uint8 the sheet as written.
    """
    w, h = _check_size(tile_size, "tile size")
    if int(columns) < 1:
        raise SimError(f"columns must be >= 1, got {columns!r}.")
    times, qpos = _samples(recording)
    keys = key_frame_times(recording, phases)
    cols = min(int(columns), len(keys))
    rows = -(-len(keys) // cols)
    gap = 4
    sheet = np.full((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), 255, dtype=np.uint8)
    with _Compositor(scene, recording, (w, h), d455=d455, grasp=grasp, title=title, zoom=zoom, carry=carry) as comp:
        for i, (_, t) in enumerate(keys):
            idx = int(np.clip(np.searchsorted(times, t + 1e-9, side="right") - 1, 0, len(times) - 1))
            r, c = divmod(i, cols)
            sheet[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = comp.frame(
                qpos[idx], float(t)
            )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out, sheet)
    return sheet


def write_trial_video(
    run, path: str | Path, *, fps: float = 30.0, size: tuple[int, int] = (960, 540), speed: float = 2.0
) -> VideoInfo:
    """The mp4 of a finished trial (``sim.trials.trial.TrialRun``): its rollout replayed, or the settled scene
    with the planned grasp when nothing was executed, at ``speed`` x real time (a 10 s trial: a 5 s clip).
    The title names the scenario, planner and outcome."""
    from sim.execution.recording import Recording

    snap = run.snapshot
    if snap is None:
        raise SimError("the trial has no scene to render")
    r = run.result
    grasp = None
    if run.motion is not None:
        t = run.motion.target
        grasp = PlannedGraspOverlay(
            t.contacts, t.normals if t.normals is not None else np.zeros_like(t.contacts), run.motion.T_grasp, t.width
        )
    elif run.planned is not None and run.planned.grasps:
        g = run.planned.grasps[0]
        grasp = PlannedGraspOverlay(g.contacts, g.normals, g.pose, g.width)
    if run.outcome is not None:
        recording = run.outcome.recording
    else:
        recording = Recording()
        q = snap.scene.data.qpos.copy()
        t0 = float(snap.scene.data.time)
        recording.mark("not executed", t0)
        recording.add(t0, q)
        recording.add(t0 + 1.5, q)
    outcome = "lifted" if r.lifted else f"failed: {r.failure.value if r.failure else ''}"
    oracle = " [ORACLE cloud]" if r.oracle else ""
    title = f"{r.scenario} #{r.trial} | {r.planner} on {r.completion}{oracle} | {outcome}"
    return render_trial_video(
        snap.scene, recording, path, d455=snap.camera, grasp=grasp, fps=fps, size=size, speed=speed, title=title
    )
