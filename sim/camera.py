"""Virtual Intel RealSense D455: intrinsics, look-at mounts, off-screen RGB/depth/segmentation, back-projection.

Frames and conventions
----------------------
* MuJoCo cameras look along their local -z with +y up (``CameraMount.quat``).
* ``Frame.T_world_cam`` is the pose of the **optical frame** (OpenCV convention: x right,
  y down, z forward along the optical axis), so ``Intrinsics.K`` applies directly:
  ``u = fx * x / z + cx``, ``v = fy * y / z + cy``, pixel centres at integer (u, v).
* ``Frame.depth`` is the depth **along the optical axis** (the z of the optical frame), not
  the distance to the camera centre: MuJoCo's depth render undoes the OpenGL projection, which
  yields planar z-depth (the MuJoCo maintainers say so in google-deepmind/mujoco#743; the
  tests check it against analytic ray casts of a tilted plane and a sphere).

Field of view
-------------
The D455 datasheet gives 87 deg x 58 deg (+-3 deg) for the depth imagers. MuJoCo cameras are
specified by ``fovy`` with square pixels, so we keep the vertical 58 deg exactly and square
pixels: f = (H / 2) / tan(29 deg) = 432.97 px at 848x480 (649.46 px at 1280x720), which
makes the horizontal field 2 atan(424 / 432.97) = 88.8 deg at 848x480 (89.1 deg at 1280x720),
inside the datasheet's 87 +- 3 deg. Real D455 depth streams also have square pixels; forcing
both 87 and 58 exactly would need fx != fy, which the sensor does not have.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import numpy.typing as npt

from sim.depth_noise import D455_NOISE, DepthNoise, apply_depth_noise
from sim.errors import SimError

if TYPE_CHECKING:
    from sim.scene import CameraMount, Scene

__all__ = [
    "Intrinsics", "D455_PRESETS", "D455_FOVY", "d455_intrinsics", "intrinsics_of", "look_at",
    "d455_mount", "Frame", "CameraRenderer", "render", "backproject", "project", "object_mask",
    "optical_pose",
]

log = logging.getLogger(__name__)

D455_FOVY = 58.0  # deg, datasheet vertical FOV of the depth imagers (DESIGN §4)
D455_HFOV = 87.0  # deg, datasheet horizontal FOV (see the module docstring for 88.8 here)

# MuJoCo camera frame (x right, y up, -z forward) -> optical frame (x right, y down, z forward).
_MJ_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a depth image (OpenCV convention, pixel centres at integers).

    Attributes:
        width, height: image size [px].
        fx, fy: focal lengths [px].
        cx, cy: principal point [px].
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise SimError(f"Intrinsics.{name} must be a positive integer [px], got {value!r}")
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SimError(f"Intrinsics.{name} must be > 0 pixels, got {value!r}")
        for name in ("cx", "cy"):
            if not math.isfinite(getattr(self, name)):
                raise SimError(f"Intrinsics.{name} must be finite, got {getattr(self, name)!r}")

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy: float) -> Intrinsics:
        """Square-pixel intrinsics of a MuJoCo camera with vertical field of view ``fovy`` [deg]."""
        if not 0 < fovy < 180:
            raise SimError(f"fovy must be in (0, 180) degrees, got {fovy!r}")
        f = 0.5 * height / math.tan(math.radians(fovy) / 2)
        return cls(width=int(width), height=int(height), fx=f, fy=f,
                   cx=(width - 1) / 2.0, cy=(height - 1) / 2.0)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fov_deg(self) -> tuple[float, float]:
        """(horizontal, vertical) field of view [deg] spanned by the pixel edges."""
        h = math.degrees(math.atan((self.cx + 0.5) / self.fx) + math.atan((self.width - 0.5 - self.cx) / self.fx))
        v = math.degrees(math.atan((self.cy + 0.5) / self.fy) + math.atan((self.height - 0.5 - self.cy) / self.fy))
        return h, v

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready dict of the six parameters."""
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy,
                "cx": self.cx, "cy": self.cy}


D455_PRESETS: dict[str, tuple[int, int]] = {"848x480": (848, 480), "1280x720": (1280, 720)}


def d455_intrinsics(preset: str = "848x480") -> Intrinsics:
    """D455 depth intrinsics for a resolution preset ("848x480" or "1280x720"), fovy = 58 deg."""
    if preset not in D455_PRESETS:
        raise SimError(f"unknown D455 resolution preset {preset!r}; allowed: {', '.join(D455_PRESETS)}")
    width, height = D455_PRESETS[preset]
    return Intrinsics.from_fovy(width, height, D455_FOVY)


def intrinsics_of(camera: CameraMount) -> Intrinsics:
    """Intrinsics MuJoCo renders for a ``CameraMount`` (square pixels from its fovy)."""
    return Intrinsics.from_fovy(camera.width, camera.height, camera.fovy)


def look_at(eye: npt.ArrayLike, target: npt.ArrayLike,
            up: npt.ArrayLike | None = None) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """Pose of a MuJoCo camera at ``eye`` looking at ``target``, image "up" toward ``up``.

    Args:
        eye, target: (3,) world [m].
        up: (3,) world direction that appears upward in the image; None: world +z, or world
            +x when the camera looks straight up or down.

    Returns:
        (pos, quat): world position [m] and orientation (w, x, y, z) in the MuJoCo camera
        convention (looks along local -z, local +y up), ready for ``CameraMount``.
    """
    eye = np.asarray(eye, dtype=np.float64).reshape(3)
    target = np.asarray(target, dtype=np.float64).reshape(3)
    forward = target - eye
    dist = np.linalg.norm(forward)
    if not dist > 1e-9:
        raise SimError(f"look_at needs eye != target, both are {eye.tolist()}")
    forward /= dist
    if up is None:
        up = (1.0, 0.0, 0.0) if abs(forward[2]) > 1.0 - 1e-9 else (0.0, 0.0, 1.0)
    up = np.asarray(up, dtype=np.float64).reshape(3)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-6:
        raise SimError(f"look_at: up {up.tolist()} is parallel to the viewing direction "
                       f"{forward.tolist()}; pass another up vector")
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, forward)
    R = np.column_stack([right, cam_up, -forward])  # columns: camera x, y, z in world
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.reshape(-1))
    return tuple(float(x) for x in eye), tuple(float(q) for q in quat)


def d455_mount(eye: npt.ArrayLike, target: npt.ArrayLike, *, preset: str = "848x480",
               name: str | None = None) -> CameraMount:
    """A ``CameraMount`` for the D455 depth imager at ``eye`` looking at ``target`` (world [m])."""
    from sim import constants
    from sim.scene import CameraMount

    pos, quat = look_at(eye, target)
    width, height = d455_intrinsics(preset).width, d455_intrinsics(preset).height
    return CameraMount(name=name or constants.D455_CAMERA, pos=pos, quat=quat, fovy=D455_FOVY,
                       width=width, height=height)


def optical_pose(pos: npt.ArrayLike, quat: npt.ArrayLike) -> np.ndarray:
    """(4, 4) T_world_cam of the optical frame for a MuJoCo camera at ``pos``, ``quat`` (wxyz)."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=np.float64).reshape(4))
    T = np.eye(4)
    T[:3, :3] = R.reshape(3, 3) @ _MJ_TO_OPTICAL
    T[:3, 3] = np.asarray(pos, dtype=np.float64).reshape(3)
    return T


@dataclass(frozen=True)
class Frame:
    """One D455 frame.

    Attributes:
        rgb: (H, W, 3) uint8 colour image (rendered from the depth imager's viewpoint).
        depth: (H, W) float32 depth along the optical axis [m], 0 = invalid / no return.
        seg: (H, W) int32 MuJoCo geom id seen at each pixel, -1 for background.
        intrinsics: the pinhole model of all three images.
        T_world_cam: (4, 4) float64 pose of the optical frame in the world.
        camera: name of the mount that took the frame.
    """

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray
    intrinsics: Intrinsics
    T_world_cam: np.ndarray
    camera: str = ""


class CameraRenderer:
    """An off-screen renderer for frames of one size; use as a context manager (frees the GL context).

    Shadows and MSAA are off by default: on CPU (osmesa/llvmpipe) they make rendering
    3-7x slower (DESIGN §4) and a depth sensor sees neither.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, *,
                 shadows: bool = False, msaa: bool = False) -> None:
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise SimError(
                f"frame {width}x{height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}; set "
                f'<visual><global offwidth="{width}" offheight="{height}"/></visual> '
                "(build_scene does this for the cameras it is given)")
        self.model = model
        self.width, self.height = int(width), int(height)
        self.shadows = shadows
        samples = model.vis.quality.offsamples
        if not msaa:
            model.vis.quality.offsamples = 0  # read once when the GL context is made
        try:
            self._renderer = mujoco.Renderer(model, height=self.height, width=self.width)
        except mujoco.FatalError as exc:
            raise SimError(f"no off-screen OpenGL context ({exc}); set MUJOCO_GL=osmesa (CPU) or egl in the "
                           "environment before Python imports mujoco") from exc
        finally:
            model.vis.quality.offsamples = samples
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # sites are bookkeeping, not visible matter
        self._option.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = False

    def __enter__(self) -> CameraRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Free the GL context (idempotent)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _set_view(self, intr: Intrinsics, T_world_cam: np.ndarray) -> None:
        scn = self._renderer.scene
        if not self.shadows:
            scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        R_mj = T_world_cam[:3, :3] @ _MJ_TO_OPTICAL
        for glcam in (scn.camera[0], scn.camera[1]):  # mono: MuJoCo renders from their average
            near = glcam.frustum_near
            glcam.pos[:] = T_world_cam[:3, 3]
            glcam.forward[:] = -R_mj[:, 2]
            glcam.up[:] = R_mj[:, 1]
            # Frustum from the pixel edges u in [-0.5, W - 0.5], v in [-0.5, H - 0.5] at the near plane.
            left = near * (-0.5 - intr.cx) / intr.fx
            right = near * (intr.width - 0.5 - intr.cx) / intr.fx
            glcam.frustum_center = 0.5 * (left + right)
            glcam.frustum_width = 0.5 * (right - left)
            glcam.frustum_top = near * (intr.cy + 0.5) / intr.fy
            glcam.frustum_bottom = -near * (intr.height - 0.5 - intr.cy) / intr.fy

    def render(self, data: mujoco.MjData, camera: CameraMount, *, rng: np.random.Generator | None = None,
               noise: DepthNoise = D455_NOISE, intrinsics: Intrinsics | None = None) -> Frame:
        """Render RGB, depth and segmentation from ``camera``'s pose (the model need not contain it).

        Args:
            data: simulation state (``mj_forward`` must have run since the last change).
            camera: mount giving pose, fovy and size (must match this renderer's size).
            rng: camera-noise stream. None renders **ideal** depth: no Gaussian noise and no
                invalid pixels other than background.
            noise: the depth model applied when ``rng`` is given.
            intrinsics: override the square-pixel intrinsics derived from ``camera.fovy``.

        Returns:
            The frame; background pixels have depth 0 and seg -1.
        """
        if self._renderer is None:
            raise SimError("CameraRenderer.render called after close(); open a new renderer")
        intr = intrinsics or intrinsics_of(camera)
        if (intr.width, intr.height) != (self.width, self.height):
            raise SimError(f"camera {camera.name!r} is {intr.width}x{intr.height} but this renderer "
                           f"is {self.width}x{self.height}; open a renderer of that size")
        T = optical_pose(camera.pos, camera.quat)
        r = self._renderer
        r.update_scene(data, camera=-1, scene_option=self._option)
        self._set_view(intr, T)
        r.disable_depth_rendering()
        r.disable_segmentation_rendering()
        rgb = r.render().copy()
        r.enable_depth_rendering()
        depth = r.render().astype(np.float64)
        r.enable_segmentation_rendering()
        seg_raw = r.render()
        r.disable_segmentation_rendering()
        seg = np.where(seg_raw[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg_raw[..., 0], -1).astype(np.int32)
        background = seg < 0
        if rng is not None:
            depth = apply_depth_noise(depth, intr.fx, rng, noise)
        depth = np.where(background, 0.0, depth).astype(np.float32)
        return Frame(rgb=rgb, depth=depth, seg=seg, intrinsics=intr, T_world_cam=T, camera=camera.name)


def render(scene: Scene, camera: CameraMount, *, rng: np.random.Generator | None = None,
           noise: DepthNoise = D455_NOISE, shadows: bool = False, msaa: bool = False) -> Frame:
    """One frame of ``scene`` from ``camera`` (opens and closes a renderer; see ``CameraRenderer``)."""
    with CameraRenderer(scene.model, camera.width, camera.height, shadows=shadows, msaa=msaa) as cam:
        return cam.render(scene.data, camera, rng=rng, noise=noise)


def object_mask(frame: Frame, geom_ids: Sequence[int] | np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels whose segmentation is one of ``geom_ids`` (our stand-in for SAM)."""
    ids = np.asarray(geom_ids, dtype=np.int64).reshape(-1)
    return np.isin(frame.seg, ids)


def backproject(frame: Frame, mask: np.ndarray | None = None) -> np.ndarray:
    """World points of the valid depth pixels (optionally only inside ``mask``).

    Args:
        frame: a rendered frame.
        mask: (H, W) bool, or None for every pixel.

    Returns:
        (N, 3) float64 world [m], in row-major pixel order; invalid (0) depth is skipped.
    """
    depth = frame.depth
    valid = depth > 0
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != depth.shape:
            raise SimError(f"mask shape {mask.shape} does not match the depth image {depth.shape}")
        valid &= mask
    v, u = np.nonzero(valid)
    z = depth[v, u].astype(np.float64)
    K = frame.intrinsics
    pts_cam = np.column_stack([(u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z])
    T = frame.T_world_cam
    return pts_cam @ T[:3, :3].T + T[:3, 3]


def project(points: npt.ArrayLike, intrinsics: Intrinsics, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project world points into the image.

    Args:
        points: (N, 3) world [m].
        intrinsics, T_world_cam: the camera.

    Returns:
        (uv, z): (N, 2) float64 pixel coordinates and (N,) depth along the optical axis [m].
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    T = np.asarray(T_world_cam, dtype=np.float64)
    pc = (p - T[:3, 3]) @ T[:3, :3]
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.column_stack([intrinsics.fx * pc[:, 0] / z + intrinsics.cx,
                              intrinsics.fy * pc[:, 1] / z + intrinsics.cy])
    return uv, z
