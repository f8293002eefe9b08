"""Point-cloud files: read PLY, PCD, XYZ, NPY, NPZ and meshes (OBJ, STL, PLY faces); write deterministic binary PLY."""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, cast

import numpy as np
import numpy.typing as npt

from quickgrasp.checks import real_array
from quickgrasp.errors import InputError
from quickgrasp.fileio import atomic_write_bytes, check_input_path
from quickgrasp.limits import read_bounded

__all__ = ["CloudFile", "load_cloud", "save_ply", "SUPPORTED_SUFFIXES", "MESH_SUFFIXES", "DEFAULT_MESH_POINTS"]

log = logging.getLogger(__name__)

SUPPORTED_SUFFIXES = (".ply", ".pcd", ".xyz", ".txt", ".npy", ".npz", ".obj", ".stl")
#: Mesh formats: their surface is sampled (a ``.ply`` with faces is a mesh too).
MESH_SUFFIXES = (".obj", ".stl")
#: Surface samples drawn from a mesh file.
DEFAULT_MESH_POINTS = 30000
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
        pts = real_array("cloud points", self.points)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"cloud points must be an (N, 3) array, got shape {pts.shape}")
        if len(pts) == 0:
            raise InputError("the cloud holds no points")
        object.__setattr__(self, "points", pts)
        if self.normals is not None:
            nrm = real_array("cloud normals", self.normals)
            if nrm.shape != pts.shape:
                raise InputError(f"cloud normals must have the points' shape {pts.shape}, got {nrm.shape}")
            object.__setattr__(self, "normals", nrm)
        if self.confidence is not None:
            conf = real_array("cloud confidence", self.confidence)
            if conf.shape != (len(pts),):
                raise InputError(f"cloud confidence must have shape ({len(pts)},), got {conf.shape}")
            object.__setattr__(self, "confidence", conf)

    def __len__(self) -> int:
        return int(self.points.shape[0])


def load_cloud(path: str | Path, *, mesh_points: int = DEFAULT_MESH_POINTS) -> CloudFile:
    """Read a point cloud file, or sample a mesh file's surface; the format follows the suffix.

    Formats:
        ``.ply``: ascii, binary little- or big-endian; vertex properties x, y, z,
            optional nx, ny, nz and ``confidence`` (or ``scalar_confidence``, the
            CloudCompare spelling). A PLY with faces is a mesh (below).
        ``.pcd``: ascii, binary and binary_compressed (fields x, y, z, optional
            normal_x/y/z and ``confidence``).
        ``.xyz`` / ``.txt``: whitespace-separated text, ``#`` comments; 3 columns
            (x y z), 6 (+ nx ny nz) or 7 (+ confidence).
        ``.npy``: an (N, 3) or (N, 6) array (positions, then normals).
        ``.npz``: arrays ``points`` (N, 3), optional ``normals`` (N, 3) and ``confidence`` (N,).
        ``.obj``, ``.stl``, ``.ply`` with faces: a triangle mesh; ``mesh_points`` points
            are sampled uniformly by area from a fixed seed (the same file always gives
            the same cloud); normals are left to the planner.

    All positions are in metres. Every size a file declares (counts, shapes) is checked
    against the file's real size before anything is allocated.

    Raises:
        InputError: the file is missing (or a dangling symlink, a symlink loop, a folder),
            empty, of an unknown format, corrupt, lies about its size, or holds arrays of
            the wrong shape; the message names the file and the fix.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise InputError(
            f"{path}: unknown point-cloud format {path.suffix or '(no suffix)'!r}; "
            f"supported: {', '.join(SUPPORTED_SUFFIXES)}"
        )
    if isinstance(mesh_points, bool) or not isinstance(mesh_points, int) or mesh_points < 1:
        raise InputError(f"mesh_points must be a positive integer, got {mesh_points!r}")
    path = check_input_path(path, what="cloud file")
    try:
        data = read_bounded(path, "downsample the cloud first")
        reader = {
            ".ply": _read_ply,
            ".pcd": _read_pcd,
            ".xyz": _read_xyz,
            ".txt": _read_xyz,
            ".npy": _read_npy,
            ".npz": _read_npz,
            ".obj": _read_obj,
            ".stl": _read_stl,
        }[suffix]
        cloud = reader(data, mesh_points)
    except InputError as exc:  # readers name the problem; add which file
        raise InputError(f"{path}: {exc}") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    log.debug(
        "read %d points from %s (normals: %s, confidence: %s)",
        len(cloud),
        path,
        cloud.normals is not None,
        cloud.confidence is not None,
    )
    return cloud


# ---------------------------------------------------------------- PLY and meshes


def _mesh_cloud(vertices: np.ndarray, faces: np.ndarray, mesh_points: int) -> CloudFile:
    from quickgrasp.meshfile import mesh_to_points

    log.info("a mesh of %d triangles: sampling %d surface points", len(faces), mesh_points)
    return CloudFile(mesh_to_points(vertices, faces, mesh_points))


def _read_ply(data: bytes, mesh_points: int) -> CloudFile:
    from quickgrasp.plyfile import read_ply

    ply = read_ply(data)
    table = ply.vertex
    points = np.stack([table["x"], table["y"], table["z"]], axis=1)
    if ply.faces is not None and len(ply.faces):
        return _mesh_cloud(points, ply.faces, mesh_points)
    normals = None
    if all(n in table for n in _NORMAL_NAMES):
        normals = np.stack([table[n] for n in _NORMAL_NAMES], axis=1)
    confidence = next((table[n] for n in _CONFIDENCE_NAMES if n in table), None)
    return CloudFile(points, normals, confidence)


def _read_obj(data: bytes, mesh_points: int) -> CloudFile:
    from quickgrasp.meshfile import read_obj

    return _mesh_cloud(*read_obj(data), mesh_points)


def _read_stl(data: bytes, mesh_points: int) -> CloudFile:
    from quickgrasp.meshfile import read_stl

    return _mesh_cloud(*read_stl(data), mesh_points)


def save_ply(
    path: str | Path,
    points: npt.ArrayLike,
    *,
    normals: npt.ArrayLike | None = None,
    colors: npt.ArrayLike | None = None,
    confidence: npt.ArrayLike | None = None,
    patch: npt.ArrayLike | None = None,
    precision: Literal["double", "float"] = "double",
    comment: str = "written by quickgrasp",
) -> Path:
    """Write a binary little-endian PLY atomically; the same arrays always give the same bytes.

    The one PLY writer of both packages (the testbed writes its clouds with it).

    Args:
        path: output file (parent folders are created).
        points: (N, 3) positions [m], stored as ``precision`` (double: an exact round trip).
        normals: optional (N, 3) normals, stored as ``precision`` ``nx ny nz``.
        colors: optional (N, 3) uint8 RGB, stored as ``red green blue`` uchar.
        confidence: optional (N,) values, stored as ``precision`` ``confidence``.
        patch: optional (N,) integer patch labels (-1 = none), stored as int ``patch``.
        precision: "double" (float64) or "float" (float32, half the size) for the real-valued properties.
        comment: the header's comment line (one line of ASCII).

    Returns:
        The path written.
    """
    # CloudFile coerces and checks array-likes in __post_init__.
    cloud = CloudFile(cast(np.ndarray, points), cast(np.ndarray | None, normals), cast(np.ndarray | None, confidence))
    n = len(cloud)
    if precision not in ("double", "float"):
        raise InputError(f"precision must be 'double' or 'float', got {precision!r}")
    if not comment.isascii() or "\n" in comment or "\r" in comment:
        raise InputError(f"the PLY comment must be one line of ASCII, got {comment!r}")
    real = "<f8" if precision == "double" else "<f4"
    fields: list[tuple[str, str, np.ndarray]] = [
        ("x", real, cloud.points[:, 0]),
        ("y", real, cloud.points[:, 1]),
        ("z", real, cloud.points[:, 2]),
    ]
    if cloud.normals is not None:
        fields += [(name, real, cloud.normals[:, i]) for i, name in enumerate(_NORMAL_NAMES)]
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
        fields.append(("confidence", real, cloud.confidence))
    if patch is not None:
        labels = np.asarray(patch)
        if labels.shape != (n,) or not np.issubdtype(labels.dtype, np.integer):
            raise InputError(
                f"patch labels must be an integer array of shape ({n},), got {labels.dtype} {labels.shape}"
            )
        fields.append(("patch", "<i4", labels))
    type_names = {"<f8": "double", "<f4": "float", "u1": "uchar", "<i4": "int"}
    header = ["ply", "format binary_little_endian 1.0", f"comment {comment}", f"element vertex {n}"]
    header += [f"property {type_names[t]} {name}" for name, t, _ in fields]
    header.append("end_header")
    table = np.empty(n, dtype=np.dtype([(name, t) for name, t, _ in fields]))
    for name, _t, values in fields:
        table[name] = values
    return atomic_write_bytes(path, ("\n".join(header) + "\n").encode("ascii") + table.tobytes())


# ---------------------------------------------------------------- other formats


def _read_pcd(data: bytes, _mesh_points: int) -> CloudFile:
    from quickgrasp.pcdfile import read_pcd

    table = read_pcd(data)
    points = np.stack([table["x"], table["y"], table["z"]], axis=1)
    names = ("normal_x", "normal_y", "normal_z")
    normals = np.stack([table[k] for k in names], axis=1) if all(k in table for k in names) else None
    confidence = next((table[k] for k in _CONFIDENCE_NAMES if k in table), None)
    return CloudFile(points, normals, confidence)


def _read_xyz(data: bytes, _mesh_points: int) -> CloudFile:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not a text file; .xyz/.txt clouds are whitespace-separated numbers") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy warns on a file of only comments; handled below
        try:
            values = np.loadtxt(text.splitlines(), dtype=np.float64, comments="#", ndmin=2)
        except ValueError as exc:
            first = str(exc).split(";")[0].rstrip(".")  # drop numpy's `usecols` advice
            if "number of columns changed" in first:
                raise InputError(
                    f"lines hold different numbers of columns ({first}); use 3 (x y z), "
                    "6 (+ nx ny nz) or 7 (+ confidence) on every line"
                ) from None
            raise InputError(
                f"a line holds something that is not a number ({first[:120]}); separate values by spaces or tabs"
            ) from None
    if values.size == 0:
        raise InputError("holds no points (only blank or comment lines)")
    if values.shape[1] not in (3, 6, 7):
        raise InputError(f"lines hold {values.shape[1]} columns; use 3 (x y z), 6 (+ nx ny nz) or 7 (+ confidence)")
    return _split_columns(values)


def _split_columns(values: np.ndarray) -> CloudFile:
    normals = values[:, 3:6].copy() if values.shape[1] >= 6 else None
    confidence = values[:, 6].copy() if values.shape[1] == 7 else None
    return CloudFile(values[:, :3].copy(), normals, confidence)


def _read_npy(data: bytes, _mesh_points: int) -> CloudFile:
    from quickgrasp.npyfile import read_npy

    array = read_npy(data)
    if array.ndim != 2 or array.shape[1] not in (3, 6) or array.shape[0] == 0:
        raise InputError(f"the .npy array must have shape (N, 3) or (N, 6) with N > 0, got {array.shape}")
    return _split_columns(array.astype(np.float64))


def _read_npz(data: bytes, _mesh_points: int) -> CloudFile:
    from quickgrasp.npyfile import read_npz

    arrays, keys = read_npz(data, ("points", "normals", "confidence"))
    if "points" not in arrays:
        raise InputError(f".npz archive needs an array 'points' (N, 3); it holds {keys or 'nothing'}")
    points = arrays["points"].astype(np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] == 0:
        raise InputError(f"array 'points' must have shape (N, 3) with N > 0, got {points.shape}")
    return CloudFile(points, arrays.get("normals"), arrays.get("confidence"))
