"""Contact frames, contact models and the grasp matrix G (paper §II-C)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from quickgrasp.columns import cross
from quickgrasp.contact_models import GRIPPER_CONTACT_MODELS, PER_CONTACT_MODELS
from quickgrasp.errors import ConfigError

__all__ = [
    "GRIPPER_CONTACT_MODELS",
    "PER_CONTACT_MODELS",
    "contact_frames",
    "skew",
    "wrench_basis",
    "grasp_matrix",
    "primitive_wrenches",
    "pinch3_contacts",
]


def skew(v: npt.ArrayLike) -> np.ndarray:
    """Cross-product matrices: (..., 3) -> (..., 3, 3) with ``skew(a) @ b == a x b``."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def contact_frames(inward_normals: npt.ArrayLike) -> np.ndarray:
    """Rotation of each contact frame in the object frame.

    Args:
        inward_normals: (..., 3) unit normals pointing into the object.

    Returns:
        (..., 3, 3) float64 rotations whose columns are (t1, t2, n): z along the
        inward normal, x/y span the tangent plane (paper §II-C). The tangent is
        chosen deterministically from the world axis least aligned with n.
    """
    n = np.asarray(inward_normals, dtype=float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    helper = np.zeros_like(n)
    use_x = np.abs(n[..., 0]) < 0.9
    helper[..., 0] = np.where(use_x, 1.0, 0.0)
    helper[..., 1] = np.where(use_x, 0.0, 1.0)
    t1 = helper - np.sum(helper * n, axis=-1, keepdims=True) * n
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = cross(n, t1)
    return np.stack([t1, t2, n], axis=-1)


def wrench_basis(model: str) -> np.ndarray:
    """The contact's wrench basis B (6, m): point contact m=3, soft finger m=4."""
    if model == "point":
        return np.vstack([np.eye(3), np.zeros((3, 3))])
    if model == "soft":
        basis = np.zeros((6, 4))
        basis[:3, :3] = np.eye(3)
        basis[5, 3] = 1.0  # torsion about the contact normal
        return basis
    raise ConfigError(f"unknown per-contact model {model!r}; use one of {', '.join(PER_CONTACT_MODELS)}")


def _as_contacts(
    points: npt.ArrayLike, inward_normals: npt.ArrayLike, com: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=float) - np.asarray(com, dtype=float)
    n = np.asarray(inward_normals, dtype=float)
    if p.shape != n.shape or p.shape[-1] != 3:
        raise ValueError(f"points {p.shape} and normals {n.shape} must both be (..., k, 3)")
    return p, n


def grasp_matrix(
    points: npt.ArrayLike,
    inward_normals: npt.ArrayLike,
    *,
    com: npt.ArrayLike = (0, 0, 0),
    model: str = "point",
    torque_length: float = 1.0,
) -> np.ndarray:
    """Grasp matrix ``G = [Ad_1^T B_1 ... Ad_k^T B_k]`` in the object frame.

    ``Ad^T = [[R, 0], [p^ R, R]]`` maps a contact wrench to the object wrench at the
    centre of mass (paper eq. 4). Torque rows are divided by ``torque_length`` so
    forces [N] and torques [N m] compare on one scale (1.0 keeps the paper's units).

    Args:
        points: (..., k, 3) contact points, object frame [m].
        inward_normals: (..., k, 3) unit normals into the object.
        com: (3,) centre of mass, object frame [m].
        model: "point" (B = [I3; 0]) or "soft" (adds torsion about the normal).
        torque_length: torque scale [m].

    Returns:
        (..., 6, k*m) float64.
    """
    p, n = _as_contacts(points, inward_normals, com)
    basis = wrench_basis(model)
    rot = contact_frames(n)  # (..., k, 3, 3)
    top = np.concatenate([rot, np.zeros_like(rot)], axis=-1)  # [R, 0]
    bottom = np.concatenate([skew(p) @ rot, rot], axis=-1)  # [p^ R, R]
    adjoint_t = np.concatenate([top, bottom], axis=-2)  # (..., k, 6, 6)
    g = adjoint_t @ basis  # (..., k, 6, m)
    g[..., 3:, :] /= torque_length
    k, m = g.shape[-3], g.shape[-1]
    return np.moveaxis(g, -3, -2).reshape(g.shape[:-3] + (6, k * m))


def primitive_wrenches(
    points: npt.ArrayLike,
    inward_normals: npt.ArrayLike,
    *,
    com: npt.ArrayLike = (0, 0, 0),
    model: str = "point",
    friction: float | np.ndarray = 0.5,
    torsion: float = 0.005,
    facets: int = 8,
    torque_length: float = 1.0,
) -> np.ndarray:
    """Wrenches that positively span the linearised contact set, object frame.

    Each friction cone is replaced by ``facets`` edges ``n + mu (cos a t1 + sin a t2)``
    (an inscribed pyramid). A soft-finger contact doubles every edge with torsion
    ``+-torsion`` per newton of normal force, which spans exactly the product of the
    pyramid and the torsion interval.

    Args:
        points, inward_normals: (..., k, 3) as in :func:`grasp_matrix`.
        friction: mu, or an array of the batch shape ``...``: one mu per grasp.

    Returns:
        (..., 6, k * E) float64 with E = facets (point) or 2 * facets (soft).
    """
    p, n = _as_contacts(points, inward_normals, com)
    rot = contact_frames(n)
    angles = 2.0 * np.pi * np.arange(facets) / facets
    mu = np.asarray(friction, dtype=float)[..., None, None, None]  # (..., 1, 1, 1): over k, the axes, E
    local = np.concatenate(
        [mu * np.cos(angles), mu * np.sin(angles), np.broadcast_to(np.ones(facets), mu.shape[:-1] + (facets,))],
        axis=-2,
    )  # (..., 1, 3, E)
    forces = rot @ local  # (..., k, 3, E)
    torques = cross(p[..., :, None, :], np.moveaxis(forces, -1, -2))  # (..., k, E, 3)
    torques = np.moveaxis(torques, -1, -2)
    if model == "soft":
        spin = torsion * n[..., :, :, None] * np.ones(facets)  # (..., k, 3, E)
        forces = np.concatenate([forces, forces], axis=-1)
        torques = np.concatenate([torques + spin, torques - spin], axis=-1)
    elif model != "point":
        raise ConfigError(f"unknown per-contact model {model!r}; use one of {', '.join(PER_CONTACT_MODELS)}")
    w = np.concatenate([forces, torques / torque_length], axis=-2)  # (..., k, 6, E)
    k, e = w.shape[-3], w.shape[-1]
    return np.moveaxis(w, -3, -2).reshape(w.shape[:-3] + (6, k * e))


def pinch3_contacts(
    points: npt.ArrayLike, inward_normals: npt.ArrayLike, lateral: npt.ArrayLike, spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Expand two antipodal contacts to the 3-finger pinch: finger A at contact 0,
    fingers B and C side by side at contact 1, ``spacing`` apart along ``lateral``.

    Args:
        points: (..., 2, 3) the two contacts [m]; inward_normals: (..., 2, 3).
        lateral: (..., 3) unit direction across the closing axis along which B and C sit.
        spacing: distance between the centres of fingers B and C [m].

    Returns:
        (..., 3, 3) points and (..., 3, 3) inward normals (A, B, C).
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(inward_normals, dtype=float)
    lat = np.asarray(lateral, dtype=float)[..., None, :]
    offset = 0.5 * spacing * lat[..., 0, :]
    pts = np.stack([p[..., 0, :], p[..., 1, :] + offset, p[..., 1, :] - offset], axis=-2)
    nrm = np.stack([n[..., 0, :], n[..., 1, :], n[..., 1, :]], axis=-2)
    return pts, nrm
