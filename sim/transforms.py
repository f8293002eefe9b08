"""Rigid transforms of the testbed, in one place: quaternions (w, x, y, z), poses and the camera look-at.

Conventions (MuJoCo's): quaternions are scalar-first unit quaternions ``(w, x, y, z)``; a *pose* is a
``(7,)`` array ``(x, y, z, qw, qx, qy, qz)`` of a frame in its parent (the world unless said otherwise),
and a *transform* is the equivalent ``(4, 4)`` homogeneous matrix ``T_parent_frame`` that maps frame
coordinates into the parent. Pure numpy: importing this module does not import MuJoCo.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from sim.errors import SimError

__all__ = [
    "quat_to_mat",
    "mat_to_quat",
    "quat_mul",
    "quat_conj",
    "yaw_quat",
    "pose_to_matrix",
    "matrix_to_pose",
    "invert",
    "transform_points",
    "rotation_angle",
    "look_at",
]


def quat_to_mat(q: npt.ArrayLike) -> np.ndarray:
    """(3, 3) rotation matrix of the quaternion ``q`` (w, x, y, z); ``q`` is normalised first."""
    w, x, y, z = np.asarray(q, dtype=np.float64).reshape(4) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def mat_to_quat(R: npt.ArrayLike) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z), ``w >= 0``, of the rotation matrix ``R`` (Shepperd's method)."""
    m = np.asarray(R, dtype=np.float64).reshape(3, 3)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s])
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = np.array([(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s])
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = np.array([(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = np.array([(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def quat_mul(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """(4,) Hamilton product ``a * b`` (rotate by ``b``, then by ``a``)."""
    aw, ax, ay, az = np.asarray(a, dtype=np.float64).reshape(4)
    bw, bx, by, bz = np.asarray(b, dtype=np.float64).reshape(4)
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])  # fmt: skip


def quat_conj(q: npt.ArrayLike) -> np.ndarray:
    """(4,) conjugate (the inverse of a unit quaternion)."""
    w, x, y, z = np.asarray(q, dtype=np.float64).reshape(4)
    return np.array([w, -x, -y, -z])


def yaw_quat(yaw: float) -> np.ndarray:
    """(4,) quaternion of a rotation by ``yaw`` [rad] about the z axis."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def pose_to_matrix(pose: npt.ArrayLike) -> np.ndarray:
    """(4, 4) transform of a (7,) pose (position [m], quaternion wxyz); a (4, 4) input is returned as a copy."""
    p = np.asarray(pose, dtype=np.float64)
    if p.shape == (4, 4):
        return p.copy()
    p = p.reshape(7)
    T = np.eye(4)
    T[:3, :3] = quat_to_mat(p[3:])
    T[:3, 3] = p[:3]
    return T


def matrix_to_pose(T: npt.ArrayLike) -> np.ndarray:
    """(7,) pose (position [m], quaternion wxyz with w >= 0) of a (4, 4) transform."""
    m = np.asarray(T, dtype=np.float64).reshape(4, 4)
    return np.concatenate([m[:3, 3], mat_to_quat(m[:3, :3])])


def invert(T: npt.ArrayLike) -> np.ndarray:
    """(4, 4) inverse of a rigid transform."""
    m = np.asarray(T, dtype=np.float64).reshape(4, 4)
    out = np.eye(4)
    out[:3, :3] = m[:3, :3].T
    out[:3, 3] = -m[:3, :3].T @ m[:3, 3]
    return out


def transform_points(points: npt.ArrayLike, pose: npt.ArrayLike) -> np.ndarray:
    """(N, 3) points given in a frame with pose ``pose`` ((7,) or (4, 4)) mapped into the parent frame."""
    T = pose_to_matrix(pose)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p @ T[:3, :3].T + T[:3, 3]


def rotation_angle(R: npt.ArrayLike) -> float:
    """Angle [rad] of the rotation matrix ``R`` (0 .. pi), robust near 0 and pi."""
    m = np.asarray(R, dtype=np.float64).reshape(3, 3)
    c = (np.trace(m) - 1.0) / 2.0
    s = 0.5 * np.linalg.norm([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    return float(math.atan2(s, c))


def look_at(
    eye: npt.ArrayLike, target: npt.ArrayLike, up: npt.ArrayLike | None = None
) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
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
        raise SimError(
            f"look_at: up {up.tolist()} is parallel to the viewing direction {forward.tolist()}; pass another up vector"
        )
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, forward)
    R = np.column_stack([right, cam_up, -forward])  # columns: camera x, y, z in world
    e, q = [float(x) for x in eye], [float(v) for v in mat_to_quat(R)]
    return (e[0], e[1], e[2]), (q[0], q[1], q[2], q[3])
