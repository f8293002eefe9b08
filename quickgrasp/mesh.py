"""Triangle meshes for reference surfaces: loading (NumPy readers, quickgrasp.meshfile), seeded area-weighted
sampling, YCB paths."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quickgrasp.errors import InputError
from quickgrasp.ycb import visual_file, ycb_metadata, ycb_objects, ycb_root  # the layout's owner; re-exported

__all__ = [
    "TriangleMesh",
    "load_mesh",
    "sample_surface",
    "cup_mesh",
    "ycb_root",
    "ycb_objects",
    "ycb_mesh_path",
    "ycb_metadata",
]


@dataclass(frozen=True)
class TriangleMesh:
    """A triangle mesh: ``vertices`` (V, 3) float64 [m], ``faces`` (F, 3) int64."""

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or len(self.vertices) < 3:
            raise InputError(f"mesh vertices must be (V>=3, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or len(self.faces) < 1:
            raise InputError(f"mesh faces must be (F>=1, 3), got {self.faces.shape}")
        if self.faces.min() < 0 or self.faces.max() >= len(self.vertices):
            raise InputError("mesh faces index vertices that do not exist")

    @property
    def face_normals(self) -> np.ndarray:
        """(F, 3) unit normals from the winding (counter-clockwise = outward)."""
        tri = self.vertices[self.faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    @property
    def face_areas(self) -> np.ndarray:
        """(F,) triangle areas [m^2]."""
        tri = self.vertices[self.faces]
        return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def load_mesh(path: str | Path) -> TriangleMesh:
    """Read an OBJ, STL, PLY (with faces) or OFF triangle mesh (metres) with the NumPy readers of
    :mod:`quickgrasp.meshfile`; faces with a repeated vertex are dropped (no area to sample).

    OBJ coordinates are rounded to float32, as the reader used before (Open3D's tinyobjloader) stored
    them: Table I, the benchmark and the YCB tests were computed on those surfaces, and the rounding
    keeps their every number bit-identical (it moves a vertex of a 25 cm object by at most 7.5 nm; the
    YCB files print micrometres). STL holds float32 already; PLY and OFF values are kept as the file
    states them (:func:`quickgrasp.meshfile.read_mesh` gives every format unrounded).

    Raises:
        InputError: the file is missing, unreadable, empty or too large, of an unknown format, or
            malformed (the message names the file and the problem), or holds no triangles.
    """
    from quickgrasp.fileio import check_input_path
    from quickgrasp.limits import read_bounded
    from quickgrasp.meshfile import read_mesh

    path = check_input_path(path, what="mesh file")
    try:
        vertices, faces = read_mesh(read_bounded(path, "simplify the mesh first"), path.suffix)
    except InputError as exc:  # readers name the problem; add which file
        raise InputError(f"mesh file {path}: {exc}") from None
    except OSError as exc:
        raise InputError(f"cannot read mesh file {path}: {exc.strerror or exc}") from None
    if path.suffix.lower() == ".obj":
        vertices = vertices.astype(np.float32).astype(np.float64)
    # Drop degenerate faces so sampling weights are meaningful.
    keep = faces[:, 0] != faces[:, 1]
    keep &= faces[:, 1] != faces[:, 2]
    keep &= faces[:, 0] != faces[:, 2]
    if not keep.any():
        raise InputError(f"mesh file {path} holds no triangles (every face repeats a vertex)")
    return TriangleMesh(vertices, faces[keep])


def sample_surface(mesh: TriangleMesh, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Area-weighted uniform samples of the surface.

    Args:
        mesh: the surface.
        n: number of samples.
        rng: the only source of randomness (same seed -> same samples, bit for bit).

    Returns:
        points (n, 3) [m], face normals (n, 3) unit, face indices (n,) int64.
    """
    areas = mesh.face_areas
    cdf = np.cumsum(areas)
    cdf /= cdf[-1]
    faces = np.searchsorted(cdf, rng.random(n), side="right")
    faces = np.minimum(faces, len(areas) - 1)
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    tri = mesh.vertices[mesh.faces[faces]]
    points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    return points, mesh.face_normals[faces], faces.astype(np.int64)


def cup_mesh(radius: float = 0.03, height: float = 0.1, wall: float = 0.001, segments: int = 96) -> TriangleMesh:
    """A thin-walled open cup (an analytic test object): outer and inner cylinder walls
    ``wall`` apart, a rim, and a solid base ``wall`` thick; faces wound outward.

    Args:
        radius: outer radius [m]; height [m]; wall thickness [m]; segments around the axis.
    """
    n = segments
    phi = 2 * np.pi * np.arange(n) / n

    def ring(r: float, z: float) -> np.ndarray:
        return np.stack([r * np.cos(phi), r * np.sin(phi), np.full(n, z)], axis=1)

    rin = radius - wall
    v = np.concatenate(
        [ring(radius, 0), ring(radius, height), ring(rin, height), ring(rin, wall), [[0, 0, 0], [0, 0, wall]]]
    )
    o0, o1, i1, i0, c0, c1 = 0, n, 2 * n, 3 * n, 4 * n, 4 * n + 1
    faces = []
    for a in range(n):
        b = (a + 1) % n
        faces += [[o0 + a, o0 + b, o1 + b], [o0 + a, o1 + b, o1 + a]]  # outer wall, facing out
        faces += [[i0 + a, i1 + b, i0 + b], [i0 + a, i1 + a, i1 + b]]  # inner wall, facing the axis
        faces += [[o1 + a, o1 + b, i1 + b], [o1 + a, i1 + b, i1 + a]]  # rim
        faces += [[c0, o0 + b, o0 + a], [c1, i0 + a, i0 + b]]  # base, below and inside
    return TriangleMesh(v.astype(float), np.asarray(faces, dtype=np.int64))


def ycb_mesh_path(object_id: str, root: str | Path | None = None) -> Path:
    """The visual mesh of one YCB object (``textured.obj`` or, for 001, ``nontextured.stl``)."""
    root = Path(root) if root is not None else ycb_root()
    path = visual_file(root / object_id)
    if path is None:
        known = ycb_objects(root)
        raise InputError(
            f"YCB object {object_id!r} has no mesh under {root}; "
            f"known: {', '.join(known) or 'none (set QUICKGRASP_YCB or run scripts/fetch_ycb.py)'}"
        )
    return path
