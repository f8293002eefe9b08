"""Sizes no input file may claim: they bound the memory and time of reading any file."""

from __future__ import annotations

from pathlib import Path

from quickgrasp.errors import InputError

__all__ = ["MAX_FILE_BYTES", "MAX_FILE_POINTS", "MAX_MESH_FACES", "check_count", "read_bounded"]

#: Largest cloud or mesh file read (the planner keeps 2,000 points of any cloud).
MAX_FILE_BYTES = 1 << 30
#: Most points a file may hold: 2e7 float64 positions are 480 MB.
MAX_FILE_POINTS = 20_000_000
#: Most triangles a mesh file may hold.
MAX_MESH_FACES = 10_000_000


def check_count(count: int, what: str, limit: int = MAX_FILE_POINTS) -> int:
    """``count`` if it is in 0..limit, else an InputError naming ``what`` and the fix."""
    if count < 0:
        raise InputError(f"the header declares a negative number of {what} ({count})")
    if count > limit:
        raise InputError(
            f"the header declares {count} {what}, more than the {limit} a file may hold; "
            "downsample it first (the planner keeps 2000 points)"
        )
    return count


def read_bounded(path: Path, fix: str) -> bytes:
    """The bytes of ``path``; an InputError when it is empty or larger than :data:`MAX_FILE_BYTES`
    (the message ends with ``fix``). OSError passes through for the caller to name the file."""
    size = path.stat().st_size
    if size == 0:
        raise InputError("the file is empty (0 bytes)")
    if size > MAX_FILE_BYTES:
        raise InputError(f"the file is {size} bytes, more than the {MAX_FILE_BYTES} read; {fix}")
    return path.read_bytes()
