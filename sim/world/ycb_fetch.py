"""Download official YCB google_16k archives: resumable (HTTP Range), verified, unpacked into <id>/textured.obj."""

from __future__ import annotations

import hashlib
import http.client
import json
import logging
import os
import shutil
import tarfile
import tempfile
import time
import urllib.error
import urllib.request
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from quickgrasp.ycb import METADATA_FILE, PAPER_OBJECTS
from sim.errors import DownloadError

__all__ = [
    "DEFAULT_BASE_URL",
    "LOADER_FILES",
    "FETCH_OBJECTS",
    "MASSES_KG",
    "FetchResult",
    "archive_url",
    "fetch_object",
    "fetch_objects",
]

log = logging.getLogger(__name__)

# Official YCB bucket (pattern used by the YCB download script and sea-bass/ycb-tools; see ../shared/ycb/README.md).
DEFAULT_BASE_URL = "https://ycb-benchmarks.s3.amazonaws.com/data/"
MESH_TYPES = ("google_16k", "google_64k", "google_512k")
# The files the loader reads from <out>/<id>/; the archive holds them under <id>/<mesh_type>/.
LOADER_FILES = ("textured.obj", "textured.mtl", "texture_map.png")
MARKER = ".fetched.json"
_CHUNK = 1 << 16

# The paper's objects (quickgrasp.ycb.PAPER_OBJECTS) that have a google_16k model: the chips can has none.
FETCH_OBJECTS: tuple[str, ...] = tuple(sorted(o for o in PAPER_OBJECTS if o != "001_chips_can"))
# Their masses [kg] from the YCB object list as transcribed in ../shared/ycb/objects.json
# (elpis-lab/YCB_Dataset scripts/ycb_mass.json).
MASSES_KG: dict[str, float] = {
    "002_master_chef_can": 0.414,
    "003_cracker_box": 0.411,
    "005_tomato_soup_can": 0.349,
    "006_mustard_bottle": 0.603,
    "009_gelatin_box": 0.097,
    "010_potted_meat_can": 0.37,
    "011_banana": 0.066,
    "012_strawberry": 0.018,
    "016_pear": 0.049,
    "035_power_drill": 0.895,
    "037_scissors": 0.082,
    "048_hammer": 0.665,
    "050_medium_clamp": 0.059,
    "056_tennis_ball": 0.058,
    "061_foam_brick": 0.028,
}

Progress = Callable[[str, int, int | None], Callable[[int], None]]
"""progress(label, already_have, total_or_None) -> update(n_new_bytes); a tqdm bar in the CLI."""


class ConnectionDropped(DownloadError):
    """The transfer stopped part-way; the partial file is kept and a new attempt resumes it."""

    def __init__(self, message: str, transferred: int = 0) -> None:
        super().__init__(message)
        self.transferred = transferred  # bytes written to the partial file by the failed attempt


@dataclass(frozen=True)
class FetchResult:
    """What happened to one object: status "downloaded" | "present" | "failed"; bytes transferred this run."""

    object_id: str
    folder: Path
    status: str
    bytes_downloaded: int
    error: str = ""


def archive_url(base_url: str, object_id: str, mesh_type: str = "google_16k") -> str:
    """``<base>google/<object_id>_<mesh_type>.tgz``."""
    if mesh_type not in MESH_TYPES:
        raise DownloadError(f"Unknown mesh type {mesh_type!r}; use one of {', '.join(MESH_TYPES)}.")
    base = base_url if base_url.endswith("/") else base_url + "/"
    return f"{base}google/{object_id}_{mesh_type}.tgz"


def _is_present(folder: Path) -> bool:
    return all((folder / name).is_file() and (folder / name).stat().st_size > 0 for name in LOADER_FILES)


def _total_from_headers(status: int, headers, have: int) -> int | None:
    if status == 206:
        content_range = headers.get("Content-Range", "")  # "bytes start-end/total"
        total = content_range.rsplit("/", 1)[-1]
        return int(total) if total.isdigit() else None
    length = headers.get("Content-Length")
    return int(length) if length and length.isdigit() else None


def _download(url: str, part: Path, *, timeout: float, progress: Progress | None, label: str) -> tuple[int, int | None]:
    """Fetch ``url`` into ``part``, continuing an existing partial file with a Range request.

    Returns (bytes transferred now, expected total size or None). A server that ignores Range (200) restarts
    the file cleanly; a dropped connection leaves the partial file for the next attempt.
    """
    have = part.stat().st_size if part.exists() else 0
    request = urllib.request.Request(url, headers={"User-Agent": "quickgrasp-fetch-ycb/1"})
    if have:
        request.add_header("Range", f"bytes={have}-")
    try:
        response = urllib.request.urlopen(request, timeout=timeout)
    except urllib.error.HTTPError as exc:
        if exc.code == 416 and have:  # our partial file is already the whole thing (or larger): re-check via size
            log.info("%s: server says the range is satisfied; verifying the %d bytes we have", label, have)
            return 0, None
        if exc.code == 404:
            raise DownloadError(
                f"{url} does not exist (HTTP 404). Not every YCB object has a google_16k model "
                "(e.g. 001_chips_can); check the object id."
            ) from exc
        raise DownloadError(f"Downloading {url} failed: HTTP {exc.code} {exc.reason}.") from exc
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise DownloadError(f"Cannot reach {url}: {reason}. Check the network or --base-url.") from exc
    with response:
        status = response.status
        if status == 206 and not response.headers.get("Content-Range", "").startswith(f"bytes {have}-"):
            status, have = 200, 0  # a range we did not ask for: restart rather than splice
        if status == 200 and have:
            log.info("%s: server ignored the Range request; restarting the download", label)
            have = 0
        total = _total_from_headers(status, response.headers, have)
        update = progress(label, have, total) if progress else None
        got = 0
        mode = "ab" if status == 206 else "wb"
        try:
            with open(part, mode) as fh:
                while chunk := response.read(_CHUNK):
                    fh.write(chunk)
                    got += len(chunk)
                    if update:
                        update(len(chunk))
        except (OSError, http.client.HTTPException) as exc:
            raise ConnectionDropped(
                f"The connection dropped after {have + got} bytes of {url} ({exc}). The partial file "
                f"{part} is kept: run again to resume.",
                got,
            ) from exc
        if total is not None and have + got < total:
            # http.client returns short reads silently when the peer closes early: count the bytes ourselves.
            raise ConnectionDropped(
                f"The connection dropped after {have + got} of {total} bytes of {url}. The partial file "
                f"{part} is kept: run again to resume.",
                got,
            )
    return got, total


def _verify_and_unpack(archive: Path, object_id: str, mesh_type: str, dest: Path, expected: int | None) -> None:
    """Check size, gzip/tar integrity and contents, then place LOADER_FILES in ``dest`` atomically."""
    size = archive.stat().st_size
    if expected is not None and size != expected:
        raise DownloadError(f"{archive.name}: got {size} bytes, the server announced {expected}. Run again to resume.")
    prefix = f"{object_id}/{mesh_type}/"
    staging = Path(tempfile.mkdtemp(prefix=f".{object_id}.", dir=dest.parent))
    try:
        try:
            with tarfile.open(archive, "r:gz") as tar:
                members = tar.getmembers()  # reads the whole stream: truncation and bad CRC surface here
                names = {m.name.removeprefix("./") for m in members}
                missing = [f for f in LOADER_FILES if prefix + f not in names]
                if missing:
                    raise DownloadError(
                        f"{archive.name} lacks {', '.join(prefix + f for f in missing)}; it is not a YCB "
                        f"{mesh_type} archive of {object_id}."
                    )
                for name in LOADER_FILES:
                    member = tar.getmember(next(m.name for m in members if m.name.removeprefix("./") == prefix + name))
                    if not member.isfile():
                        raise DownloadError(f"{archive.name}: {member.name} is not a regular file.")
                    source = tar.extractfile(member)
                    assert source is not None
                    with source, open(staging / name, "wb") as out:
                        shutil.copyfileobj(source, out)
        except (tarfile.TarError, EOFError, zlib.error, OSError) as exc:
            raise DownloadError(
                f"{archive.name} is not a valid .tgz archive ({type(exc).__name__}: {exc}). It was deleted; "
                "run again to download it afresh."
            ) from exc
        mtl = staging / "textured.mtl"
        # Known YCB quirk: `map_Kd texture_map.png ` with a trailing space breaks some OBJ loaders.
        mtl.write_text("\n".join(line.rstrip() for line in mtl.read_text().splitlines()) + "\n")
        digest = hashlib.sha256()
        with open(archive, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
        sha = digest.hexdigest()
        (staging / MARKER).write_text(
            json.dumps({"archive": archive.name, "bytes": size, "sha256": sha, "mesh_type": mesh_type}, indent=1)
        )
        if dest.exists():
            shutil.rmtree(dest)
        os.replace(staging, dest)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def _record_mass(out_dir: Path, object_id: str) -> None:
    """Add the YCB table mass to <out>/objects.json (read by the loader) when we know it and it is absent."""
    mass = MASSES_KG.get(object_id)
    if mass is None:
        return
    path = out_dir / METADATA_FILE
    table = json.loads(path.read_text()) if path.is_file() else {}
    if "mass_kg" in table.get(object_id, {}):
        return
    table.setdefault(object_id, {})["mass_kg"] = mass
    table[object_id].setdefault("mass_source", "YCB object list (as in quickgrasp sim.world.ycb_fetch.MASSES_KG)")
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(table, indent=1, sort_keys=True))
    os.replace(tmp, path)


def fetch_object(
    object_id: str,
    out_dir: Path,
    *,
    base_url: str = DEFAULT_BASE_URL,
    mesh_type: str = "google_16k",
    retries: int = 2,
    timeout: float = 60.0,
    progress: Progress | None = None,
) -> FetchResult:
    """Make ``<out_dir>/<object_id>/{textured.obj, textured.mtl, texture_map.png}`` exist.

    Does nothing (no request at all) when the files are already there. Otherwise downloads
    ``archive_url(base_url, object_id, mesh_type)`` into ``<out_dir>/.downloads/`` — continuing a partial file
    with HTTP Range, retrying ``retries`` times after a dropped connection — then verifies and unpacks it.
    Raises DownloadError with the reason and the fix.
    """
    if not object_id or "/" in object_id or object_id.startswith("."):
        raise DownloadError(f"Invalid YCB object id {object_id!r} (expected e.g. 006_mustard_bottle).")
    out_dir = Path(out_dir)
    dest = out_dir / object_id
    if _is_present(dest):
        log.info("%s already present in %s", object_id, dest)
        _record_mass(out_dir, object_id)
        return FetchResult(object_id, dest, "present", 0)
    url = archive_url(base_url, object_id, mesh_type)
    downloads = out_dir / ".downloads"
    downloads.mkdir(parents=True, exist_ok=True)
    part = downloads / f"{object_id}_{mesh_type}.tgz.part"
    transferred = 0
    expected: int | None = None
    for attempt in range(retries + 1):
        try:
            got, total = _download(url, part, timeout=timeout, progress=progress, label=object_id)
            transferred += got
            expected = total if total is not None else expected
            break
        except ConnectionDropped as exc:
            transferred += exc.transferred
            if attempt == retries:
                raise
            log.warning("%s (attempt %d of %d); resuming", exc, attempt + 1, retries + 1)
            time.sleep(min(2.0**attempt, 10.0) * 0.1)
    try:
        _verify_and_unpack(part, object_id, mesh_type, dest, expected)
    except DownloadError:
        if not (expected is not None and part.stat().st_size < expected):
            part.unlink(missing_ok=True)  # corrupt or wrong: start clean next time; a short file is resumable
        raise
    part.unlink()
    _record_mass(out_dir, object_id)
    return FetchResult(object_id, dest, "downloaded", transferred)


def fetch_objects(object_ids: Sequence[str], out_dir: Path, **kwargs) -> list[FetchResult]:
    """``fetch_object`` for each id (sorted, deduplicated). An object that fails does not stop the others:
    its result has status "failed" and the error message; keyword arguments go to ``fetch_object``."""
    results = []
    for object_id in sorted(set(object_ids)):
        try:
            results.append(fetch_object(object_id, out_dir, **kwargs))
        except DownloadError as exc:
            log.error("%s: %s", object_id, exc)
            results.append(FetchResult(object_id, Path(out_dir) / object_id, "failed", 0, str(exc)))
    return results
