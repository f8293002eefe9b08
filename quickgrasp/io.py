"""Point-cloud files: read PLY, PCD, XYZ, NPY and NPZ; write deterministic binary PLY."""

from __future__ import annotations

import logging
import re
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from quickgrasp.errors import InputError

__all__ = ["CloudFile", "load_cloud", "save_ply", "SUPPORTED_SUFFIXES"]

log = logging.getLogger(__name__)

SUPPORTED_SUFFIXES = (".ply", ".pcd", ".xyz", ".txt", ".npy", ".npz")

# PLY scalar type names (both spellings of the spec) -> numpy base types.
_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_CONFIDENCE_NAMES = ("confidence", "scalar_confidence")
_NORMAL_NAMES = ("nx", "ny", "nz")


@dataclass(frozen=True)
class CloudFile:
    """A point cloud as read from a file.

    Attributes:
        points: (N, 3) float64 positions in the file's frame [m]. Non-finite values are
            kept; the planner drops them.
        normals: (N, 3) float64 surface normals as stored (not re-normalised), or None.
        confidence: (N,) float64 per-point reconstruction belief (1 = observed), or None.
    """

    points: np.ndarray
    normals: np.ndarray | None = None
    confidence: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"cloud points must be an (N, 3) array, got shape {pts.shape}")
        if len(pts) == 0:
            raise InputError("the cloud holds no points")
        object.__setattr__(self, "points", pts)
        if self.normals is not None:
            nrm = np.asarray(self.normals, dtype=np.float64)
            if nrm.shape != pts.shape:
                raise InputError(f"cloud normals must have the points' shape {pts.shape}, got {nrm.shape}")
            object.__setattr__(self, "normals", nrm)
        if self.confidence is not None:
            conf = np.asarray(self.confidence, dtype=np.float64)
            if conf.shape != (len(pts),):
                raise InputError(f"cloud confidence must have shape ({len(pts)},), got {conf.shape}")
            object.__setattr__(self, "confidence", conf)

    def __len__(self) -> int:
        return int(self.points.shape[0])


def load_cloud(path: str | Path) -> CloudFile:
    """Read a point cloud file; the format follows the file name's suffix.

    Formats:
        ``.ply``: ascii, binary little- or big-endian; vertex properties x, y, z,
            optional nx, ny, nz and ``confidence`` (or ``scalar_confidence``, the
            CloudCompare spelling). Other elements (faces) are ignored.
        ``.pcd``: ascii and binary (fields x, y, z, optional normal_x/y/z and
            ``confidence``); binary_compressed through Open3D (positions and normals).
        ``.xyz`` / ``.txt``: whitespace-separated text, ``#`` comments; 3 columns
            (x y z), 6 (+ nx ny nz) or 7 (+ confidence).
        ``.npy``: an (N, 3) or (N, 6) array (positions, then normals).
        ``.npz``: arrays ``points`` (N, 3), optional ``normals`` (N, 3) and ``confidence`` (N,).

    All positions are in metres.

    Raises:
        InputError: the file is missing, empty, of an unknown format, corrupt, or
            holds arrays of the wrong shape; the message names the file and the fix.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise InputError(
            f"{path}: unknown point-cloud format {path.suffix or '(no suffix)'!r}; "
            f"supported: {', '.join(SUPPORTED_SUFFIXES)}")
    if not path.exists():
        raise InputError(f"cloud file {path} does not exist")
    if not path.is_file():
        raise InputError(f"{path} is not a file")
    try:
        size = path.stat().st_size
        if size == 0:
            raise InputError("the file is empty (0 bytes)")
        reader = {".ply": _read_ply, ".pcd": _read_pcd, ".xyz": _read_xyz, ".txt": _read_xyz,
                  ".npy": _read_npy, ".npz": _read_npz}[suffix]
        cloud = reader(path)
    except InputError as exc:  # readers name the problem; add which file
        raise InputError(f"{path}: {exc}") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    log.debug("read %d points from %s (normals: %s, confidence: %s)", len(cloud), path,
              cloud.normals is not None, cloud.confidence is not None)
    return cloud


# ---------------------------------------------------------------- PLY

@dataclass(frozen=True)
class _PlyElement:
    name: str
    count: int
    # (name, base type, list count type or None)
    properties: tuple[tuple[str, str, str | None], ...]


def _parse_ply_header(data: bytes) -> tuple[str, list[_PlyElement], int]:
    """Format, elements and the byte offset where the body starts."""
    if not data.startswith(b"ply"):
        raise InputError("not a PLY file (it must start with 'ply')")
    match = re.search(rb"end_header[ \t]*\r?\n", data[:1 << 20])
    if match is None:
        raise InputError("corrupt PLY: no 'end_header' line")
    lines = data[:match.start()].decode("ascii", errors="replace").splitlines()
    fmt = ""
    elements: list[_PlyElement] = []
    props: list[tuple[str, str, str | None]] = []
    for raw in lines[1:]:
        words = raw.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3:
            if elements:
                elements[-1] = _PlyElement(elements[-1].name, elements[-1].count, tuple(props))
            try:
                count = int(words[2])
            except ValueError:
                raise InputError(f"corrupt PLY header line {raw!r}") from None
            elements.append(_PlyElement(words[1], count, ()))
            props = []
        elif words[0] == "property" and elements:
            if len(words) == 5 and words[1] == "list":
                if words[2] not in _PLY_TYPES or words[3] not in _PLY_TYPES:
                    raise InputError(f"corrupt PLY header: unknown type in {raw!r}")
                props.append((words[4], _PLY_TYPES[words[3]], _PLY_TYPES[words[2]]))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                props.append((words[2], _PLY_TYPES[words[1]], None))
            else:
                raise InputError(f"corrupt PLY header: cannot parse {raw!r}")
        else:
            raise InputError(f"corrupt PLY header: unexpected line {raw!r}")
    if elements:
        elements[-1] = _PlyElement(elements[-1].name, elements[-1].count, tuple(props))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(f"PLY format {fmt or '(missing)'!r} is unknown; "
                         "expected ascii, binary_little_endian or binary_big_endian")
    return fmt, elements, match.end()


def _read_ply(path: Path) -> CloudFile:
    data = path.read_bytes()
    fmt, elements, offset = _parse_ply_header(data)
    vertex = next((e for e in elements if e.name == "vertex"), None)
    if vertex is None:
        raise InputError("PLY file has no 'vertex' element")
    names = [p[0] for p in vertex.properties]
    for axis in ("x", "y", "z"):
        if axis not in names:
            raise InputError(f"PLY vertex element lacks property {axis!r} (has {', '.join(names)})")
    if vertex.count == 0:
        raise InputError("PLY file holds no vertices")
    if fmt == "ascii":
        table = _ply_ascii_vertices(data[offset:], elements, vertex)
    else:
        table = _ply_binary_vertices(data, offset, elements, vertex, "<" if fmt.endswith("little_endian") else ">")
    points = np.stack([table["x"], table["y"], table["z"]], axis=1)
    normals = None
    if all(n in names for n in _NORMAL_NAMES):
        normals = np.stack([table[n] for n in _NORMAL_NAMES], axis=1)
    confidence = next((table[n] for n in _CONFIDENCE_NAMES if n in names), None)
    faces = sum(e.count for e in elements if e.name == "face")
    if faces:
        log.warning("%s is a mesh (%d faces): planning on its %d vertices; sample the surface "
                    "(quickgrasp.mesh.sample_surface) for an even cloud", path, faces, vertex.count)
    return CloudFile(points, normals, confidence)


def _ply_ascii_vertices(body: bytes, elements: list[_PlyElement], vertex: _PlyElement) -> dict[str, np.ndarray]:
    lines = body.decode("ascii", errors="replace").splitlines()
    start = 0
    for element in elements:
        if element is vertex:
            break
        start += element.count
    rows = lines[start:start + vertex.count]
    if len(rows) < vertex.count:
        raise InputError(f"corrupt PLY: the header promises {vertex.count} vertices, the file holds {len(rows)}")
    if any(p[2] is not None for p in vertex.properties):
        raise InputError("PLY vertex element with list properties is not supported")
    width = len(vertex.properties)
    try:
        values = np.array(" ".join(rows).split(), dtype=np.float64)
    except ValueError:
        raise InputError("corrupt PLY: a vertex line holds a non-number") from None
    if values.size != width * vertex.count:
        raise InputError(f"corrupt PLY: vertex lines must hold {width} numbers each")
    values = values.reshape(vertex.count, width)
    return {p[0]: values[:, i] for i, p in enumerate(vertex.properties)}


def _ply_binary_vertices(data: bytes, offset: int, elements: list[_PlyElement], vertex: _PlyElement,
                         endian: str) -> dict[str, np.ndarray]:
    for element in elements:
        if element is vertex:
            break
        offset = _skip_binary_element(data, offset, element, endian)
    if any(p[2] is not None for p in vertex.properties):
        raise InputError("PLY vertex element with list properties is not supported")
    dtype = np.dtype([(p[0], endian + p[1]) for p in vertex.properties])
    need = dtype.itemsize * vertex.count
    if len(data) - offset < need:
        raise InputError(f"corrupt PLY: truncated; {vertex.count} vertices need {need} bytes, "
                         f"{len(data) - offset} present")
    table = np.frombuffer(data, dtype=dtype, count=vertex.count, offset=offset)
    return {name: table[name].astype(np.float64) for name in dtype.names}


def _skip_binary_element(data: bytes, offset: int, element: _PlyElement, endian: str) -> int:
    """Byte offset after ``element`` (rows with list properties are walked one by one)."""
    if all(p[2] is None for p in element.properties):
        return offset + element.count * sum(np.dtype(p[1]).itemsize for p in element.properties)
    for _ in range(element.count):
        for _name, base, count_type in element.properties:
            if count_type is None:
                offset += np.dtype(base).itemsize
                continue
            if offset + np.dtype(count_type).itemsize > len(data):
                raise InputError("corrupt PLY: truncated before the vertex element")
            n = int(np.frombuffer(data, dtype=endian + count_type, count=1, offset=offset)[0])
            offset += np.dtype(count_type).itemsize + n * np.dtype(base).itemsize
    return offset


def save_ply(path: str | Path, points: npt.ArrayLike, *, normals: npt.ArrayLike | None = None,
             colors: npt.ArrayLike | None = None, confidence: npt.ArrayLike | None = None,
             patch: npt.ArrayLike | None = None) -> Path:
    """Write a binary little-endian PLY; the same arrays always give the same bytes.

    Args:
        path: output file (parent folders are created).
        points: (N, 3) positions [m], stored as double (exact round trip).
        normals: optional (N, 3) normals, stored as double ``nx ny nz``.
        colors: optional (N, 3) uint8 RGB, stored as ``red green blue`` uchar.
        confidence: optional (N,) values, stored as double ``confidence``.
        patch: optional (N,) integer patch labels (-1 = none), stored as int ``patch``.

    Returns:
        The path written.
    """
    cloud = CloudFile(np.asarray(points, dtype=np.float64),
                      None if normals is None else np.asarray(normals, dtype=np.float64),
                      None if confidence is None else np.asarray(confidence, dtype=np.float64))
    n = len(cloud)
    fields: list[tuple[str, str, np.ndarray]] = [
        ("x", "<f8", cloud.points[:, 0]), ("y", "<f8", cloud.points[:, 1]), ("z", "<f8", cloud.points[:, 2])]
    if cloud.normals is not None:
        fields += [(name, "<f8", cloud.normals[:, i]) for i, name in enumerate(_NORMAL_NAMES)]
    if colors is not None:
        rgb = np.asarray(colors)
        if rgb.shape != (n, 3):
            raise InputError(f"colors must have shape ({n}, 3), got {rgb.shape}")
        if rgb.dtype != np.uint8:
            if rgb.size and (np.nanmin(rgb) < 0 or np.nanmax(rgb) > 255):
                raise InputError("colors must be uint8 RGB values in 0..255")
            rgb = rgb.astype(np.uint8)
        fields += [(name, "u1", rgb[:, i]) for i, name in enumerate(("red", "green", "blue"))]
    if cloud.confidence is not None:
        fields.append(("confidence", "<f8", cloud.confidence))
    if patch is not None:
        labels = np.asarray(patch)
        if labels.shape != (n,) or not np.issubdtype(labels.dtype, np.integer):
            raise InputError(f"patch labels must be an integer array of shape ({n},), got {labels.dtype} {labels.shape}")
        fields.append(("patch", "<i4", labels))
    type_names = {"<f8": "double", "u1": "uchar", "<i4": "int"}
    header = ["ply", "format binary_little_endian 1.0", "comment written by quickgrasp",
              f"element vertex {n}"]
    header += [f"property {type_names[t]} {name}" for name, t, _ in fields]
    header.append("end_header")
    table = np.empty(n, dtype=np.dtype([(name, t) for name, t, _ in fields]))
    for name, _t, values in fields:
        table[name] = values
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(("\n".join(header) + "\n").encode("ascii") + table.tobytes())
    return path


# ---------------------------------------------------------------- other formats

_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4",
              ("I", 8): "i8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}


def _read_pcd(path: Path) -> CloudFile:
    """PCD v0.7 ascii and binary (our parser, keeps a ``confidence`` field); binary_compressed via Open3D."""
    data = path.read_bytes()
    header: dict[str, list[str]] = {}
    offset = 0
    while offset < len(data):
        end = data.find(b"\n", offset)
        end = len(data) if end < 0 else end
        words = data[offset:end].decode("ascii", errors="replace").split("#", 1)[0].split()
        offset = end + 1
        if words:
            header[words[0].upper()] = words[1:]
            if words[0].upper() == "DATA":
                break
    if "FIELDS" not in header or "DATA" not in header:
        raise InputError("not a PCD file (no FIELDS/DATA header)")
    mode = (header["DATA"] or ["?"])[0].lower()
    if mode == "binary_compressed":
        return _read_pcd_open3d(path)
    if mode not in ("ascii", "binary"):
        raise InputError(f"PCD DATA {mode!r} is unknown; expected ascii, binary or binary_compressed")
    fields = header["FIELDS"]
    try:
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
        n = int(header["POINTS"][0]) if "POINTS" in header else \
            int(header["WIDTH"][0]) * int(header.get("HEIGHT", ["1"])[0])
        types = [_PCD_TYPES[(t.upper(), int(z))] for t, z in zip(header["TYPE"], header["SIZE"])]
    except (KeyError, ValueError, IndexError):
        raise InputError("corrupt PCD header: SIZE/TYPE/COUNT/POINTS missing or invalid") from None
    if not len(fields) == len(counts) == len(types):
        raise InputError("corrupt PCD header: FIELDS, SIZE, TYPE and COUNT differ in length")
    for axis in ("x", "y", "z"):
        if axis not in fields:
            raise InputError(f"PCD file lacks field {axis!r} (has {', '.join(fields)})")
    if n <= 0:
        raise InputError("PCD file holds no points")
    columns = [f if c == 1 else f"{f}_{i}" for f, c in zip(fields, counts) for i in range(c)]
    if mode == "ascii":
        try:
            values = np.array(data[offset:].decode("ascii").split(), dtype=np.float64)
        except (UnicodeDecodeError, ValueError):
            raise InputError("corrupt PCD: a data line holds a non-number") from None
        if values.size != n * len(columns):
            raise InputError(f"corrupt PCD: POINTS {n} x {len(columns)} values expected, {values.size} found")
        table = {name: values.reshape(n, len(columns))[:, i] for i, name in enumerate(columns)}
    else:
        dtype = np.dtype([(name, "<" + t) for name, t, c in zip(fields, types, counts)
                          for name in ([name] if c == 1 else [f"{name}_{i}" for i in range(c)])])
        if len(data) - offset < n * dtype.itemsize:
            raise InputError(f"corrupt PCD: truncated; {n} points need {n * dtype.itemsize} bytes, "
                             f"{len(data) - offset} present")
        rows = np.frombuffer(data, dtype=dtype, count=n, offset=offset)
        table = {name: rows[name].astype(np.float64) for name in columns}
    points = np.stack([table["x"], table["y"], table["z"]], axis=1)
    normal_names = ("normal_x", "normal_y", "normal_z")
    normals = np.stack([table[k] for k in normal_names], axis=1) if all(k in table for k in normal_names) else None
    confidence = next((table[k] for k in _CONFIDENCE_NAMES if k in table), None)
    return CloudFile(points, normals, confidence)


def _read_pcd_open3d(path: Path) -> CloudFile:
    import open3d as o3d  # local: keeps `import quickgrasp` light

    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        pcd = o3d.io.read_point_cloud(str(path), format="pcd", remove_nan_points=False,
                                      remove_infinite_points=False)
    points = np.asarray(pcd.points, dtype=np.float64).copy()
    if len(points) == 0:
        raise InputError("PCD file holds no points or could not be parsed")
    normals = np.asarray(pcd.normals, dtype=np.float64).copy() if pcd.has_normals() else None
    return CloudFile(points, normals)


def _read_xyz(path: Path) -> CloudFile:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy warns on a file of only comments; handled below
        try:
            values = np.loadtxt(path, dtype=np.float64, comments="#", ndmin=2, encoding="utf-8")
        except UnicodeDecodeError:
            raise InputError("not a text file; .xyz/.txt clouds are whitespace-separated numbers") from None
        except ValueError as exc:
            text = str(exc).split(";")[0].rstrip(".")  # drop numpy's `usecols` advice
            if "number of columns changed" in text:
                raise InputError(f"lines hold different numbers of columns ({text}); use 3 (x y z), "
                                 "6 (+ nx ny nz) or 7 (+ confidence) on every line") from None
            raise InputError(f"a line holds something that is not a number ({text}); "
                             "separate values by spaces or tabs") from None
    if values.size == 0:
        raise InputError("holds no points (only blank or comment lines)")
    if values.shape[1] not in (3, 6, 7):
        raise InputError(f"lines hold {values.shape[1]} columns; use 3 (x y z), 6 (+ nx ny nz) "
                         "or 7 (+ confidence)")
    return _split_columns(values)


def _split_columns(values: np.ndarray) -> CloudFile:
    normals = values[:, 3:6].copy() if values.shape[1] >= 6 else None
    confidence = values[:, 6].copy() if values.shape[1] == 7 else None
    return CloudFile(values[:, :3].copy(), normals, confidence)


def _load_npy(source, what: str) -> np.ndarray:
    try:
        array = np.load(source, allow_pickle=False)
    except (ValueError, EOFError) as exc:
        raise InputError(f"cannot read {what} (corrupt, or holds Python objects): {exc}") from None
    if not np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.complexfloating):
        raise InputError(f"{what} must hold real numbers, got dtype {array.dtype}")
    return array


def _read_npy(path: Path) -> CloudFile:
    array = _load_npy(path, "the .npy array")
    if array.ndim != 2 or array.shape[1] not in (3, 6) or array.shape[0] == 0:
        raise InputError(f"the .npy array must have shape (N, 3) or (N, 6) with N > 0, got {array.shape}")
    return _split_columns(array.astype(np.float64))


def _read_npz(path: Path) -> CloudFile:
    try:
        archive = np.load(path, allow_pickle=False)
    except (ValueError, zipfile.BadZipFile) as exc:
        raise InputError(f"not a valid .npz archive: {exc}") from None
    with archive:
        keys = sorted(archive.files)
        if "points" not in keys:
            raise InputError(f".npz archive needs an array 'points' (N, 3); it holds {keys or 'nothing'}")
        arrays = {}
        for key in ("points", "normals", "confidence"):
            if key in keys:
                try:
                    arrays[key] = np.asarray(archive[key])
                except (ValueError, zipfile.BadZipFile, EOFError) as exc:
                    raise InputError(f"array {key!r} is unreadable: {exc}") from None
    for key, array in arrays.items():
        if not np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.complexfloating):
            raise InputError(f"array {key!r} must hold real numbers, got dtype {array.dtype}")
    points = arrays["points"].astype(np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] == 0:
        raise InputError(f"array 'points' must have shape (N, 3) with N > 0, got {points.shape}")
    return CloudFile(points, arrays.get("normals"), arrays.get("confidence"))
