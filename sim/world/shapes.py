"""Procedural object meshes (box, cylinder, ellipsoid, bottle, mug) in metres, resting on z = 0."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh

from sim.errors import AssetError

__all__ = [
    "PROCEDURAL_KINDS",
    "ProceduralShape",
    "analytic_volume",
    "procedural_shape",
    "size_fields",
]

# Tessellation: 96 segments around an axis keep a cylinder's volume within 0.1 % of pi r^2 h
# (the error is 1 - sin(2 pi / n) n / (2 pi) = 0.07 % for n = 96) and its silhouette within 0.05 mm
# for r = 4 cm, finer than the D455's depth noise.
_SECTIONS = 96
# Icosphere level 4 (2562 vertices): an ellipsoid's volume within 0.3 %.
_ICO_LEVEL = 4

# The size tuple per kind: names (documented for scenario authors) and defaults for optional entries.
_SIZE_FIELDS: dict[str, tuple[tuple[str, ...], int]] = {
    "box": (("x", "y", "z"), 3),
    "cylinder": (("radius", "height"), 2),
    "ellipsoid": (("a", "b", "c"), 3),
    "bottle": (("radius", "height", "neck_radius", "neck_height", "shoulder_height"), 2),
    "mug": (("radius", "height", "wall"), 2),
}
PROCEDURAL_KINDS: tuple[str, ...] = tuple(_SIZE_FIELDS)


@dataclass(frozen=True)
class ProceduralShape:
    """A procedural mesh and, when exactly known, its convex decomposition.

    mesh: watertight, object frame [m], resting on z = 0, symmetric about the z axis where it applies.
    hulls: convex pieces whose union is exactly the solid, or () when the shape needs CoACD (the mug).
    """

    mesh: trimesh.Trimesh
    hulls: tuple[trimesh.Trimesh, ...]


def size_fields(kind: str) -> tuple[str, ...]:
    """Names of the entries of ``ObjectSpec.size`` for a procedural kind (all in metres)."""
    return _SIZE_FIELDS[kind][0]


def full_size(kind: str, size: tuple[float, ...]) -> tuple[float, ...]:
    """``ObjectSpec.size`` of a procedural ``kind`` checked and with its optional entries filled in.

    Raises:
        AssetError: a count of values or a value that makes no such shape (naming the fields).
    """
    if kind not in _SIZE_FIELDS:
        raise AssetError(f"Unknown procedural kind {kind!r}; use one of {', '.join(PROCEDURAL_KINDS)}.")
    names, required = _SIZE_FIELDS[kind]
    if not required <= len(size) <= len(names):
        need = ", ".join(names[:required])
        optional = ", ".join(names[required:])
        raise AssetError(
            f"A {kind} needs size = ({need}{', [' + optional + ']' if optional else ''}) in metres; "
            f"got {len(size)} value(s): {tuple(size)}."
        )
    values = tuple(float(v) for v in size)
    for name, value in zip(names, values):
        if not (math.isfinite(value) and value > 0.0):
            raise AssetError(f"{kind} size {name} must be a positive finite length in metres, got {value}.")
    if kind == "bottle":
        radius, height = values[0], values[1]
        neck_radius = values[2] if len(values) > 2 else 0.4 * radius
        neck_height = values[3] if len(values) > 3 else 0.15 * height
        shoulder_height = values[4] if len(values) > 4 else 0.15 * height
        if neck_radius >= radius:
            raise AssetError(f"bottle neck_radius {neck_radius} must be smaller than radius {radius}.")
        if neck_height + shoulder_height >= height:
            raise AssetError(
                f"bottle neck_height + shoulder_height ({neck_height + shoulder_height:.4f} m) must be below "
                f"the height {height} m so that a straight body remains."
            )
        return (radius, height, neck_radius, neck_height, shoulder_height)
    if kind == "mug":
        radius, height = values[0], values[1]
        wall = values[2] if len(values) > 2 else 0.1 * radius
        if not wall < 0.5 * radius or not wall < 0.5 * height:
            raise AssetError(f"mug wall {wall} m must be under half the radius ({radius}) and the height ({height}).")
        return (radius, height, wall)
    return values


def _revolve(profile: list[tuple[float, float]]) -> trimesh.Trimesh:
    """Solid of revolution of a closed (r, z) profile from the axis out and back to the axis."""
    mesh = trimesh.creation.revolve(np.asarray(profile, dtype=np.float64), sections=_SECTIONS)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _frustum(r0: float, r1: float, z0: float, z1: float) -> trimesh.Trimesh:
    return _revolve([(0.0, z0), (r0, z0), (r1, z1), (0.0, z1)])


def _box(x: float, y: float, z: float) -> ProceduralShape:
    mesh = trimesh.creation.box(extents=(x, y, z))
    mesh.apply_translation((0.0, 0.0, 0.5 * z))
    return ProceduralShape(mesh, (mesh.copy(),))


def _cylinder(radius: float, height: float) -> ProceduralShape:
    mesh = _frustum(radius, radius, 0.0, height)
    return ProceduralShape(mesh, (mesh.copy(),))


def _ellipsoid(a: float, b: float, c: float) -> ProceduralShape:
    mesh = trimesh.creation.icosphere(subdivisions=_ICO_LEVEL, radius=1.0)
    # Turn the sphere so one facet faces straight down: the tessellated ellipsoid then rests on a facet
    # (a stable pose, as the smooth one is) instead of balancing on a vertex and tipping onto a facet.
    down = int(np.argmin(mesh.face_normals[:, 2]))
    mesh.apply_transform(trimesh.geometry.align_vectors(mesh.face_normals[down], (0.0, 0.0, -1.0)))
    mesh.apply_scale((a, b, c))
    mesh.apply_translation((0.0, 0.0, -mesh.bounds[0, 2]))
    return ProceduralShape(mesh, (mesh.copy(),))


def _bottle(radius: float, height: float, neck_r: float, neck_h: float, shoulder_h: float) -> ProceduralShape:
    z_shoulder = height - neck_h - shoulder_h
    z_neck = height - neck_h
    mesh = _revolve(
        [(0.0, 0.0), (radius, 0.0), (radius, z_shoulder), (neck_r, z_neck), (neck_r, height), (0.0, height)]
    )
    # Exact convex decomposition: body + shoulder (a cylinder capped by a narrowing frustum is convex)
    # and the neck cylinder; their union is the bottle, so no CoACD approximation is needed.
    body = _revolve([(0.0, 0.0), (radius, 0.0), (radius, z_shoulder), (neck_r, z_neck), (0.0, z_neck)])
    neck = _frustum(neck_r, neck_r, z_neck, height)
    return ProceduralShape(mesh, (body, neck))


def _mug(radius: float, height: float, wall: float) -> ProceduralShape:
    import manifold3d  # noqa: F401  (trimesh's boolean engine; fail here with a clear import error)

    outer = _frustum(radius, radius, 0.0, height)
    # The cavity starts one wall thickness above the bottom and pokes out of the top so the rim is open.
    cavity = _frustum(radius - wall, radius - wall, wall, height + wall)
    # Handle: a torus in the x-z plane on the +x side; its inner half merges into the wall, leaving a
    # finger hole about 0.2 h wide. Tube radius 0.75 wall (at least 4 mm) keeps it as thick as the wall.
    tube = max(0.75 * wall, 0.004)
    major = 0.3 * height
    handle = trimesh.creation.torus(major_radius=major, minor_radius=tube, major_sections=64, minor_sections=24)
    handle.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1.0, 0.0, 0.0)))
    handle.apply_translation((radius + 0.5 * major - wall, 0.0, 0.5 * height))
    solid = trimesh.boolean.union([outer, handle], engine="manifold")
    mesh = trimesh.boolean.difference([solid, cavity], engine="manifold")
    return ProceduralShape(mesh, ())


_BUILDERS: dict[str, Callable[..., ProceduralShape]] = {
    "box": _box,
    "cylinder": _cylinder,
    "ellipsoid": _ellipsoid,
    "bottle": _bottle,
    "mug": _mug,
}


def procedural_shape(kind: str, size: tuple[float, ...]) -> ProceduralShape:
    """Build a procedural mesh; ``size`` entries are in metres (see ``size_fields(kind)``).

    box (x, y, z) full edges; cylinder (radius, height); ellipsoid (a, b, c) semi-axes;
    bottle (radius, height, [neck_radius=0.4 r, neck_height=0.15 h, shoulder_height=0.15 h]);
    mug (radius, height, [wall=0.1 r]) with a handle on +x. Every shape rests on z = 0 centred on the z axis.
    """
    values = full_size(kind, size)
    shape = _BUILDERS[kind](*values)
    if not shape.mesh.is_watertight:  # an internal invariant: every builder makes closed solids
        raise AssetError(f"Internal error: the procedural {kind} {values} is not watertight.")
    return shape


def analytic_volume(kind: str, size: tuple[float, ...]) -> float:
    """Exact volume [m^3] of the ideal (untessellated) shape; the mug's handle is not included."""
    v = full_size(kind, size)
    if kind == "box":
        return v[0] * v[1] * v[2]
    if kind == "cylinder":
        return math.pi * v[0] ** 2 * v[1]
    if kind == "ellipsoid":
        return 4.0 / 3.0 * math.pi * v[0] * v[1] * v[2]
    if kind == "bottle":
        r, h, rn, hn, hs = v
        frustum = math.pi * hs / 3.0 * (r * r + r * rn + rn * rn)
        return math.pi * r * r * (h - hn - hs) + frustum + math.pi * rn * rn * hn
    r, h, t = v
    return math.pi * r * r * h - math.pi * (r - t) ** 2 * (h - t)
