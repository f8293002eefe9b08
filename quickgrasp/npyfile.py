""".npy arrays and .npz archives read without pickle, their declared shapes checked against the bytes."""

from __future__ import annotations

import io
import zipfile
import zlib

import numpy as np

from quickgrasp.errors import InputError
from quickgrasp.limits import MAX_FILE_BYTES

__all__ = ["read_npy", "read_npz"]

_MAGIC = b"\x93NUMPY"
_MAX_HEADER = 1 << 16
#: Errors zipfile and zlib raise on damaged archives.
_ZIP_ERRORS = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    zlib.error,
    EOFError,
    OSError,
    ValueError,
    NotImplementedError,
    RuntimeError,
    OverflowError,
    KeyError,
    IndexError,
)


def _header(stream: io.BufferedIOBase, what: str) -> tuple[tuple[int, ...], np.dtype, bool]:
    """Shape, dtype and Fortran order of a .npy stream positioned at its start."""
    magic = stream.read(8)
    if len(magic) < 8 or not magic.startswith(_MAGIC):
        raise InputError(f"{what}: not a .npy file (it must start with \\x93NUMPY)")
    major = magic[6]
    if major not in (1, 2, 3):
        raise InputError(f"{what}: unknown .npy format version {major}.{magic[7]}")
    size_bytes = 2 if major == 1 else 4
    raw = stream.read(size_bytes)
    if len(raw) < size_bytes:
        raise InputError(f"{what}: the .npy header is cut short")
    length = int.from_bytes(raw, "little")
    if length > _MAX_HEADER:
        raise InputError(f"{what}: the .npy header claims {length} bytes; a real one is under 64 KiB")
    text = stream.read(length)
    if len(text) < length:
        raise InputError(f"{what}: the .npy header is cut short")
    try:
        import ast

        header = ast.literal_eval(text.decode("latin1" if major < 3 else "utf8"))
        descr, fortran, shape = header["descr"], header["fortran_order"], header["shape"]
        if not isinstance(shape, tuple) or not all(isinstance(s, int) and s >= 0 for s in shape):
            raise ValueError("shape")
        if not isinstance(fortran, bool):
            raise ValueError("fortran_order")
        dtype = np.lib.format.descr_to_dtype(descr)
    except Exception:  # any damage to the header text: a SyntaxError, KeyError, TypeError, ...
        raise InputError(
            f"{what}: the .npy header is damaged (not a valid dict of descr, "
            "fortran_order, shape); save the array again with numpy.save"
        ) from None
    if dtype.hasobject:
        raise InputError(
            f"{what}: it holds Python objects (dtype {dtype}); save a plain float array "
            "(numpy.save(path, points.astype(float)))"
        )
    if dtype.names is not None or dtype.subdtype is not None:
        raise InputError(f"{what}: it has a structured dtype {dtype}; save a plain (N, 3) float array")
    if dtype.kind not in "iuf":
        kind = "complex numbers" if dtype.kind == "c" else f"dtype {dtype}"
        raise InputError(f"{what}: it must hold real numbers, got {kind}")
    return shape, dtype, fortran


def _array(stream: io.BufferedIOBase, available: int, what: str) -> np.ndarray:
    """Read one .npy array whose data may occupy at most ``available`` bytes after its header."""
    start = stream.tell()
    shape, dtype, fortran = _header(stream, what)
    count = 1
    for s in shape:
        count *= s
    need = count * dtype.itemsize
    have = available - (stream.tell() - start)
    if need != have:
        raise InputError(
            f"{what}: the header claims shape {shape} ({need} bytes), the file holds {have} "
            "bytes of data; the file is damaged or truncated"
        )
    if need > MAX_FILE_BYTES:
        raise InputError(f"{what}: it holds {need} bytes, more than {MAX_FILE_BYTES}; downsample it first")
    data = stream.read(need)
    if len(data) != need:
        raise InputError(f"{what}: truncated; {need} bytes of data expected, {len(data)} present")
    array = np.frombuffer(data, dtype=dtype, count=count)
    return array.reshape(shape, order="F" if fortran else "C")


def read_npy(data: bytes) -> np.ndarray:
    """The array of a whole .npy file (no pickle; the shape must match the bytes)."""
    return _array(io.BytesIO(data), len(data), "cannot read the .npy array")


def read_npz(data: bytes, wanted: tuple[str, ...]) -> tuple[dict[str, np.ndarray], list[str]]:
    """The ``wanted`` arrays of a .npz archive that it holds, and the names of all its arrays.

    Raises:
        InputError: not a zip archive, a damaged directory, a member that fails its
            checksum or decompression, a member whose .npy header lies about its size.
    """
    if data.startswith(_MAGIC):
        raise InputError("is a .npy array, not a .npz archive; rename it to .npy")
    if not data.startswith(b"PK"):
        raise InputError(
            "not a valid .npz archive (a zip of .npy arrays, as numpy.savez writes): the file does not start like a zip"
        )
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except _ZIP_ERRORS as exc:
        raise InputError(f"not a valid .npz archive: the zip directory is damaged ({exc})") from None
    with archive:
        try:
            infos = archive.infolist()
        except _ZIP_ERRORS as exc:
            raise InputError(f"not a valid .npz archive ({exc})") from None
        names = sorted(i.filename[:-4] if i.filename.endswith(".npy") else i.filename for i in infos)
        arrays = {}
        for key in wanted:
            info = next((i for i in infos if i.filename in (key + ".npy", key)), None)
            if info is None:
                continue
            if info.file_size > MAX_FILE_BYTES:
                raise InputError(f"array {key!r} claims {info.file_size} bytes; at most {MAX_FILE_BYTES} are read")
            if info.compress_type != zipfile.ZIP_STORED and info.file_size > 1100 * max(info.compress_size, 1):
                raise InputError(
                    f"array {key!r}: {info.compress_size} compressed bytes cannot hold "
                    f"{info.file_size}; the archive is damaged"
                )
            try:
                with archive.open(info) as member:
                    # Read the member whole (its CRC is checked at the end), then parse it.
                    raw = member.read(info.file_size + 1)
            except _ZIP_ERRORS as exc:
                raise InputError(
                    f"array {key!r} is unreadable (a damaged or unsupported zip member: "
                    f"{exc}); save the archive again with numpy.savez"
                ) from None
            if len(raw) != info.file_size:
                raise InputError(
                    f"array {key!r} is unreadable: the zip says {info.file_size} bytes, it unpacks to {len(raw)}"
                )
            arrays[key] = _array(io.BytesIO(raw), len(raw), f"array {key!r} is unreadable")
    return arrays, names
