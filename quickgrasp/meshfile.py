"""Triangle-mesh files as clouds: OBJ and STL read with numpy, surfaces sampled from a fixed seed."""

from __future__ import annotations

import numpy as np

from quickgrasp.errors import InputError
from quickgrasp.limits import MAX_FILE_POINTS, MAX_MESH_FACES, check_count
from quickgrasp.mesh import TriangleMesh, sample_surface
from quickgrasp.plyfile import triangulate

__all__ = ["read_obj", "read_stl", "mesh_to_points", "MESH_SEED"]

#: The seed of every mesh's surface samples: the same file always gives the same cloud.
MESH_SEED = 0


def read_obj(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 and triangles (F, 3) int64 of a Wavefront OBJ (``v`` and
    ``f`` lines; ``f a/b/c``, negative indices and polygons are handled)."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not a text file; an .obj mesh is text (v and f lines)") from None
    vertices: list[str] = []
    polygons: list[list[int]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if line.startswith("v "):
            vertices.append(line[2:])
        elif line.startswith("f "):
            refs = line[2:].split()
            try:
                idx = [int(r.split("/", 1)[0]) for r in refs]
            except ValueError:
                raise InputError(f"line {number}: a face must list vertex numbers, got {line.strip()[:60]!r}") from None
            if len(idx) < 3:
                raise InputError(f"line {number}: a face needs at least 3 vertices, got {len(idx)}")
            count = len(vertices)
            # OBJ numbers vertices from 1; negative numbers count back from the last vertex read.
            idx = [i - 1 if i > 0 else count + i for i in idx]
            if min(idx) < 0 or max(idx) >= count:
                raise InputError(
                    f"line {number}: a face names a vertex that does not exist "
                    f"({line.strip()[:60]!r}; {count} vertices so far)"
                )
            polygons.append(idx)
            if len(polygons) > MAX_MESH_FACES:
                check_count(len(polygons), "faces", MAX_MESH_FACES)
    check_count(len(vertices), "vertices", MAX_FILE_POINTS)
    if not vertices:
        raise InputError("holds no vertices ('v x y z' lines)")
    if not polygons:
        raise InputError("holds no faces ('f a b c' lines); give a mesh, or the points as .xyz")
    rows = [v.split() for v in vertices]
    if any(len(r) not in (3, 4, 6, 7) for r in rows):
        bad = next(k for k, r in enumerate(rows) if len(r) not in (3, 4, 6, 7))
        raise InputError(f"vertex {bad + 1} holds {len(rows[bad])} values; 'v x y z' needs 3")
    try:
        xyz = np.array([r[:3] for r in rows], dtype=np.float64)
    except ValueError:
        raise InputError("a vertex holds something that is not a number") from None
    return xyz, triangulate(polygons)


def read_stl(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (3F, 3) float64 and triangles (F, 3) int64 of a binary or ascii STL.

    A binary STL is an 80-byte header, a uint32 triangle count and 50 bytes per triangle;
    the count must match the file's size.
    """
    if len(data) >= 84:
        count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if len(data) == 84 + 50 * count:
            check_count(count, "triangles", MAX_MESH_FACES)
            if count == 0:
                raise InputError("the binary STL holds no triangles")
            rows = np.frombuffer(
                data,
                dtype=np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")]),
                count=count,
                offset=84,
            )
            vertices = rows["v"].reshape(-1, 3).astype(np.float64)
            return vertices, np.arange(3 * count, dtype=np.int64).reshape(-1, 3)
        if not data.lstrip().startswith(b"solid"):
            raise InputError(
                f"corrupt binary STL: it declares {count} triangles ({84 + 50 * count} bytes), "
                f"the file holds {len(data)} bytes"
            )
    if not data.lstrip().startswith(b"solid"):
        raise InputError("not an STL file (binary: 84-byte header; ascii: starts with 'solid')")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise InputError("corrupt ascii STL: it holds bytes that are not text") from None
    words = text.split()
    values = [words[k + 1 : k + 4] for k, w in enumerate(words) if w == "vertex"]
    if not values:
        raise InputError("the ascii STL holds no 'vertex' lines")
    if len(values) % 3 or any(len(v) != 3 for v in values):
        raise InputError(f"corrupt ascii STL: {len(values)} vertices do not make whole triangles")
    check_count(len(values) // 3, "triangles", MAX_MESH_FACES)
    try:
        vertices = np.array(values, dtype=np.float64)
    except ValueError:
        raise InputError("corrupt ascii STL: a vertex holds something that is not a number") from None
    return vertices, np.arange(len(vertices), dtype=np.int64).reshape(-1, 3)


def mesh_to_points(vertices: np.ndarray, faces: np.ndarray, n: int, *, seed: int = MESH_SEED) -> np.ndarray:
    """(n, 3) float64 points sampled uniformly by area over the mesh's surface.

    Deterministic: ``numpy.random.default_rng(seed)``. Triangles with a non-finite corner
    or no area are left out.

    Raises:
        InputError: no triangle with a finite, non-zero area.
    """
    tri = vertices[faces]
    finite = np.isfinite(tri).all(axis=(1, 2))
    with np.errstate(all="ignore"):
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = 0.5 * np.linalg.norm(cross, axis=1)
    keep = finite & np.isfinite(area) & (area > 0)
    if not keep.any():
        raise InputError("the mesh has no triangle with a finite, non-zero area; nothing to sample")
    mesh = TriangleMesh(vertices, faces[keep])
    points, _normals, _faces = sample_surface(mesh, n, np.random.default_rng(seed))
    return points
