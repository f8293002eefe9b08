"""Pinhole model of the D455 depth imager: intrinsics presets, look-at mounts, optical frame, projection.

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

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from sim.errors import SimError
from sim.transforms import look_at, quat_to_mat

if TYPE_CHECKING:
    from sim.world.scene import CameraMount

__all__ = [
    "Intrinsics",
    "D455_PRESETS",
    "D455_FOVY",
    "D455_HFOV",
    "MJ_TO_OPTICAL",
    "d455_intrinsics",
    "intrinsics_of",
    "look_at",
    "d455_mount",
    "optical_pose",
    "project",
]

D455_FOVY = 58.0  # deg, datasheet vertical FOV of the depth imagers (the module docstring)
D455_HFOV = 87.0  # deg, datasheet horizontal FOV (see the module docstring for 88.8 here)

# MuJoCo camera frame (x right, y up, -z forward) -> optical frame (x right, y down, z forward).
MJ_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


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
        return cls(width=int(width), height=int(height), fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0)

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
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}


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


def d455_mount(
    eye: npt.ArrayLike, target: npt.ArrayLike, *, preset: str = "848x480", name: str | None = None
) -> CameraMount:
    """A ``CameraMount`` for the D455 depth imager at ``eye`` looking at ``target`` (world [m])."""
    from sim import constants
    from sim.world.scene import CameraMount

    pos, quat = look_at(eye, target)
    width, height = d455_intrinsics(preset).width, d455_intrinsics(preset).height
    return CameraMount(
        name=name or constants.D455_CAMERA, pos=pos, quat=quat, fovy=D455_FOVY, width=width, height=height
    )


def optical_pose(pos: npt.ArrayLike, quat: npt.ArrayLike) -> np.ndarray:
    """(4, 4) T_world_cam of the optical frame for a MuJoCo camera at ``pos``, ``quat`` (wxyz)."""
    T = np.eye(4)
    T[:3, :3] = quat_to_mat(quat) @ MJ_TO_OPTICAL
    T[:3, 3] = np.asarray(pos, dtype=np.float64).reshape(3)
    return T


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
        uv = np.column_stack(
            [intrinsics.fx * pc[:, 0] / z + intrinsics.cx, intrinsics.fy * pc[:, 1] / z + intrinsics.cy]
        )
    return uv, z
