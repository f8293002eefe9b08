"""Triangle-mesh files read with NumPy (OBJ, STL, PLY with faces, OFF), and their surfaces sampled from a fixed seed.

Every reader takes the file's bytes and returns vertices (V, 3) float64 as the file states them and
triangles (F, 3) int64 (polygons fan-triangulated around their first vertex). Sizes a file declares are
checked (:mod:`quickgrasp.limits`) before anything is allocated; a malformed file is an InputError naming
the problem.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quickgrasp.errors import InputError
from quickgrasp.limits import MAX_FILE_POINTS, MAX_MESH_FACES, check_count
from quickgrasp.mesh import TriangleMesh, sample_surface
from quickgrasp.plyfile import read_ply, triangulate

__all__ = [
    "read_obj",
    "read_stl",
    "read_ply_mesh",
    "read_off",
    "read_mesh",
    "merge_duplicate_vertices",
    "mesh_to_points",
    "MESH_READERS",
    "MESH_SEED",
]

#: The seed of every mesh's surface samples: the same file always gives the same cloud.
MESH_SEED = 0


def read_obj(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 and triangles (F, 3) int64 of a Wavefront OBJ.

    Reads ``v`` and ``f`` lines; ``f a/b/c`` (and ``a/b``, ``a//c``), negative indices (counting back
    from the last vertex read) and polygons (fan-triangulated) are handled. Every other line (``vt``,
    ``vn``, ``mtllib``, ``usemtl``, ``g``, ``o``, ``s``, comments) is ignored.
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not a text file; an .obj mesh is text (v and f lines)") from None
    vertices: list[list[str]] = []
    polygons: list[list[int]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        words = line.split()
        if not words:
            continue
        if words[0] == "v":
            if len(words) - 1 not in (3, 4, 6, 7):
                raise InputError(
                    f"line {number}: vertex {len(vertices) + 1} holds {len(words) - 1} values; 'v x y z' needs 3"
                )
            vertices.append(words[1:4])
            if len(vertices) > MAX_FILE_POINTS:
                check_count(len(vertices), "vertices", MAX_FILE_POINTS)
        elif words[0] == "f":
            try:
                idx = [int(r.split("/", 1)[0]) for r in words[1:]]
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
    if not vertices:
        raise InputError("holds no vertices ('v x y z' lines)")
    if not polygons:
        raise InputError("holds no faces ('f a b c' lines); give a mesh, or the points as .xyz")
    try:
        xyz = np.array(vertices, dtype=np.float64)
    except ValueError:
        bad = next(k for k, v in enumerate(vertices) if not all(_is_number(w) for w in v))
        raise InputError(
            f"vertex {bad + 1} holds something that is not a number: {' '.join(vertices[bad])!r}"
        ) from None
    return xyz, triangulate(polygons)


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def read_stl(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 and triangles (F, 3) int64 of a binary or ascii STL.

    A binary STL is an 80-byte header, a uint32 triangle count and 50 bytes per triangle; the count
    must match the file's size. STL lists each triangle's corners; corners equal bit for bit are merged
    into one vertex (:func:`merge_duplicate_vertices`), so the triangles share their vertices.
    """
    binary_error = None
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
            corners = rows["v"].reshape(-1, 3).astype(np.float64)
            return merge_duplicate_vertices(corners, np.arange(3 * count, dtype=np.int64).reshape(-1, 3))
        binary_error = InputError(
            f"corrupt binary STL: it declares {count} triangles ({84 + 50 * count} bytes), "
            f"the file holds {len(data)} bytes"
        )
        if not data.lstrip().startswith(b"solid"):
            raise binary_error
    if not data.lstrip().startswith(b"solid"):
        raise InputError("not an STL file (binary: 84-byte header; ascii: starts with 'solid')")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        # Not text: a binary STL whose header starts with "solid" (some exporters write one), cut short or padded.
        raise binary_error or InputError("corrupt ascii STL: it holds bytes that are not text") from None
    words = text.split()
    values = [words[k + 1 : k + 4] for k, w in enumerate(words) if w == "vertex"]
    if not values:
        raise InputError("the ascii STL holds no 'vertex' lines")
    if len(values) % 3 or any(len(v) != 3 for v in values):
        raise InputError(f"corrupt ascii STL: {len(values)} vertices do not make whole triangles")
    check_count(len(values) // 3, "triangles", MAX_MESH_FACES)
    try:
        corners = np.array(values, dtype=np.float64)
    except ValueError:
        raise InputError("corrupt ascii STL: a vertex holds something that is not a number") from None
    return merge_duplicate_vertices(corners, np.arange(len(corners), dtype=np.int64).reshape(-1, 3))


def merge_duplicate_vertices(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices equal bit for bit merged into one, in the order they first appear, and the faces
    renumbered. Exact: -0.0 and 0.0 stay apart, no tolerance; the triangles' corners are unchanged,
    bit for bit (``new_vertices[new_faces] == vertices[faces]``)."""
    keys = np.ascontiguousarray(vertices, dtype=np.float64).view(np.uint64).reshape(-1, 3)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # unique rows by first appearance
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return vertices[first[order]], rank[inverse.reshape(-1)][faces]


def read_ply_mesh(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (x, y, z as float64) and triangles of a PLY with a face element (ascii, binary little or
    big endian; the ``vertex_indices`` list fan-triangulated). Parsed by :func:`quickgrasp.plyfile.read_ply`."""
    ply = read_ply(data)
    if ply.faces is None or len(ply.faces) == 0:
        raise InputError("the PLY holds no faces; it is a point cloud, not a mesh")
    table = ply.vertex
    return np.stack([table["x"], table["y"], table["z"]], axis=1), ply.faces


def read_off(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of an ascii OFF file: ``OFF``, then ``V F E`` counts, V lines ``x y z``,
    F lines ``n i1 .. in`` (0-based; anything after the n indices, a colour, is ignored). ``#`` starts
    a comment."""
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise InputError("not an ascii OFF file (binary OFF is not read)") from None
    lines = [w for w in (line.split("#", 1)[0].split() for line in text.splitlines()) if w]
    if not lines or lines[0][0] != "OFF":
        raise InputError("not an OFF file (its first line must be 'OFF')")
    header = lines[0][1:] or (lines[1] if len(lines) > 1 else [])
    body = lines[1:] if lines[0][1:] else lines[2:]
    try:
        n_vertices, n_faces = int(header[0]), int(header[1])
    except (IndexError, ValueError):
        raise InputError("corrupt OFF: the counts line must be 'vertices faces edges'") from None
    check_count(n_vertices, "vertices", MAX_FILE_POINTS)
    check_count(n_faces, "faces", MAX_MESH_FACES)
    if len(body) != n_vertices + n_faces:
        raise InputError(
            f"corrupt OFF: the header declares {n_vertices} vertices and {n_faces} faces, "
            f"the file holds {len(body)} lines of them"
        )
    if n_vertices == 0 or n_faces == 0:
        raise InputError("the OFF file holds no triangles")
    if any(len(row) != 3 for row in body[:n_vertices]):
        bad = next(k for k, row in enumerate(body[:n_vertices]) if len(row) != 3)
        raise InputError(f"corrupt OFF: vertex {bad} holds {len(body[bad])} values; 'x y z' needs 3")
    try:
        xyz = np.array(body[:n_vertices], dtype=np.float64)
    except ValueError:
        raise InputError("corrupt OFF: a vertex holds something that is not a number") from None
    polygons: list[list[int]] = []
    for k, row in enumerate(body[n_vertices:]):
        try:
            n = int(row[0])
            polygon = [int(w) for w in row[1 : 1 + n]]
        except ValueError:
            raise InputError(f"corrupt OFF: face {k} is not a list of vertex indices") from None
        if n < 3 or len(polygon) != n:
            raise InputError(f"corrupt OFF: face {k} declares {n} vertices and holds {len(polygon)}; a face needs 3")
        if min(polygon) < 0 or max(polygon) >= n_vertices:
            raise InputError(f"corrupt OFF: face {k} names a vertex outside 0..{n_vertices - 1}")
        polygons.append(polygon)
    return xyz, triangulate(polygons)


#: Mesh readers by file suffix.
MESH_READERS: dict[str, Callable[[bytes], tuple[np.ndarray, np.ndarray]]] = {
    ".obj": read_obj,
    ".stl": read_stl,
    ".ply": read_ply_mesh,
    ".off": read_off,
}


def read_mesh(data: bytes, suffix: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 and triangles (F, 3) int64 of a mesh file's bytes; the format follows
    ``suffix`` (one of :data:`MESH_READERS`, any case)."""
    reader = MESH_READERS.get(suffix.lower())
    if reader is None:
        raise InputError(f"unknown mesh format {suffix or '(no suffix)'!r}; supported: {', '.join(MESH_READERS)}")
    return reader(data)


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
