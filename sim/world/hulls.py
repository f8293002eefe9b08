"""Convex collision pieces: shipped collision_*.stl beside a mesh, else CoACD (fixed seed, hash-keyed cache)."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from sim.errors import AssetError

__all__ = [
    "CACHE_ENV",
    "CoacdParams",
    "cache_dir",
    "cache_key",
    "coacd_hulls",
    "load_shipped_hulls",
]

log = logging.getLogger(__name__)

CACHE_ENV = "QUICKGRASP_CACHE"
# Bump when the cache file layout or the way a mesh is handed to CoACD changes.
_CACHE_FORMAT = 1


@dataclass(frozen=True)
class CoacdParams:
    """CoACD settings (coacd.run_coacd keywords). Defaults = those used for ../shared/ycb's hulls.

    threshold: concavity stop criterion (smaller = more, tighter pieces), in (0, 1].
    max_convex_hull: cap on the number of pieces (-1 = no cap).
    max_ch_vertex: vertex cap per piece after decimation (MuJoCo handles <= 64 cheaply).
    seed: CoACD's MCTS seed; fixed so the pieces are byte-stable.
    """

    threshold: float = 0.04
    max_convex_hull: int = 16
    preprocess_mode: str = "auto"
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_nodes: int = 20
    mcts_iterations: int = 150
    mcts_max_depth: int = 3
    decimate: bool = True
    max_ch_vertex: int = 64
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold <= 1.0:
            raise AssetError(f"CoacdParams.threshold must be in (0, 1], got {self.threshold}.")
        if self.max_convex_hull == 0 or self.max_convex_hull < -1:
            raise AssetError(f"CoacdParams.max_convex_hull must be -1 (no cap) or >= 1, got {self.max_convex_hull}.")
        if self.preprocess_mode not in ("auto", "on", "off"):
            raise AssetError(
                f"CoacdParams.preprocess_mode must be 'auto', 'on' or 'off', got {self.preprocess_mode!r}."
            )
        for name in ("preprocess_resolution", "resolution", "mcts_nodes", "mcts_iterations", "mcts_max_depth"):
            if getattr(self, name) < 1:
                raise AssetError(f"CoacdParams.{name} must be >= 1, got {getattr(self, name)}.")
        if self.max_ch_vertex < 4:
            raise AssetError(f"CoacdParams.max_ch_vertex must be >= 4, got {self.max_ch_vertex}.")


def cache_dir() -> Path:
    """Hull cache folder: env ``QUICKGRASP_CACHE``, else ``<platformdirs user cache>/quickgrasp``."""
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("quickgrasp"))


def _mesh_arrays(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    return vertices, faces


def cache_key(mesh: trimesh.Trimesh, params: CoacdParams) -> str:
    """SHA-256 hex of (vertex and face bytes, CoACD parameters, coacd version, cache format)."""
    import coacd

    vertices, faces = _mesh_arrays(mesh)
    h = hashlib.sha256()
    h.update(vertices.tobytes())
    h.update(faces.tobytes())
    meta = {
        "params": dataclasses.asdict(params),
        "coacd": getattr(coacd, "__version__", None) or _coacd_version(),
        "format": _CACHE_FORMAT,
        "shape": [list(vertices.shape), list(faces.shape)],
    }
    h.update(json.dumps(meta, sort_keys=True).encode())
    return h.hexdigest()


def _coacd_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("coacd")
    except PackageNotFoundError:  # pragma: no cover
        return "unknown"


def _save(path: Path, hulls: list[tuple[np.ndarray, np.ndarray]]) -> None:
    arrays: dict[str, np.ndarray] = {}
    for i, (v, f) in enumerate(hulls):
        arrays[f"v{i:03d}"] = np.asarray(v, dtype=np.float64)
        arrays[f"f{i:03d}"] = np.asarray(f, dtype=np.int64)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Write then rename, so a crash or a parallel worker never leaves a half-written cache entry.
    fd, tmp = tempfile.mkstemp(prefix=path.stem, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, count=np.array(len(hulls)), **arrays)  # type: ignore[arg-type]  # numpy stubs type **kwds as allow_pickle
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def _exclusive(path: Path) -> Iterator[None]:
    """An inter-process lock on ``path`` (POSIX ``flock``; released when the holder dies).

    Two batch workers that need the same decomposition at once: the first runs CoACD, the second
    waits and then reads its cache entry instead of running CoACD again.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: the atomic rename alone keeps the cache valid
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+b") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _load(path: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    with np.load(path) as data:
        count = int(data["count"])
        return [(data[f"v{i:03d}"], data[f"f{i:03d}"]) for i in range(count)]


def _to_trimesh(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def coacd_hulls(
    mesh: trimesh.Trimesh, params: CoacdParams = CoacdParams(), *, cache: Path | None = None
) -> tuple[trimesh.Trimesh, ...]:
    """Convex pieces of ``mesh`` from CoACD, loaded from the cache when (mesh hash, params) match.

    mesh: (V, 3) vertices [m] and (F, 3) faces, object frame. Returns convex pieces in the same frame.
    The first call runs CoACD (seconds to minutes) and stores ``<cache>/coacd/<key>.npz``; later calls
    with the same mesh bytes and parameters return identical arrays without running CoACD.
    """
    root = cache if cache is not None else cache_dir()
    folder = root / "coacd"
    key = cache_key(mesh, params)
    path = folder / f"{key}.npz"
    cached = _try_load(path)
    if cached is not None:
        return cached
    # Locks live beside the cache folder, so the folder holds nothing but finished entries.
    with _exclusive(root / "coacd.locks" / f"{key}.lock"):
        cached = _try_load(path)  # another process may have finished it while we waited
        if cached is not None:
            return cached
        return _decompose(mesh, params, path)


def _try_load(path: Path) -> tuple[trimesh.Trimesh, ...] | None:
    if not path.is_file():
        return None
    try:
        pieces = _load(path)
    except (OSError, ValueError, KeyError) as exc:
        log.warning("Ignoring unreadable hull cache entry %s (%s); recomputing.", path, exc)
        return None
    log.debug("CoACD cache hit %s", path)
    return tuple(_to_trimesh(v, f) for v, f in pieces)


def _decompose(mesh: trimesh.Trimesh, params: CoacdParams, path: Path) -> tuple[trimesh.Trimesh, ...]:
    """Run CoACD on ``mesh`` and store the pieces at ``path`` (the caller holds the key's lock)."""
    import coacd

    coacd.set_log_level("error")
    vertices, faces = _mesh_arrays(mesh)
    log.info("Running CoACD on %d faces (threshold %.3f); this can take a minute.", len(faces), params.threshold)
    fields = dataclasses.asdict(params)
    seed = fields.pop("seed")
    try:
        parts = coacd.run_coacd(coacd.Mesh(vertices, faces), seed=seed, **fields)
    except Exception as exc:  # CoACD raises bare RuntimeErrors on degenerate input
        raise AssetError(f"CoACD failed on a mesh with {len(faces)} faces: {exc}. Check the mesh is closed.") from exc
    if not parts:
        raise AssetError("CoACD returned no convex pieces; the mesh is probably empty or degenerate.")
    # Sort pieces by centroid so the order does not depend on CoACD's thread scheduling.
    pieces = sorted(
        ((np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts),
        key=lambda vf: tuple(np.round(vf[0].mean(axis=0), 9)) + (len(vf[0]),),
    )
    _save(path, pieces)
    log.info("CoACD made %d pieces; cached at %s", len(pieces), path)
    # Return what a cache hit would return, so first and later calls are identical.
    return tuple(_to_trimesh(v, f) for v, f in _load(path))


def load_shipped_hulls(folder: Path) -> tuple[trimesh.Trimesh, ...]:
    """The ``collision_*.stl`` pieces beside a mesh (sorted by name), or () when there are none.

    Each piece must be a closed convex mesh in the visual mesh's frame [m].
    """
    pieces = []
    for path in sorted(folder.glob("collision_*.stl")):
        try:
            mesh = trimesh.load_mesh(path, process=True)
        except Exception as exc:
            raise AssetError(
                f"Collision piece {path} cannot be read ({exc}); delete it or re-fetch the object."
            ) from exc
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) < 4:
            raise AssetError(
                f"Collision piece {path} is empty or not a triangle mesh; delete it or re-fetch the object."
            )
        pieces.append(mesh)
    return tuple(pieces)
