"""Graspable objects: procedural or YCB meshes with convex collision pieces, mass, inertia and texture."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from sim.errors import AssetError, ConfigError, check_generator
from sim.world.hulls import CoacdParams, coacd_hulls, load_shipped_hulls
from sim.world.shapes import PROCEDURAL_KINDS, procedural_shape
from sim.world.ycb import ycb_dir, ycb_entry

__all__ = ["OBJECT_KINDS", "ObjectSpec", "SimObject", "make_object", "ycb_dir"]

log = logging.getLogger(__name__)

OBJECT_KINDS: tuple[str, ...] = PROCEDURAL_KINDS + ("ycb",)


@dataclass(frozen=True)
class ObjectSpec:
    """What object to build.

    kind: "box" | "bottle" | "ellipsoid" | "cylinder" | "mug" | "ycb".
    size: metres; box (x, y, z) full edges; cylinder (radius, height); ellipsoid (a, b, c) semi-axes;
        bottle (radius, height, [neck_radius, neck_height, shoulder_height]); mug (radius, height, [wall]).
        Empty for "ycb".
    ycb_id: e.g. "006_mustard_bottle" when kind == "ycb".
    mass: kg; None -> the YCB table mass, else density * volume.
    density: kg/m^3 used when the mass is not given nor known (default 400: a light, hollow-ish object).
    friction: sliding friction coefficient of the object's collision geoms against anything (pads, table).
    coacd: CoACD settings, used when the object needs a decomposition and none ships beside the mesh.
    """

    kind: str
    size: tuple[float, ...] = ()
    ycb_id: str | None = None
    mass: float | None = None
    density: float = 400.0
    friction: float = 1.0
    coacd: CoacdParams = field(default_factory=CoacdParams)

    def __post_init__(self) -> None:
        if self.kind not in OBJECT_KINDS:
            raise ConfigError(f"ObjectSpec.kind {self.kind!r} is unknown; use one of {', '.join(OBJECT_KINDS)}.")
        object.__setattr__(self, "size", tuple(float(v) for v in self.size))
        if self.kind == "ycb":
            if not self.ycb_id:
                raise ConfigError('ObjectSpec(kind="ycb") needs ycb_id, e.g. "006_mustard_bottle".')
            if self.size:
                raise ConfigError("ObjectSpec.size must be empty for a YCB object (its mesh is metric already).")
        elif self.ycb_id is not None:
            raise ConfigError(f"ObjectSpec.ycb_id is only for kind='ycb', not {self.kind!r}.")
        if self.mass is not None and not (math.isfinite(self.mass) and self.mass > 0):
            raise ConfigError(f"ObjectSpec.mass must be a positive number of kg or None, got {self.mass}.")
        if not (math.isfinite(self.density) and self.density > 0):
            raise ConfigError(f"ObjectSpec.density must be positive [kg/m^3], got {self.density}.")
        if not (math.isfinite(self.friction) and 0 < self.friction <= 5):
            raise ConfigError(f"ObjectSpec.friction must be in (0, 5], got {self.friction}.")

    @property
    def name(self) -> str:
        """A readable identifier, e.g. ``box_0.05x0.07x0.1`` or ``006_mustard_bottle``."""
        if self.kind == "ycb":
            return str(self.ycb_id)
        return f"{self.kind}_" + "x".join(f"{v:g}" for v in self.size)


@dataclass(frozen=True, eq=False)
class SimObject:
    """A ready-to-place object, everything in its object frame [m] (it rests on z = 0 in its natural pose).

    visual: the rendered mesh; uv: (V, 2) texture coordinates (OBJ convention, v up) or None.
    hulls: convex collision pieces. mass [kg]; com (3,) [m]; inertia (3, 3) about the COM [kg m^2].
    texture: PNG for the visual mesh, or None.
    """

    name: str
    visual: trimesh.Trimesh
    hulls: tuple[trimesh.Trimesh, ...]
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    texture: Path | None
    uv: np.ndarray | None = None
    spec: ObjectSpec | None = None

    def __post_init__(self) -> None:
        if not self.hulls:
            raise AssetError(f"Object {self.name} has no collision pieces.")
        com = np.asarray(self.com, dtype=np.float64).reshape(3)
        inertia = np.asarray(self.inertia, dtype=np.float64).reshape(3, 3)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)
        if not self.mass > 0:
            raise AssetError(f"Object {self.name} has non-positive mass {self.mass}.")
        if np.linalg.eigvalsh(inertia).min() <= 0:
            raise AssetError(f"Object {self.name} has an inertia tensor that is not positive definite.")

    @property
    def extents(self) -> np.ndarray:
        """(3,) axis-aligned size of the visual mesh in the object frame [m]."""
        return np.asarray(self.visual.extents, dtype=np.float64)

    def sample_surface(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) points and (n, 3) outward unit normals, area-uniform on the visual surface, object frame [m]."""
        if n < 0:
            raise AssetError(f"sample_surface needs n >= 0, got {n}.")
        check_generator(rng, "sample_surface")
        from quickgrasp.mesh import TriangleMesh, sample_surface  # the one area-weighted sampler

        mesh = TriangleMesh(
            np.asarray(self.visual.vertices, dtype=np.float64), np.asarray(self.visual.faces, dtype=np.int64)
        )
        points, normals, _ = sample_surface(mesh, n, rng)
        return points, normals


def _mass_properties(solid: trimesh.Trimesh) -> tuple[float, np.ndarray, np.ndarray]:
    """(volume [m^3], com (3,), inertia (3, 3) about the COM per unit density) of a closed mesh."""
    props = solid.mass_properties  # unit density
    volume = float(props["volume"])
    return volume, np.asarray(props["center_mass"], dtype=np.float64), np.asarray(props["inertia"], dtype=np.float64)


def _hull_union(hulls: tuple[trimesh.Trimesh, ...]) -> trimesh.Trimesh:
    """The union of the collision pieces (a closed solid even when the scanned mesh has holes)."""
    if len(hulls) == 1:
        return hulls[0]
    return trimesh.boolean.union(list(hulls), engine="manifold")


def _inertial(
    visual: trimesh.Trimesh, hulls: tuple[trimesh.Trimesh, ...], *, closed: bool
) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume, COM and unit-density inertia from the visual mesh when it is closed, else the hulls' union."""
    solid = visual if closed else _hull_union(hulls)
    volume, com, inertia = _mass_properties(solid)
    if not volume > 0:
        raise AssetError("The object's mesh encloses no volume (is it a flat or open surface?).")
    return volume, com, inertia


def _is_closed(mesh: trimesh.Trimesh) -> bool:
    merged = mesh.copy()
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    return bool(merged.is_watertight and merged.is_winding_consistent)


def _procedural(spec: ObjectSpec, cache_dir: Path | None) -> SimObject:
    shape = procedural_shape(spec.kind, spec.size)
    hulls = shape.hulls if shape.hulls else coacd_hulls(shape.mesh, spec.coacd, cache=cache_dir)
    volume, com, unit_inertia = _inertial(shape.mesh, hulls, closed=True)
    mass = spec.mass if spec.mass is not None else spec.density * volume
    return SimObject(spec.name, shape.mesh, hulls, mass, com, unit_inertia * (mass / volume), None, None, spec)


def _ycb(spec: ObjectSpec, root: Path | None, cache_dir: Path | None) -> SimObject:
    entry = ycb_entry(str(spec.ycb_id), root)
    mesh, uv = entry.load_visual()
    closed = _is_closed(mesh)
    hulls = load_shipped_hulls(entry.visual.parent)
    if hulls and not _hulls_cover(mesh, hulls):
        log.warning(
            "The collision_*.stl pieces beside %s do not cover its visual mesh (missing pieces?); "
            "decomposing it with CoACD instead.",
            entry.visual,
        )
        hulls = ()
    if not hulls:
        log.info("No collision_*.stl beside %s; decomposing it with CoACD.", entry.visual)
        hulls = coacd_hulls(mesh, spec.coacd, cache=cache_dir)
    volume, com, unit_inertia = _inertial(mesh, hulls, closed=closed)
    if spec.mass is not None:
        mass = spec.mass
    elif entry.mass is not None:
        mass = entry.mass
    else:
        mass = spec.density * volume
    return SimObject(spec.name, mesh, hulls, mass, com, unit_inertia * (mass / volume), entry.texture, uv, spec)


def _hulls_cover(visual: trimesh.Trimesh, hulls: tuple[trimesh.Trimesh, ...], tol: float = 0.005) -> bool:
    """True when the pieces' bounding box matches the visual mesh's within ``tol`` [m] on every side.

    A folder whose listing lost pieces (objects.json names more files than are present) keeps only part of
    the object solid; a gap larger than ``tol`` on any side means the object would fall through itself.
    """
    lo = np.min([h.bounds[0] for h in hulls], axis=0)
    hi = np.max([h.bounds[1] for h in hulls], axis=0)
    return bool(np.all(np.abs(lo - visual.bounds[0]) <= tol) and np.all(np.abs(hi - visual.bounds[1]) <= tol))


def make_object(spec: ObjectSpec, *, ycb_dir: Path | None = None, cache_dir: Path | None = None) -> SimObject:
    """Build the object ``spec`` describes (mesh, collision pieces, mass properties, texture).

    ycb_dir: YCB folder (default ``sim.world.ycb.ycb_dir()``); cache_dir: CoACD cache (default ``QUICKGRASP_CACHE``).
    Raises AssetError for a missing or broken mesh.
    """
    if spec.kind == "ycb":
        return _ycb(spec, ycb_dir, cache_dir)
    return _procedural(spec, cache_dir)
