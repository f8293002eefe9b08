"""Virtual Intel RealSense D455: off-screen RGB, depth and segmentation frames, object masks, back-projection.

The pinhole model, presets and conventions (optical frame, z-depth, field of view) are in
``sim.perception.camera_model`` and re-exported here.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from sim.errors import SimError
from sim.perception.camera_model import (
    D455_FOVY,
    D455_HFOV,
    D455_PRESETS,
    MJ_TO_OPTICAL,
    Intrinsics,
    d455_intrinsics,
    d455_mount,
    intrinsics_of,
    look_at,
    optical_pose,
    project,
)
from sim.perception.depth_noise import D455_NOISE, DepthNoise, apply_depth_noise

if TYPE_CHECKING:
    from sim.world.scene import CameraMount, Scene

__all__ = [
    "Intrinsics",
    "D455_PRESETS",
    "D455_FOVY",
    "D455_HFOV",
    "d455_intrinsics",
    "intrinsics_of",
    "look_at",
    "d455_mount",
    "Frame",
    "CameraRenderer",
    "render",
    "backproject",
    "project",
    "object_mask",
    "optical_pose",
]

log = logging.getLogger(__name__)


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
    3-7x slower (``scripts/bench_sim.py`` measures both; README, Benchmarks) and a depth sensor sees neither.
    """

    def __init__(
        self, model: mujoco.MjModel, width: int, height: int, *, shadows: bool = False, msaa: bool = False
    ) -> None:
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise SimError(
                f"frame {width}x{height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}; set "
                f'<visual><global offwidth="{width}" offheight="{height}"/></visual> '
                "(build_scene does this for the cameras it is given)"
            )
        self.model = model
        self.width, self.height = int(width), int(height)
        self.shadows = shadows
        samples = model.vis.quality.offsamples
        if not msaa:
            model.vis.quality.offsamples = 0  # read once when the GL context is made
        try:
            self._renderer = mujoco.Renderer(model, height=self.height, width=self.width)
        except mujoco.FatalError as exc:
            raise SimError(
                f"no off-screen OpenGL context ({exc}); set MUJOCO_GL=osmesa (CPU) or egl in the "
                "environment before Python imports mujoco"
            ) from exc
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
        R_mj = T_world_cam[:3, :3] @ MJ_TO_OPTICAL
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

    def render(
        self,
        data: mujoco.MjData,
        camera: CameraMount,
        *,
        rng: np.random.Generator | None = None,
        noise: DepthNoise = D455_NOISE,
        intrinsics: Intrinsics | None = None,
    ) -> Frame:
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
            raise SimError(
                f"camera {camera.name!r} is {intr.width}x{intr.height} but this renderer "
                f"is {self.width}x{self.height}; open a renderer of that size"
            )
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


def render(
    scene: Scene,
    camera: CameraMount,
    *,
    rng: np.random.Generator | None = None,
    noise: DepthNoise = D455_NOISE,
    shadows: bool = False,
    msaa: bool = False,
) -> Frame:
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
