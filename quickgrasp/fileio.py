"""Durable output files: atomic writes and output-path checks made before any work.

Every file QuickGrasp (and its testbed, ``sim``) writes goes through here. A write
goes to a temporary file in the target's own folder, which is then renamed over the
target (``os.replace``, atomic on POSIX and Windows): a reader sees the old file or
the complete new one, never an empty or half-written file, and two writers of one
path leave one of the two complete files. Standard library only, cheap to import.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

from quickgrasp.errors import InputError, OutputError

__all__ = [
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_open",
    "atomic_path",
    "check_output_path",
    "check_input_path",
]

#: Length of the target's name kept in a temporary file's name (``NAME_MAX`` is 255).
_TEMP_NAME_KEEP = 64


def _default_mode() -> int:
    """Permission bits a new file gets from ``open()`` (0o666 minus the umask)."""
    try:  # Linux: read the umask without changing it (os.umask would race other threads)
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:  # Windows cannot open folders; the rename is durable there anyway
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, fsync: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed over ``path``.

    For writers that take a file name (``matplotlib.savefig``, ``imageio``): the
    temporary name ends with the target's suffix, so format detection still works.
    Parent folders are created. On any exception the temporary file is removed and
    ``path`` is left as it was. A symlink at ``path`` is followed: the file it names
    is replaced.

    Args:
        path: the file to write.
        fsync: flush the file and its folder to disk before returning (for readers in
            other processes that must find the data after a crash, e.g. a batch store).
    """
    target = Path(os.path.realpath(os.fspath(path)))
    folder = target.parent
    folder.mkdir(parents=True, exist_ok=True)
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        mode = _default_mode()
    fd, temp_name = tempfile.mkstemp(
        prefix=f".{target.name[:_TEMP_NAME_KEEP]}.", suffix=f".tmp{target.suffix[:16]}", dir=folder
    )
    os.close(fd)
    temp = Path(temp_name)
    try:
        yield temp
        os.chmod(temp, mode)  # mkstemp makes 0o600; give the file the mode open() would
        if fsync:
            with open(temp, "rb+") as handle:
                os.fsync(handle.fileno())
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise
    if fsync:
        _fsync_dir(folder)


@contextlib.contextmanager
def atomic_open(
    path: str | os.PathLike[str], mode: str = "wb", *, fsync: bool = False, encoding: str | None = None
) -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; on success it replaces ``path``.

    Args:
        path: the file to write.
        mode: ``"wb"`` or ``"w"`` (text; ``encoding`` defaults to UTF-8).
        fsync: as in :func:`atomic_path`.

    Example::

        with atomic_open("plan.json", "w") as f:
            json.dump(plan, f)
    """
    if mode not in ("w", "wb", "wt"):
        raise ValueError(f"atomic_open writes a whole new file: mode must be 'w' or 'wb', got {mode!r}")
    if "b" not in mode and encoding is None:
        encoding = "utf-8"
    with atomic_path(path, fsync=False) as temp, open(temp, mode, encoding=encoding) as handle:
        yield handle
        if fsync:
            handle.flush()
            os.fsync(handle.fileno())
    if fsync:
        _fsync_dir(Path(os.path.realpath(os.fspath(path))).parent)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, *, fsync: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, then
    ``os.replace``); parent folders are created. Returns ``Path(path)``."""
    with atomic_open(path, "wb", fsync=fsync) as handle:
        handle.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8", fsync: bool = False) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode(encoding), fsync=fsync)


def _describe_stat_error(path: Path, exc: OSError) -> str:
    if exc.errno == errno.ELOOP:
        return f"{path} is a symlink loop (it points back at itself); remove it or point it at a real file"
    if exc.errno == errno.ENAMETOOLONG:
        return f"{path}: the name is too long for the file system"
    if exc.errno == errno.EACCES:
        return f"{path}: permission denied (a folder on the way cannot be searched)"
    if exc.errno == errno.ENOTDIR:
        blocker = next((p for p in reversed(path.parents) if p != Path(".") and os.path.isfile(p)), None)
        where = f"{blocker} is a file" if blocker is not None else "a part of the path is a file"
        return f"{path}: {where}, so no folder can be under it; choose a path whose folders are folders"
    return f"{path}: {exc.strerror or exc}"


def check_input_path(path: str | os.PathLike[str], *, what: str = "file") -> Path:
    """Check that ``path`` names a readable regular file; the message says what is wrong.

    Distinguishes a missing file from a dangling symlink, a symlink loop, a folder,
    a part of the path that is a file, and a file without read permission.

    Raises:
        InputError: naming the problem.
    """
    p = _as_path(path, what, InputError)
    try:
        st = os.stat(p)
    except OSError as exc:
        if exc.errno == errno.ENOENT:
            if os.path.islink(p):
                raise InputError(f"{what} {p} is a symlink to {os.readlink(p)}, which does not exist") from None
            raise InputError(f"{what} {p} does not exist") from None
        raise InputError(f"{what} {_describe_stat_error(p, exc)}") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{what} {p} is not a file but a folder; give a file")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{what} {p} is not a regular file (a device, pipe or socket); give a file")
    if not os.access(p, os.R_OK):
        raise InputError(f"{what} {p}: no read permission")
    return p


def _as_path(path: str | os.PathLike[str], what: str, error: type[Exception]) -> Path:
    try:
        text = os.fspath(path)
    except TypeError:
        raise error(f"{what} must be a path, got {type(path).__name__}") from None
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if not text:
        raise error(f"{what}: an empty path; give a file name")
    if "\x00" in text:
        raise error(f"{what} {text!r}: a path cannot hold a NUL character")
    return Path(text)


def check_output_path(
    path: str | os.PathLike[str],
    *,
    inputs: Iterable[str | os.PathLike[str]] = (),
    folder: bool = False,
    what: str = "output",
) -> Path:
    """Check, before any work, that ``path`` can be written; never let it be an input.

    Refused, with a message naming the problem and the fix: a folder where a file is
    wanted (or a file where a folder is wanted, with ``folder=True``), a path under a
    file ("folder under a file"), a missing write permission on the file or on the
    first existing folder above it, a read-only file, a symlink loop, a name too long,
    and a path that is (after resolving symlinks and hard links) one of ``inputs``; the
    first existing folder above it must take a new file (or folder) too. Nothing is left
    behind.

    Args:
        path: the file (or, with ``folder=True``, the folder) to write.
        inputs: files the same command reads; the output must differ from each.
        folder: ``path`` is an output folder (created later if missing).
        what: how the message names the path (e.g. ``"--out"``).

    Returns:
        ``Path(path)``.

    Raises:
        OutputError: the path cannot be used.
    """
    p = _as_path(path, what, OutputError)
    if os.path.islink(p) and not os.path.exists(p):
        try:
            os.stat(p)
        except FileNotFoundError:  # dangling symlink: the write creates the file it names
            p = Path(os.path.realpath(p))
        except OSError:
            pass
    try:
        st: os.stat_result | None = os.stat(p)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputError(f"{what} {_describe_stat_error(p, exc)}") from None
    return _check_existing(p, st, inputs=inputs, folder=folder, what=what)


def _check_existing(p: Path, st: os.stat_result | None, *, inputs, folder: bool, what: str) -> Path:
    name_max = 255
    if st is not None:
        if folder:
            if not stat.S_ISDIR(st.st_mode):
                raise OutputError(f"{what} {p} is a file, but a folder is wanted; give a folder name")
            if not os.access(p, os.W_OK | os.X_OK):
                raise OutputError(f"{what} {p}: no write permission in this folder")
            _probe(p, p, what, make_folder=False)
            return p
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{what} {p} is a folder; give a file name (e.g. {p / 'plan.json'})")
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"{what} {p} is not a regular file (a device, pipe or socket); give a file name")
        if not os.access(p, os.W_OK):
            raise OutputError(f"{what} {p} is read-only; choose another name or make it writable")
        for source in inputs:
            try:
                same = os.path.samefile(p, source)
            except (OSError, ValueError, TypeError):
                same = False
            if same:
                raise OutputError(
                    f"{what} {p} is the input file {source}; choose another output name (an input is never overwritten)"
                )
    if len(p.name.encode(errors="surrogateescape")) > name_max:
        raise OutputError(f"{what} {p}: the name is longer than {name_max} bytes")
    # The first existing folder above the file must be a writable folder (the rest is created).
    parent = p.parent if not folder or st is None else p
    missing: list[Path] = []
    while True:
        try:
            pst = os.stat(parent)
        except FileNotFoundError:
            missing.append(parent)
            if parent == parent.parent:
                break
            parent = parent.parent
            continue
        except OSError as exc:
            raise OutputError(f"{what} {p}: {_describe_stat_error(parent, exc)}") from None
        if not stat.S_ISDIR(pst.st_mode):
            raise OutputError(
                f"{what} {p}: {parent} is a file, so no folder can be made under it; "
                "choose an output path whose folders are folders"
            )
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"{what} {p}: no write permission in the folder {parent}")
        break
    _probe(parent, p, what, make_folder=bool(missing))
    return p


def _probe(folder: Path, p: Path, what: str, *, make_folder: bool) -> None:
    """Make and remove a file (or, where folders are still to be made, a folder) in ``folder``:
    ``os.access`` reads the permission bits, which root bypasses, so a folder nothing can be
    written in (a virtual file system such as /proc) would otherwise be found after the work."""
    try:
        if make_folder:
            os.rmdir(tempfile.mkdtemp(prefix=".quickgrasp-probe-", dir=folder))
        else:
            fd, name = tempfile.mkstemp(prefix=".quickgrasp-probe-", dir=folder)
            os.close(fd)
            os.unlink(name)
    except OSError as exc:
        raise OutputError(
            f"{what} {p}: nothing can be written in {folder} ({exc.strerror or exc}); choose another folder"
        ) from None
