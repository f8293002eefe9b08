"""PLY files (ascii, binary little/big endian): vertices and faces, every declared size checked."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from quickgrasp.errors import InputError
from quickgrasp.limits import MAX_FILE_POINTS, MAX_MESH_FACES, check_count

__all__ = ["PlyData", "read_ply", "PLY_TYPES"]

# PLY scalar type names (both spellings of the spec) -> numpy base types.
PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_FACE_LISTS = ("vertex_indices", "vertex_index")
_MAX_HEADER = 1 << 20
_MAX_ELEMENTS = 64
_MAX_PROPERTIES = 256
#: Rows of list properties with differing lengths are walked one by one; beyond this
#: many such rows the file is refused (triangulate the mesh) to bound the time.
_MAX_RAGGED_ROWS = 1_000_000


@dataclass(frozen=True)
class _Property:
    name: str
    base: str  # numpy base type of the value (of each list item)
    count: str | None  # numpy type of the list length, or None for a scalar


@dataclass(frozen=True)
class _Element:
    name: str
    count: int
    properties: tuple[_Property, ...]


@dataclass(frozen=True)
class PlyData:
    """What a PLY file holds.

    Attributes:
        vertex: vertex property name -> (V,) float64 values.
        faces: (F, 3) int64 triangles (polygons fan-triangulated), or None without faces.
    """

    vertex: dict[str, np.ndarray]
    faces: np.ndarray | None


def _parse_header(data: bytes) -> tuple[str, list[_Element], int]:
    """Format, elements and the byte offset where the body starts."""
    if not data.startswith(b"ply"):
        raise InputError("not a PLY file (it must start with 'ply')")
    match = re.search(rb"end_header[ \t]*\r?\n", data[:_MAX_HEADER])
    if match is None:
        raise InputError("corrupt PLY: no 'end_header' line (in the first MiB)")
    lines = data[: match.start()].decode("ascii", errors="replace").splitlines()
    if not lines or lines[0].strip() != "ply":
        raise InputError("not a PLY file (its first line must be 'ply')")
    fmt = ""
    elements: list[_Element] = []
    props: list[_Property] = []

    def close() -> None:
        if elements:
            last = elements[-1]
            elements[-1] = _Element(last.name, last.count, tuple(props))

    for raw in lines[1:]:
        words = raw.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) == 3:
            if fmt:
                raise InputError("corrupt PLY header: two 'format' lines")
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3:
            close()
            try:
                count = int(words[2])
            except ValueError:
                raise InputError(f"corrupt PLY header: the count in {raw.strip()!r} is not an integer") from None
            if count < 0:
                raise InputError(f"corrupt PLY header: element {words[1]!r} has a negative count ({count})")
            if any(e.name == words[1] for e in elements):
                raise InputError(f"corrupt PLY header: element {words[1]!r} is declared twice")
            if len(elements) == _MAX_ELEMENTS:
                raise InputError(f"corrupt PLY header: more than {_MAX_ELEMENTS} elements")
            elements.append(_Element(words[1], count, ()))
            props = []
        elif words[0] == "property" and elements:
            if len(words) == 5 and words[1] == "list":
                if words[2] not in PLY_TYPES or words[3] not in PLY_TYPES:
                    raise InputError(f"corrupt PLY header: unknown type in {raw.strip()!r}")
                if PLY_TYPES[words[2]][0] not in "iu":
                    raise InputError(f"corrupt PLY header: a list length must be an integer type in {raw.strip()!r}")
                prop = _Property(words[4], PLY_TYPES[words[3]], PLY_TYPES[words[2]])
            elif len(words) == 3 and words[1] in PLY_TYPES:
                prop = _Property(words[2], PLY_TYPES[words[1]], None)
            else:
                raise InputError(f"corrupt PLY header: cannot parse {raw.strip()!r}")
            if any(p.name == prop.name for p in props):
                raise InputError(
                    f"corrupt PLY header: property {prop.name!r} of element {elements[-1].name!r} is declared twice"
                )
            if len(props) == _MAX_PROPERTIES:
                raise InputError(f"corrupt PLY header: more than {_MAX_PROPERTIES} properties in one element")
            props.append(prop)
        else:
            raise InputError(f"corrupt PLY header: unexpected line {raw.strip()[:80]!r}")
    close()
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(
            f"PLY format {fmt or '(missing)'!r} is unknown; expected ascii, binary_little_endian or binary_big_endian"
        )
    return fmt, elements, match.end()


def _face_list(element: _Element) -> int:
    """Index of the vertex-index list property of a face element."""
    for k, p in enumerate(element.properties):
        if p.name in _FACE_LISTS and p.count is not None:
            if p.base[0] not in "iu":
                raise InputError(f"corrupt PLY: face property {p.name!r} must hold integers")
            return k
    raise InputError("PLY face element has no 'vertex_indices' list property")


def read_ply(data: bytes) -> PlyData:
    """Parse a whole PLY file.

    Raises:
        InputError: a malformed header, a declared count the data does not match (more
            or fewer rows, truncation, bytes left over), a row with a missing or extra
            value, duplicate names, or vertices without x, y, z.
    """
    fmt, elements, offset = _parse_header(data)
    vertex = next((e for e in elements if e.name == "vertex"), None)
    if vertex is None:
        raise InputError("PLY file has no 'vertex' element")
    names = [p.name for p in vertex.properties]
    for axis in ("x", "y", "z"):
        if axis not in names:
            raise InputError(f"PLY vertex element lacks property {axis!r} (has {', '.join(names) or 'none'})")
    if any(p.count is not None for p in vertex.properties):
        raise InputError("PLY vertex element with list properties is not supported")
    check_count(vertex.count, "vertices", MAX_FILE_POINTS)
    if vertex.count == 0:
        raise InputError("PLY file holds no vertices")
    face = next((e for e in elements if e.name == "face" and e.count > 0), None)
    if face is not None:
        check_count(face.count, "faces", MAX_MESH_FACES)
        _face_list(face)
    if fmt == "ascii":
        table, faces = _read_ascii(data[offset:], elements, vertex, face)
    else:
        table, faces = _read_binary(data, offset, elements, vertex, face, "<" if fmt == "binary_little_endian" else ">")
    if faces is not None and len(faces) and (faces.min() < 0 or faces.max() >= vertex.count):
        raise InputError(
            f"corrupt PLY: a face names vertex {int(faces.min() if faces.min() < 0 else faces.max())}, "
            f"the file has vertices 0..{vertex.count - 1}"
        )
    return PlyData(table, faces)


# ---------------------------------------------------------------- ascii


def _read_ascii(
    body: bytes, elements: list[_Element], vertex: _Element, face: _Element | None
) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    rows = [line for line in body.decode("ascii", errors="replace").splitlines() if line.strip()]
    declared = sum(e.count for e in elements)
    if len(rows) < declared:
        have = len(rows) - sum(e.count for e in elements[: elements.index(vertex)])
        if have < vertex.count:
            raise InputError(
                f"corrupt PLY: the header promises {vertex.count} vertices, "
                f"the file holds {max(have, 0)}; fix the 'element vertex' count"
            )
        raise InputError(f"corrupt PLY: the header declares {declared} rows in all, the file holds {len(rows)}")
    if len(rows) > declared:
        raise InputError(
            f"corrupt PLY: the file holds {len(rows)} rows, more than the {declared} the header "
            "declares; fix the element counts (a count smaller than the data drops points)"
        )
    start = {}
    at = 0
    for e in elements:
        start[e.name] = at
        at += e.count
    v_rows = rows[start["vertex"] : start["vertex"] + vertex.count]
    values = _ascii_table(v_rows, len(vertex.properties), "vertex", [p.name for p in vertex.properties])
    table = {p.name: values[:, k] for k, p in enumerate(vertex.properties)}
    faces = None
    if face is not None:
        faces = _ascii_faces(rows[start["face"] : start["face"] + face.count], face)
    return table, faces


def _ascii_table(rows: list[str], width: int, what: str, names: list[str]) -> np.ndarray:
    """(len(rows), width) float64: every row must hold exactly ``width`` numbers."""
    counts = np.fromiter((len(r.split()) for r in rows), dtype=np.int64, count=len(rows))
    bad = np.flatnonzero(counts != width)
    if len(bad):
        k = int(bad[0])
        raise InputError(
            f"corrupt PLY: {what} row {k} holds {int(counts[k])} values, the header declares "
            f"{width} ({' '.join(names)}); every row must hold every property"
        )
    try:
        return np.array(" ".join(rows).split(), dtype=np.float64).reshape(len(rows), width)
    except ValueError:
        raise InputError(f"corrupt PLY: a {what} row holds something that is not a number") from None


def _ascii_faces(rows: list[str], face: _Element) -> np.ndarray:
    k_list = _face_list(face)
    if any(p.count is not None for p in face.properties[:k_list]):
        raise InputError("PLY face element with a list property before 'vertex_indices' is not supported")
    polygons: list[list[int]] = []
    for r, row in enumerate(rows):
        words = row.split()
        try:
            n = int(words[k_list])
            polygon = [int(w) for w in words[k_list + 1 : k_list + 1 + n]]
        except (ValueError, IndexError):
            raise InputError(f"corrupt PLY: face row {r} is not a list of vertex indices") from None
        if n < 3 or len(polygon) != n:
            raise InputError(
                f"corrupt PLY: face row {r} declares {n} vertices and holds {len(polygon)}; a face needs at least 3"
            )
        polygons.append(polygon)
    return triangulate(polygons)


def triangulate(polygons: list[list[int]] | np.ndarray) -> np.ndarray:
    """(F, 3) int64 triangles from polygons (a fan around each polygon's first vertex)."""
    if isinstance(polygons, np.ndarray):
        n = polygons.shape[1]
        fan = [polygons[:, [0, k, k + 1]] for k in range(1, n - 1)]
        return np.stack(fan, axis=1).reshape(-1, 3).astype(np.int64)
    tris = [(p[0], p[k], p[k + 1]) for p in polygons for k in range(1, len(p) - 1)]
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


# ---------------------------------------------------------------- binary


def _truncated(what: str, need: int, have: int) -> InputError:
    return InputError(
        f"corrupt PLY: truncated; the {what} need {need} bytes, {max(have, 0)} present "
        "(fix the element count or the file)"
    )


def _read_binary(
    data: bytes, offset: int, elements: list[_Element], vertex: _Element, face: _Element | None, endian: str
) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    table: dict[str, np.ndarray] = {}
    faces = None
    for e in elements:
        if all(p.count is None for p in e.properties):
            dtype = np.dtype([(p.name, endian + p.base) for p in e.properties])
            need = e.count * dtype.itemsize
            if need > len(data) - offset:
                raise _truncated(f"{e.count} {e.name} rows", need, len(data) - offset)
            if e is vertex:
                rows = np.frombuffer(data, dtype=dtype, count=e.count, offset=offset)
                table = {name: rows[name].astype(np.float64) for name in dtype.names or ()}
            offset += need
        else:
            offset, polys = _list_element(data, offset, e, endian, want=e is face)
            if e is face:
                faces = polys
    left = data[offset:]
    if left.strip(b" \t\r\n\x00"):
        raise InputError(
            f"corrupt PLY: {len(left)} bytes follow the elements the header declares; "
            "fix the element counts (a count smaller than the data drops points)"
        )
    return table, faces


def _list_element(data: bytes, offset: int, e: _Element, endian: str, want: bool) -> tuple[int, np.ndarray | None]:
    """Walk an element with list properties: the end offset, and its triangles if ``want``."""
    if e.count == 0:
        return offset, (np.zeros((0, 3), np.int64) if want else None)
    # The first row's list lengths; if every row has them, the element is a plain table.
    lengths = []
    at = offset
    for p in e.properties:
        if p.count is None:
            at += np.dtype(p.base).itemsize
            continue
        size = np.dtype(p.count).itemsize
        if at + size > len(data):
            raise _truncated(f"{e.name} rows", at + size - offset, len(data) - offset)
        n = int(np.frombuffer(data, dtype=endian + p.count, count=1, offset=at)[0])
        if n < 0:
            raise InputError(f"corrupt PLY: a {e.name} row declares a list of {n} items")
        lengths.append(n)
        at += size + n * np.dtype(p.base).itemsize
    fields: list[tuple[Any, ...]] = []
    k = 0
    for p in e.properties:
        if p.count is None:
            fields.append((p.name, endian + p.base))
        else:
            fields.append((f"{p.name}__n", endian + p.count))
            fields.append((p.name, endian + p.base, (lengths[k],)))
            k += 1
    dtype = np.dtype(fields)
    if e.count * dtype.itemsize <= len(data) - offset:
        rows = np.frombuffer(data, dtype=dtype, count=e.count, offset=offset)
        k = 0
        uniform = True
        for p in e.properties:
            if p.count is not None:
                uniform &= bool(np.all(rows[f"{p.name}__n"] == lengths[k]))
                k += 1
        if uniform:
            polys = None
            if want:
                k_list = _face_list(e)
                name = e.properties[k_list].name
                n = lengths[[q.name for q in e.properties if q.count is not None].index(name)]
                if n < 3:
                    raise InputError(f"corrupt PLY: faces of {n} vertices; a face needs at least 3")
                polys = triangulate(rows[name].reshape(e.count, n).astype(np.int64))
            return offset + e.count * dtype.itemsize, polys
    # Rows of different lengths: walk them one by one (bounded).
    if e.count > _MAX_RAGGED_ROWS:
        raise InputError(
            f"PLY element {e.name!r} has {e.count} rows of different list lengths; "
            f"at most {_MAX_RAGGED_ROWS} are read (triangulate the mesh)"
        )
    polygons: list[list[int]] = []
    k_list = _face_list(e) if want else -1
    for _ in range(e.count):
        for k, p in enumerate(e.properties):
            if p.count is None:
                offset += np.dtype(p.base).itemsize
                continue
            size = np.dtype(p.count).itemsize
            if offset + size > len(data):
                raise _truncated(f"{e.count} {e.name} rows", offset + size, len(data))
            n = int(np.frombuffer(data, dtype=endian + p.count, count=1, offset=offset)[0])
            item = np.dtype(p.base).itemsize
            if n < 0 or offset + size + n * item > len(data):
                raise _truncated(f"{e.count} {e.name} rows", offset + size + max(n, 0) * item, len(data))
            if k == k_list:
                if n < 3:
                    raise InputError(f"corrupt PLY: a face of {n} vertices; a face needs at least 3")
                polygons.append(
                    np.frombuffer(data, dtype=endian + p.base, count=n, offset=offset + size).astype(np.int64).tolist()
                )
            offset += size + n * item
    return offset, (triangulate(polygons) if want else None)
