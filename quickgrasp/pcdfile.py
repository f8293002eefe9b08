"""PCD v0.7 files (ascii, binary, binary_compressed), every declared size checked before reading."""

from __future__ import annotations

import numpy as np

from quickgrasp.errors import InputError
from quickgrasp.limits import MAX_FILE_POINTS, check_count

__all__ = ["read_pcd", "lzf_decompress"]

_TYPES = {
    ("F", 4): "f4",
    ("F", 8): "f8",
    ("I", 1): "i1",
    ("I", 2): "i2",
    ("I", 4): "i4",
    ("I", 8): "i8",
    ("U", 1): "u1",
    ("U", 2): "u2",
    ("U", 4): "u4",
    ("U", 8): "u8",
}
_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")
#: Fields read as one value per point (COUNT must be 1).
SCALAR_FIELDS = ("x", "y", "z", "normal_x", "normal_y", "normal_z", "confidence", "scalar_confidence")
_MAX_HEADER = 1 << 20
#: LZF's best ratio: a 3-byte back-reference emits at most 264 bytes.
_LZF_MAX_RATIO = 88


def _header(data: bytes) -> tuple[dict[str, list[str]], int]:
    header: dict[str, list[str]] = {}
    offset = 0
    while True:
        if offset >= min(len(data), _MAX_HEADER):
            raise InputError("not a PCD file (no FIELDS/DATA header)")
        end = data.find(b"\n", offset, _MAX_HEADER)
        end = min(len(data), _MAX_HEADER) if end < 0 else end
        words = data[offset:end].decode("ascii", errors="replace").split("#", 1)[0].split()
        offset = end + 1
        if not words:
            continue
        key = words[0].upper()
        if key not in _KEYS:
            if "FIELDS" not in header:
                raise InputError("not a PCD file (no FIELDS/DATA header)")
            raise InputError(
                f"corrupt PCD header: unexpected line {words[0][:40]!r}; a header holds {', '.join(_KEYS)}"
            )
        if key in header:
            raise InputError(f"corrupt PCD header: {key} is given twice")
        header[key] = words[1:]
        if key == "DATA":
            break
    if "FIELDS" not in header:
        raise InputError("not a PCD file (no FIELDS/DATA header)")
    return header, offset


def _int(header: dict[str, list[str]], key: str, default: int | None = None) -> int:
    if key not in header:
        if default is None:
            raise InputError(f"corrupt PCD header: {key} is missing")
        return default
    words = header[key]
    try:
        if len(words) != 1:
            raise ValueError
        return int(words[0])
    except ValueError:
        raise InputError(f"corrupt PCD header: {key} must be one integer, got {' '.join(words)[:40]!r}") from None


def read_pcd(data: bytes) -> dict[str, np.ndarray]:
    """Parse a PCD file into its scalar fields: name -> (N,) float64.

    Raises:
        InputError: a malformed header (repeated or unknown fields, COUNT other than 1
            on x/y/z/normals, POINTS != WIDTH * HEIGHT), a declared size the data does not
            hold, a corrupt compressed block, or a row with a missing value.
    """
    header, offset = _header(data)
    fields = header["FIELDS"]
    if len(set(fields)) != len(fields):
        twice = sorted({f for f in fields if fields.count(f) > 1})
        raise InputError(f"corrupt PCD header: field(s) {', '.join(twice)} given twice")
    if "SIZE" not in header or "TYPE" not in header:
        raise InputError("corrupt PCD header: SIZE/TYPE/COUNT/POINTS missing or invalid")
    try:
        sizes = [int(s) for s in header["SIZE"]]
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
        types = [_TYPES[(t.upper(), z)] for t, z in zip(header["TYPE"], sizes)]
    except (KeyError, ValueError):
        raise InputError(
            "corrupt PCD header: SIZE/TYPE/COUNT/POINTS missing or invalid (TYPE F/I/U with SIZE 1, 2, 4 or 8)"
        ) from None
    if not len(fields) == len(counts) == len(sizes) == len(header["TYPE"]):
        raise InputError("corrupt PCD header: FIELDS, SIZE, TYPE and COUNT differ in length")
    for name, c in zip(fields, counts):
        if c < 1:
            raise InputError(f"corrupt PCD header: field {name!r} has COUNT {c}; it must be >= 1")
        if name in SCALAR_FIELDS and c != 1:
            raise InputError(
                f"corrupt PCD header: field {name!r} has COUNT {c}; {', '.join(SCALAR_FIELDS[:6])} must have COUNT 1"
            )
    for axis in ("x", "y", "z"):
        if axis not in fields:
            raise InputError(f"PCD file lacks field {axis!r} (has {', '.join(fields)})")
    width, height = _int(header, "WIDTH", -1), _int(header, "HEIGHT", 1)
    if "POINTS" in header:
        n = _int(header, "POINTS")
        if width >= 0 and width * height != n:
            raise InputError(
                f"corrupt PCD header: POINTS {n} differs from WIDTH x HEIGHT = {width} x {height} = {width * height}"
            )
    elif width >= 0:
        n = width * height
    else:
        raise InputError("corrupt PCD header: SIZE/TYPE/COUNT/POINTS missing or invalid (no POINTS or WIDTH)")
    if width < -1 or height < 0:
        raise InputError(f"corrupt PCD header: negative WIDTH or HEIGHT ({width} x {height})")
    check_count(n, "points", MAX_FILE_POINTS)
    if n == 0:
        raise InputError("PCD file holds no points")
    mode = (header["DATA"] or ["?"])[0].lower()
    # Row layout: scalar fields plain, COUNT > 1 fields as one sub-array each (never
    # expanded into names, whatever COUNT claims).
    row_bytes = sum(s * c for s, c in zip(sizes, counts))
    body = data[offset:]
    if mode == "ascii":
        return _ascii(body, fields, counts, n)
    if mode == "binary":
        if n * row_bytes > len(body):
            raise InputError(
                f"corrupt PCD: truncated; {n} points need {n * row_bytes} bytes, "
                f"{len(body)} present (fix POINTS or the file)"
            )
        if len(body) - n * row_bytes >= row_bytes:
            raise InputError(
                f"corrupt PCD: {len(body) - n * row_bytes} bytes follow the {n} points the header "
                "declares; fix POINTS (a count smaller than the data drops points)"
            )
        dtype = np.dtype([(f, "<" + t) if c == 1 else (f, "<" + t, (c,)) for f, t, c in zip(fields, types, counts)])
        rows = np.frombuffer(body, dtype=dtype, count=n)
        return {f: rows[f].astype(np.float64) for f, c in zip(fields, counts) if c == 1}
    if mode == "binary_compressed":
        if len(body) < 8:
            raise InputError("corrupt PCD: binary_compressed data lacks its 8-byte size header")
        packed, unpacked = (int(v) for v in np.frombuffer(body, dtype="<u4", count=2))
        if unpacked != n * row_bytes:
            raise InputError(
                f"corrupt PCD: the compressed block unpacks to {unpacked} bytes, "
                f"{n} points need {n * row_bytes} (fix POINTS or the file)"
            )
        if packed > len(body) - 8:
            raise InputError(
                f"corrupt PCD: truncated; the compressed block needs {packed} bytes, {len(body) - 8} present"
            )
        if unpacked > _LZF_MAX_RATIO * packed:
            raise InputError(f"corrupt PCD: {packed} compressed bytes cannot unpack to {unpacked}")
        raw = lzf_decompress(body[8 : 8 + packed], unpacked)
        # Compressed PCD is stored field by field (all x, then all y, ...).
        out, at = {}, 0
        for f, t, s, c in zip(fields, types, sizes, counts):
            if c == 1:
                out[f] = np.frombuffer(raw, dtype="<" + t, count=n, offset=at).astype(np.float64)
            at += n * s * c
        return out
    raise InputError(f"PCD DATA {mode!r} is unknown; expected ascii, binary or binary_compressed")


def _ascii(body: bytes, fields: list[str], counts: list[int], n: int) -> dict[str, np.ndarray]:
    width = sum(counts)
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        raise InputError("corrupt PCD: a data line holds a non-number") from None
    rows = [line for line in text.splitlines() if line.strip()]
    if len(rows) != n:
        raise InputError(
            f"corrupt PCD: POINTS {n} x {width} values expected, {len(rows)} rows found (fix POINTS or the file)"
        )
    lengths = np.fromiter((len(r.split()) for r in rows), dtype=np.int64, count=n)
    bad = np.flatnonzero(lengths != width)
    if len(bad):
        raise InputError(
            f"corrupt PCD: POINTS {n} x {width} values expected; row {int(bad[0])} holds "
            f"{int(lengths[bad[0]])} (every row must hold every field)"
        )
    try:
        values = np.array(" ".join(rows).split(), dtype=np.float64).reshape(n, width)
    except ValueError:
        raise InputError("corrupt PCD: a data line holds a non-number") from None
    out, at = {}, 0
    for f, c in zip(fields, counts):
        if c == 1:
            out[f] = values[:, at]
        at += c
    return out


def lzf_decompress(src: bytes, size: int) -> bytes:
    """LZF (liblzf, as PCL's binary_compressed uses) into exactly ``size`` bytes.

    Raises:
        InputError: the stream is corrupt (a reference before the start, too much or too
            little output).
    """
    out = bytearray()
    i, end = 0, len(src)
    while i < end:
        ctrl = src[i]
        i += 1
        if ctrl < 32:  # a literal run of ctrl + 1 bytes
            run = ctrl + 1
            if i + run > end or len(out) + run > size:
                raise InputError("corrupt PCD: the compressed block is damaged (literal overruns)")
            out += src[i : i + run]
            i += run
            continue
        length = ctrl >> 5
        if length == 7:
            if i >= end:
                raise InputError("corrupt PCD: the compressed block is damaged (cut short)")
            length += src[i]
            i += 1
        if i >= end:
            raise InputError("corrupt PCD: the compressed block is damaged (cut short)")
        ref = len(out) - ((ctrl & 0x1F) << 8) - src[i] - 1
        i += 1
        length += 2
        if ref < 0 or len(out) + length > size:
            raise InputError("corrupt PCD: the compressed block is damaged (bad back-reference)")
        if ref + length <= len(out):
            out += out[ref : ref + length]
        else:  # overlapping copy repeats the last bytes
            for k in range(length):
                out.append(out[ref + k])
    if len(out) != size:
        raise InputError(f"corrupt PCD: the compressed block unpacks to {len(out)} bytes, not {size}")
    return bytes(out)
